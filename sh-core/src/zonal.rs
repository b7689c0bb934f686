//! Zonal harmonics (functions symmetric about an axis): closed forms, rotation to an axis,
//! and convolution (Funk-Hecke).
//!
//! A zonal vector `z` has one coefficient per band, `z_l`, the coefficient of `y_l0` when the
//! axis is `+z`.

use crate::basis::eval;
use crate::index::num_coeffs;
use crate::Real;
use std::f64::consts::PI;

fn legendre(l: usize, x: f64) -> f64 {
    let (mut p0, mut p1) = (1.0, x);
    if l == 0 {
        return 1.0;
    }
    for k in 2..=l {
        let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
        p0 = p1;
        p1 = p2;
    }
    p1
}

fn band_norm(l: usize) -> f64 {
    ((2 * l + 1) as f64 / (4.0 * PI)).sqrt()
}

/// Zonal coefficients of the indicator of the cap `{w : w.z >= cos(half_angle)}` (closed form:
/// `integral_c^1 P_l = (P_{l-1}(c) - P_{l+1}(c)) / (2l+1)`).
pub fn cap_indicator(order: usize, half_angle: f64) -> Vec<f64> {
    let c = half_angle.clamp(0.0, PI).cos();
    (0..order)
        .map(|l| {
            let integral = if l == 0 {
                1.0 - c
            } else {
                (legendre(l - 1, c) - legendre(l + 1, c)) / (2 * l + 1) as f64
            };
            2.0 * PI * band_norm(l) * integral
        })
        .collect()
}

/// Zonal coefficients of the visibility `1 - cap` of a blocker that covers a cap of
/// `half_angle` about `+z` (a sphere blocker of radius `r` at distance `d`: `asin(r/d)`).
pub fn cap_visibility(order: usize, half_angle: f64) -> Vec<f64> {
    let mut z = cap_indicator(order, half_angle);
    for v in z.iter_mut() {
        *v = -*v;
    }
    z[0] += (4.0 * PI).sqrt();
    z
}

/// Zonal coefficients of the clamped cosine lobe `max(0, w.z)` (closed form). Divide by `pi`
/// for the diffuse transfer kernel.
pub fn clamped_cosine(order: usize) -> Vec<f64> {
    (0..order)
        .map(|l| {
            let integral = match l {
                0 => 0.5,
                1 => 1.0 / 3.0,
                l if l % 2 == 1 => 0.0,
                l => {
                    let half = l / 2;
                    let sign = if (half - 1) % 2 == 0 { 1.0 } else { -1.0 };
                    // l! / (2^l ((l/2)!)^2) = C(l, l/2) / 2^l
                    let mut central = 1.0;
                    for k in 0..half {
                        central *= (l - k) as f64 / (k + 1) as f64;
                    }
                    sign / ((l + 2) * (l - 1)) as f64 * central / 2f64.powi(l as i32)
                }
            };
            2.0 * PI * band_norm(l) * integral
        })
        .collect()
}

/// `sqrt(4 pi / (2l + 1))` for `l = 0..8`: the factor between a zonal coefficient and the
/// rotated full vector (a test checks these digits against the formula).
pub const ZONAL_TO_FULL: [f64; 8] = [
    3.5449077018110318,
    2.046653415892977,
    1.5853309190424043,
    1.3398491713813576,
    1.1816359006036774,
    1.0688298875771143,
    0.9831804988974527,
    0.9152912328637689,
];

/// The full order-`order` vector of the zonal function `zonal` turned to point along the unit
/// vector `axis`: `f_lm = sqrt(4 pi / (2l+1)) z_l y_lm(axis)`.
pub fn rotate_zonal_to<T: Real>(order: usize, zonal: &[T], axis: [T; 3], out: &mut [T]) {
    out[..num_coeffs(order)].fill(T::ZERO);
    add_rotated_zonal(order, zonal, axis, out);
}

/// Adds the zonal function `zonal` turned to the unit vector `axis` into `out` (the per-blocker
/// step of SHEXP: one basis evaluation and `n^2` multiply-adds).
#[inline]
pub fn add_rotated_zonal<T: Real>(order: usize, zonal: &[T], axis: [T; 3], out: &mut [T]) {
    let mut basis = [T::ZERO; 64];
    eval(order, axis, &mut basis);
    for l in 0..order {
        let scale = zonal[l] * T::from_f64(ZONAL_TO_FULL[l]);
        for i in l * l..(l + 1) * (l + 1) {
            out[i] += scale * basis[i];
        }
    }
}

/// The full vector of a zonal function about `+z`.
pub fn zonal_to_full<T: Real>(order: usize, zonal: &[T]) -> Vec<T> {
    let mut out = vec![T::ZERO; num_coeffs(order)];
    for l in 0..order {
        out[l * (l + 1)] = zonal[l];
    }
    out
}

/// Convolution with a zonal kernel `h` (Funk-Hecke): `(h * f)_lm = sqrt(4 pi/(2l+1)) h_l f_lm`.
/// With `h` = [`clamped_cosine`] / pi, turns radiance into irradiance / pi.
pub fn convolve<T: Real>(order: usize, kernel: &[T], f: &[T], out: &mut [T]) {
    for (l, &h) in kernel.iter().enumerate().take(order) {
        let scale = h * T::from_f64(ZONAL_TO_FULL[l]);
        for i in l * l..(l + 1) * (l + 1) {
            out[i] = scale * f[i];
        }
    }
}
