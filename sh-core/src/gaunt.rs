//! The real Gaunt tensor `G_ijk = integral y_i y_j y_k dw` from exact Wigner 3j symbols.
//!
//! Wigner 3j symbols come from Racah's formula; every factorial there is at most
//! `(3*7+1)! ~ 1.1e21` for order 8, and the alternating sum has at most 8 terms, so the values
//! are correct to a few ulps (tests check them against quadrature to 1e-13). The complex Gaunt
//! coefficients are turned into real ones through the unitary map between complex and real
//! (Condon-Shortley) harmonics.

use std::sync::OnceLock;

use crate::index::{band_and_degree, num_coeffs, MAX_ORDER};

fn factorial(n: i64) -> f64 {
    debug_assert!(n >= 0);
    (1..=n).fold(1.0, |acc, k| acc * k as f64)
}

/// Wigner 3j symbol `(j1 j2 j3; m1 m2 m3)` for integer arguments (Racah's formula).
pub fn wigner_3j(j1: i64, j2: i64, j3: i64, m1: i64, m2: i64, m3: i64) -> f64 {
    if m1 + m2 + m3 != 0
        || m1.abs() > j1
        || m2.abs() > j2
        || m3.abs() > j3
        || j3 < (j1 - j2).abs()
        || j3 > j1 + j2
    {
        return 0.0;
    }
    let triangle = factorial(j1 + j2 - j3) * factorial(j1 - j2 + j3) * factorial(-j1 + j2 + j3)
        / factorial(j1 + j2 + j3 + 1);
    let prefactor = (triangle
        * factorial(j1 + m1)
        * factorial(j1 - m1)
        * factorial(j2 + m2)
        * factorial(j2 - m2)
        * factorial(j3 + m3)
        * factorial(j3 - m3))
    .sqrt();
    let t_min = 0.max(j2 - j3 - m1).max(j1 - j3 + m2);
    let t_max = (j1 + j2 - j3).min(j1 - m1).min(j2 + m2);
    let mut sum = 0.0;
    for t in t_min..=t_max {
        let denominator = factorial(t)
            * factorial(j3 - j2 + t + m1)
            * factorial(j3 - j1 + t - m2)
            * factorial(j1 + j2 - j3 - t)
            * factorial(j1 - t - m1)
            * factorial(j2 - t + m2);
        let sign = if t % 2 == 0 { 1.0 } else { -1.0 };
        sum += sign / denominator;
    }
    let phase = if (j1 - j2 - m3).rem_euclid(2) == 0 {
        1.0
    } else {
        -1.0
    };
    phase * prefactor * sum
}

/// `integral Y_l1^m1 Y_l2^m2 Y_l3^m3 dw` of complex harmonics (no conjugation).
pub fn complex_gaunt(l1: i64, m1: i64, l2: i64, m2: i64, l3: i64, m3: i64) -> f64 {
    if m1 + m2 + m3 != 0 || (l1 + l2 + l3) % 2 != 0 {
        return 0.0;
    }
    let norm = ((2 * l1 + 1) as f64 * (2 * l2 + 1) as f64 * (2 * l3 + 1) as f64
        / (4.0 * std::f64::consts::PI))
        .sqrt();
    norm * wigner_3j(l1, l2, l3, 0, 0, 0) * wigner_3j(l1, l2, l3, m1, m2, m3)
}

/// The (at most two) complex components `(mu, re, im)` of the real harmonic `y_lm`:
/// `y_lm = sum u * Y_l^mu`.
fn real_to_complex(m: i64) -> [(i64, f64, f64); 2] {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let sign = if m.rem_euclid(2) == 0 { 1.0 } else { -1.0 };
    match m.signum() {
        0 => [(0, 1.0, 0.0), (0, 0.0, 0.0)],
        // y_lm = sqrt(2) Re Y_l^m = (Y^m + (-1)^m Y^-m) / sqrt(2)
        1 => [(m, h, 0.0), (-m, sign * h, 0.0)],
        // y_l,-p = sqrt(2) Im Y_l^p = -i/sqrt(2) (Y^p - (-1)^p Y^-p)
        _ => {
            let p = -m;
            [(p, 0.0, -h), (-p, 0.0, sign * h)]
        }
    }
}

