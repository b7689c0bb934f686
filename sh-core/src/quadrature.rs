//! Quadrature on the sphere and projection of closures onto the SH basis.
//!
//! [`SphereQuadrature::exact_for_degree`] is Gauss-Legendre in `cos(theta)` times uniform `phi`:
//! it integrates every polynomial of total degree `<= d` in `(x, y, z)` exactly (up to rounding),
//! so projecting a band-limited function of band `< L` onto order `n` is exact for
//! `d >= (L - 1) + (n - 1)`.

use crate::basis::eval_recurrence;
use crate::index::num_coeffs;

/// Gauss-Legendre nodes and weights on `[-1, 1]` (Newton iteration on `P_n`, f64).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    for i in 0..n.div_ceil(2) {
        // Tricomi's initial guess, then Newton to full precision.
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut derivative = 0.0;
        for _ in 0..100 {
            let (p, dp) = legendre_and_derivative(n, x);
            derivative = dp;
            let step = p / dp;
            x -= step;
            if step.abs() < 1e-16 {
                break;
            }
        }
        let (_, dp) = legendre_and_derivative(n, x);
        if dp != 0.0 {
            derivative = dp;
        }
        let w = 2.0 / ((1.0 - x * x) * derivative * derivative);
        nodes[i] = -x;
        nodes[n - 1 - i] = x;
        weights[i] = w;
        weights[n - 1 - i] = w;
    }
    (nodes, weights)
}

fn legendre_and_derivative(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    if n == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=n {
        let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
        p0 = p1;
        p1 = p2;
    }
    let dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
    (p1, dp)
}

/// A set of unit directions with weights that sum to `4*pi`.
#[derive(Clone, Debug)]
pub struct SphereQuadrature {
    /// Unit directions.
    pub directions: Vec<[f64; 3]>,
    /// Solid-angle weights (summing to 4 pi).
    pub weights: Vec<f64>,
}

impl SphereQuadrature {
    /// Gauss-Legendre (`theta_count` nodes in `cos(theta)`) times `phi_count` uniform angles.
    pub fn gauss_product(theta_count: usize, phi_count: usize) -> Self {
        let (zs, ws) = gauss_legendre(theta_count);
        let mut directions = Vec::with_capacity(theta_count * phi_count);
        let mut weights = Vec::with_capacity(theta_count * phi_count);
        let dphi = 2.0 * std::f64::consts::PI / phi_count as f64;
        for (z, w) in zs.iter().zip(&ws) {
            let s = (1.0 - z * z).max(0.0).sqrt();
            for k in 0..phi_count {
                // Half-step offset keeps nodes off the phi = 0 seam, where indicator functions
                // of axis-aligned shapes have their edges.
                let phi = (k as f64 + 0.5) * dphi;
                directions.push([s * phi.cos(), s * phi.sin(), *z]);
                weights.push(w * dphi);
            }
        }
        Self {
            directions,
            weights,
        }
    }

    /// The smallest product rule that is exact for polynomials of total degree `<= degree`.
    pub fn exact_for_degree(degree: usize) -> Self {
        Self::gauss_product(degree / 2 + 1, degree + 1)
    }

    /// Directions.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Whether it has no direction.
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }

    /// Integral of `f` over the sphere.
    pub fn integrate(&self, mut f: impl FnMut([f64; 3]) -> f64) -> f64 {
        self.directions
            .iter()
            .zip(&self.weights)
            .map(|(d, w)| w * f(*d))
            .sum()
    }

    /// Coefficients `c_i = integral f(w) y_i(w) dw` of order `order`.
    pub fn project(&self, order: usize, mut f: impl FnMut([f64; 3]) -> f64) -> Vec<f64> {
        let n = num_coeffs(order);
        let mut coeffs = vec![0.0; n];
        let mut basis = vec![0.0; n];
        for (d, w) in self.directions.iter().zip(&self.weights) {
            let value = f(*d) * w;
            if value == 0.0 {
                continue;
            }
            eval_recurrence(order, *d, &mut basis);
            for (c, y) in coeffs.iter_mut().zip(&basis) {
                *c += value * y;
            }
        }
        coeffs
    }
}

/// Projects `f` onto order `order` with a rule exact for inputs band-limited to `band_limit`
/// bands (pass `order` when `f` is itself an SH expansion of the same order).
pub fn project_band_limited(
    order: usize,
    band_limit: usize,
    f: impl FnMut([f64; 3]) -> f64,
) -> Vec<f64> {
    let degree = (band_limit.max(1) - 1) + (order - 1);
    SphereQuadrature::exact_for_degree(degree).project(order, f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        let (x, w) = gauss_legendre(6);
        // Exact for degree 11: integral of t^10 over [-1,1] = 2/11.
        let integral: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(10)).sum();
        assert!((integral - 2.0 / 11.0).abs() < 1e-15);
        assert!((w.iter().sum::<f64>() - 2.0).abs() < 1e-15);
    }

    #[test]
    fn sphere_weights_sum_to_four_pi() {
        let q = SphereQuadrature::exact_for_degree(14);
        let total: f64 = q.weights.iter().sum();
        assert!((total - 4.0 * std::f64::consts::PI).abs() < 1e-13);
        // x^2 y^2 z^2 integrates to 4 pi / 105.
        let v = q.integrate(|[x, y, z]| x * x * y * y * z * z);
        assert!((v - 4.0 * std::f64::consts::PI / 105.0).abs() < 1e-14);
    }
}
