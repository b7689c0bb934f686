//! # sh-core: real spherical harmonics for precomputed radiance transfer
//!
//! The one source of truth for SH math in this workspace: basis evaluation, projection,
//! zonal harmonics, rotation and products, for orders 1 to 8, in `f32` (runtime kernels) and
//! `f64` (baking and references) through the [`Real`] trait. Shader code for the GPU backends
//! is generated from, or tested against, this crate.
//!
//! ## Conventions
//! - **Order** `n` means `n` bands `l = 0..n`, `n*n` coefficients; coefficient `(l, m)` is at
//!   flat index `l*(l+1)+m` ([`index::index`]).
//! - **Basis**: real, orthonormal on the unit sphere, *with* the Condon-Shortley phase;
//!   identical to DirectXMath's `XMSHEvalDirection` and Sloan's "Stupid SH tricks":
//!   `y_00 = 0.282095`, `y_1,-1 = -0.488603 y`, `y_10 = 0.488603 z`, `y_11 = -0.488603 x`.
//!   For `m > 0`, `y_lm = sqrt(2) K_lm P_l^m(cos theta) cos(m phi)` and
//!   `y_l,-m = sqrt(2) K_lm P_l^m(cos theta) sin(m phi)`, with `P_l^m` carrying `(-1)^m`.
//!   `theta = acos z`, `phi = atan2(y, x)`. Directions are unit vectors.
//! - **Rotation**: [`Rotation`] applied to `f` gives the coefficients of `w -> f(R^T w)`; a
//!   lobe at `d` moves to `R d`.
//! - **Product**: `f * g` is the projection of the pointwise product back onto the same
//!   order (truncated), `(f*g)_i = sum G_ijk f_j g_k` with the real Gaunt tensor `G`.
//! - The constant function 1 is `(sqrt(4 pi), 0, 0, ...)`.
//!
//! ## Generated code
//! `generated/` is written by the `sh-codegen` crate (`cargo run -p sh-codegen`); its tests
//! fail when the checked-in output is stale.

pub mod basis;
pub mod env;
mod error;
pub mod gaunt;
mod generated;
pub mod index;
pub mod product;
pub mod quadrature;
mod real;
pub mod rotation;
pub mod sampling;
pub mod window;
pub mod zonal;

pub use basis::{eval, eval_batch, eval_direction, eval_recurrence};
pub use error::ShError;
pub use index::{index, num_coeffs, GENERATED_ORDERS, MAX_ORDER};
pub use product::{product, product_matrix, product_sparse, square};
pub use real::Real;
pub use rotation::{rotate_z, Rotation};

/// Converts coefficients between our Condon-Shortley basis and the basis without it
/// (`y_lm -> (-1)^m y_lm`); the map is its own inverse.
pub fn toggle_condon_shortley<T: Real>(order: usize, coeffs: &mut [T]) {
    for l in 1..order {
        for m in (1..=l).step_by(2) {
            let center = l * (l + 1);
            coeffs[center + m] = -coeffs[center + m];
            coeffs[center - m] = -coeffs[center - m];
        }
    }
}
