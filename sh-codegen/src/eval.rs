//! Basis polynomials: for each `m`, `Q_l^m(z) = N_lm P_l^m(z) / sin^m(theta)` by the
//! associated Legendre recurrence with folded constants (explicit polynomials up to `z^2`),
//! times `Re/Im (x + i y)^m` built by complex multiplication.

use crate::{header, literal, INLINE_NOTE};
use sh_core::basis::normalization;
use std::fmt::Write;

/// `N_lm`: the normalisation including `sqrt(2)` for `m > 0`.
fn full_norm(l: usize, m: usize) -> f64 {
    let k = normalization(l, m);
    if m == 0 {
        k
    } else {
        k * std::f64::consts::SQRT_2
    }
}

/// `P_m^m / sin^m = (-1)^m (2m-1)!!`.
fn sectoral(m: usize) -> f64 {
    let mut v = 1.0;
    for k in 0..m {
        v *= -((2 * k + 1) as f64);
    }
    v
}

/// Source of `generated/eval.rs`.
pub fn eval_source() -> String {
    let mut out = header("eval: SH basis polynomials, orders 1..=8");
    out.push_str(INLINE_NOTE);
    out.push_str("use crate::Arith;\n");
    for order in 1..=8 {
        out.push_str(&eval_function(order));
    }
    out
}

pub(crate) fn eval_function(order: usize) -> String {
    let n = order * order;
    let mut s = String::new();
    writeln!(
        s,
        "\n/// Writes all {n} basis functions of order {order} at the unit direction `(x, y, z)`."
    )
    .unwrap();
    writeln!(s, "#[inline(always)]").unwrap();
    let unused = if order == 1 { "_" } else { "" };
    writeln!(s, "pub fn eval_order{order}<T: Arith>({unused}x: T, {unused}y: T, {unused}z: T, o: &mut [T; {n}]) {{").unwrap();
    if order >= 3 {
        writeln!(s, "    let z2 = z * z;").unwrap();
    }
    for m in 0..order {
        if m >= 2 {
            writeln!(s, "    let c{m} = x * c{p} - y * s{p};", p = m - 1).unwrap();
            writeln!(s, "    let s{m} = x * s{p} + y * c{p};", p = m - 1).unwrap();
        } else if m == 1 {
            writeln!(s, "    let (c1, s1) = (x, y);").unwrap();
        }
        // Unnormalised chain P~_l (the recurrence) kept as polynomials in z for the folding.
        // poly[l - m] holds the coefficients of Q_l^m = N_lm P~_l^m in powers of z.
        let mut polys: Vec<Vec<f64>> = Vec::new();
        for l in m..order {
            let raw: Vec<f64> = if l == m {
                vec![sectoral(m)]
            } else {
                // P~_l = ((2l-1) z P~_{l-1} - (l+m-1) P~_{l-2}) / (l-m), from the raw chain.
                let prev = raw_poly(&polys, l - 1 - m, l - 1, m);
                let prev2 = if l >= m + 2 {
                    raw_poly(&polys, l - 2 - m, l - 2, m)
                } else {
                    vec![]
                };
                let mut p = vec![0.0; l - m + 1];
                for (k, c) in prev.iter().enumerate() {
                    p[k + 1] += (2 * l - 1) as f64 * c / (l - m) as f64;
                }
                for (k, c) in prev2.iter().enumerate() {
                    p[k] -= (l + m - 1) as f64 * c / (l - m) as f64;
                }
                p
            };
            let normalized: Vec<f64> = raw.iter().map(|c| c * full_norm(l, m)).collect();
            let degree = l - m;
            let q = format!("q{l}_{m}");
            let expr = match degree {
                0 => format!("T::from_f64({})", literal(normalized[0])),
                1 => format!("T::from_f64({}) * z", literal(normalized[1])),
                2 => format!(
                    "T::from_f64({}) * z2 + T::from_f64({})",
                    literal(normalized[2]),
                    literal(normalized[0])
                ),
                _ => {
                    // Q_l = A z Q_{l-1} + B Q_{l-2} with the normalisations folded into A, B.
                    let a =
                        (2 * l - 1) as f64 / (l - m) as f64 * full_norm(l, m) / full_norm(l - 1, m);
                    let b = -((l + m - 1) as f64) / (l - m) as f64 * full_norm(l, m)
                        / full_norm(l - 2, m);
                    format!(
                        "T::from_f64({}) * z * q{}_{m} + T::from_f64({}) * q{}_{m}",
                        literal(a),
                        l - 1,
                        literal(b),
                        l - 2
                    )
                }
            };
            writeln!(s, "    let {q} = {expr};").unwrap();
            let center = l * (l + 1);
            if m == 0 {
                writeln!(s, "    o[{center}] = {q};").unwrap();
            } else {
                writeln!(s, "    o[{}] = {q} * c{m};", center + m).unwrap();
                writeln!(s, "    o[{}] = {q} * s{m};", center - m).unwrap();
            }
            polys.push(normalized);
        }
    }
    writeln!(s, "}}").unwrap();
    s
}

/// The raw (unnormalised) polynomial of `P~_l^m`, recovered from the normalised one.
fn raw_poly(polys: &[Vec<f64>], slot: usize, l: usize, m: usize) -> Vec<f64> {
    polys[slot].iter().map(|c| c / full_norm(l, m)).collect()
}
