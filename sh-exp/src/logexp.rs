//! The accurate SH log and exp through the eigen-decomposition of the product matrix (f64).
//!
//! For a function `g` with product matrix `M_g = R diag(lambda) R^T` (symmetric, so `R` is
//! orthogonal), Ren et al. 2006 give
//! `log(g) = R diag(ln(lambda_i) / (lambda_i - 1)) R^T (g - 1)` and, for `M_f = R D R^T`,
//! `exp(f) = 1 + R diag((e^d_i - 1) / d_i) R^T f`. Both are exact when `g` and `f` are not
//! truncated; with truncation they are the reference the fast methods approximate.
//!
//! **Eigenvalues near zero.** An eigenvalue of `M_g` is a "visibility" along its eigenvector;
//! total occlusion drives it to zero (and ringing can make it negative), where `ln` diverges.
//! Every eigenvalue is clamped to at least [`EIGEN_FLOOR`] before the log, so the log of a
//! totally occluded point is the finite `ln(EIGEN_FLOOR) / (EIGEN_FLOOR - 1) * (0 - 1)`, i.e.
//! a constant function of value `ln(1e-4) ~ -9.21`, and `exp` of it gives back visibility
//! `1e-4`, not zero. Bounded, and below anything a shaded pixel can show. Eigenvalues above 1
//! (ringing of a truncated visibility above full visibility) are clamped to 1 for the same
//! reason: a visibility's log is never positive.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use sh_core::gaunt::real_gaunt;
use sh_core::{index, num_coeffs, product_matrix};

/// The smallest eigenvalue `log` takes; see the module docs.
pub const EIGEN_FLOOR: f64 = 1e-4;

/// `sqrt(4 pi)`: the coefficient of the constant function 1.
pub const SQRT_4PI: f64 = 3.544907701811032;

/// `ln(x) / (x - 1)`, continuous at `x = 1`.
fn log_ratio(x: f64) -> f64 {
    let d = x - 1.0;
    if d.abs() < 1e-8 {
        1.0 - d / 2.0 + d * d / 3.0
    } else {
        d.ln_1p() / d
    }
}

/// `(e^x - 1) / x`, continuous at `x = 0`.
fn exp_ratio(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        1.0 + x / 2.0 + x * x / 6.0
    } else {
        x.exp_m1() / x
    }
}

fn eigen(n: usize, matrix: Vec<f64>) -> SymmetricEigen<f64, nalgebra::Dyn> {
    SymmetricEigen::new(DMatrix::from_row_slice(n, n, &matrix))
}

/// `R diag(factor(lambda)) R^T v`.
fn apply_spectral(
    e: &SymmetricEigen<f64, nalgebra::Dyn>,
    v: &[f64],
    factor: impl Fn(f64) -> f64,
) -> Vec<f64> {
    let r = &e.eigenvectors;
    let mut t: DVector<f64> = r.transpose() * DVector::from_row_slice(v);
    for (ti, lambda) in t.iter_mut().zip(e.eigenvalues.iter()) {
        *ti *= factor(*lambda);
    }
    (r * t).iter().copied().collect()
}

/// SH log of the visibility vector `g` (order `order`, f64), with the eigenvalue floor.
pub fn log(order: usize, g: &[f64]) -> Vec<f64> {
    let n = num_coeffs(order);
    let e = eigen(n, product_matrix(order, &g[..n]));
    let mut centered = g[..n].to_vec();
    centered[0] -= SQRT_4PI;
    apply_spectral(&e, &centered, |lambda| {
        log_ratio(lambda.clamp(EIGEN_FLOOR, 1.0))
    })
}

/// The accurate SH exp of `f` (f64), with DC isolation:
/// `exp(f) = e^(f_0/sqrt(4 pi)) (1 + R q(D) R^T f^)` for `M_f^ = R D R^T`.
pub fn exp_accurate(order: usize, f: &[f64]) -> Vec<f64> {
    let n = num_coeffs(order);
    let mut hat = f[..n].to_vec();
    let dc = hat[0] / SQRT_4PI;
    hat[0] = 0.0;
    let e = eigen(n, product_matrix(order, &hat));
    let mut g = apply_spectral(&e, &hat, exp_ratio);
    g[0] += SQRT_4PI;
    let scale = dc.exp();
    g.iter_mut().for_each(|v| *v *= scale);
    g
}

/// The product matrix of a zonal function restricted to the zonal subspace (`n x n`): zonal
/// products stay zonal, so the log of a zonal function only needs this block.
fn zonal_product_matrix(order: usize, zonal: &[f64]) -> Vec<f64> {
    let mut m = vec![0.0; order * order];
    for a in 0..order {
        for b in 0..order {
            m[a * order + b] = (0..order)
                .map(|c| real_gaunt(index(a, 0), index(b, 0), index(c, 0)) * zonal[c])
                .sum();
        }
    }
    m
}

/// SH log of a zonal visibility (coefficients per band), identical to [`log`] on the full
/// vector but solved in the `order x order` zonal block.
pub fn log_zonal(order: usize, g: &[f64]) -> Vec<f64> {
    let e = eigen(order, zonal_product_matrix(order, g));
    let mut centered = g[..order].to_vec();
    centered[0] -= SQRT_4PI;
    apply_spectral(&e, &centered, |lambda| {
        log_ratio(lambda.clamp(EIGEN_FLOOR, 1.0))
    })
}

/// The accurate SH exp of a zonal function (coefficients per band), in the `order x order`
/// zonal block: `exp(M_f) 1`.
pub fn exp_zonal(order: usize, f: &[f64]) -> Vec<f64> {
    let e = eigen(order, zonal_product_matrix(order, f));
    let mut one = vec![0.0; order];
    one[0] = SQRT_4PI;
    apply_spectral(&e, &one, f64::exp)
}