/// The real Gaunt coefficient `G_ijk` for flat indices `i, j, k`.
pub fn real_gaunt(i: usize, j: usize, k: usize) -> f64 {
    let (l1, m1) = band_and_degree(i);
    let (l2, m2) = band_and_degree(j);
    let (l3, m3) = band_and_degree(k);
    let (l1, l2, l3) = (l1 as i64, l2 as i64, l3 as i64);
    if (l1 + l2 + l3) % 2 != 0 || l3 > l1 + l2 || l3 < (l1 - l2).abs() {
        return 0.0;
    }
    let mut re = 0.0;
    for (mu1, ar, ai) in real_to_complex(m1 as i64) {
        for (mu2, br, bi) in real_to_complex(m2 as i64) {
            let (pr, pi) = (ar * br - ai * bi, ar * bi + ai * br);
            for (mu3, cr, ci) in real_to_complex(m3 as i64) {
                let (qr, _qi) = (pr * cr - pi * ci, pr * ci + pi * cr);
                if qr == 0.0 {
                    continue;
                }
                re += qr * complex_gaunt(l1, mu1, l2, mu2, l3, mu3);
            }
        }
    }
    // Exact zeros come out as ~1e-17 after the complex combination; snap them.
    if re.abs() < 1e-14 {
        0.0
    } else {
        re
    }
}

/// One nonzero entry of the tensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GauntEntry {
    /// Output coefficient index.
    pub i: u16,
    /// First input coefficient index.
    pub j: u16,
    /// Second input coefficient index.
    pub k: u16,
    /// The integral of the three basis functions.
    pub value: f64,
}

/// The nonzero entries of the order-`n` Gaunt tensor with `i <= j <= k`, sorted by `(i, j, k)`.
pub fn unique_entries(order: usize) -> &'static [GauntEntry] {
    static TABLES: OnceLock<Vec<Vec<GauntEntry>>> = OnceLock::new();
    let tables = TABLES.get_or_init(|| {
        let mut all = Vec::new();
        let n = num_coeffs(MAX_ORDER);
        for i in 0..n {
            for j in i..n {
                for k in j..n {
                    let value = real_gaunt(i, j, k);
                    if value != 0.0 {
                        all.push(GauntEntry {
                            i: i as u16,
                            j: j as u16,
                            k: k as u16,
                            value,
                        });
                    }
                }
            }
        }
        (0..=MAX_ORDER)
            .map(|order| {
                let n = num_coeffs(order) as u16;
                all.iter().copied().filter(|e| e.k < n).collect()
            })
            .collect()
    });
    &tables[order]
}

/// All nonzero `(i, j, k)` of the order-`n` tensor (every permutation), sorted by `i`: the
/// plain sparse loop `c_i += G_ijk a_j b_k`.
pub fn expanded_entries(order: usize) -> &'static [GauntEntry] {
    static TABLES: OnceLock<Vec<Vec<GauntEntry>>> = OnceLock::new();
    let tables = TABLES.get_or_init(|| {
        (0..=MAX_ORDER)
            .map(|order| {
                let mut out = Vec::new();
                for e in unique_entries(order) {
                    let (i, j, k) = (e.i, e.j, e.k);
                    let mut perms = vec![
                        (i, j, k),
                        (i, k, j),
                        (j, i, k),
                        (j, k, i),
                        (k, i, j),
                        (k, j, i),
                    ];
                    perms.sort_unstable();
                    perms.dedup();
                    for (i, j, k) in perms {
                        out.push(GauntEntry {
                            i,
                            j,
                            k,
                            value: e.value,
                        });
                    }
                }
                out.sort_by_key(|e| (e.i, e.j, e.k));
                out
            })
            .collect()
    });
    &tables[order]
}
