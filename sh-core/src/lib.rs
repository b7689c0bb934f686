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
//!
//! ## Algorithm notes
//!
//! (Moved here from ARCHITECTURE.md: the decisions this crate implements, with the measurements behind them.)
//!
//! - **Rotation**: Ivanic-Ruedenberg (1996, with the 1998 corrections) is stated for real
//!   harmonics without the Condon-Shortley phase; we run it there (band 1 is `P R P^T` with
//!   `P = (y, z, x)`) and conjugate each band by `diag((-1)^m)`. A `Rotation` is built once per
//!   blocker per frame and applied to many vectors; `rebuild_unchecked` reuses its storage.
//! - **Products**: Snyder-style factoring. Each nonzero `G_ijk` belongs to one pair of its
//!   indices (repeated indices to their diagonal pair; distinct triples by a greedy set cover);
//!   a pair with `|S|` attached terms costs `3|S| + 6` multiplies. This reaches 120 / 399 / 1135 /
//!   2527 multiplies at orders 3..6. Each output is written once as a single sum (no
//!   read-modify-write chains). One product per call on a CPU with AVX2 or AVX-512:
//!   [`single::product_f32`], an exact quadrature vectorised inside the call, from order 4.
//! - **Dispatch on order**: `eval`'s per-order bodies are kept out of line; with all eight
//!   inlined into one function LLVM's code was three times slower. Loops with a known order use
//!   `eval_batch` (dispatch outside the loop) or the per-order functions directly.
//! - **Lat-long convention**: z up, row 0 at `theta = 0`, `phi = 2 pi (i + 0.5) / W`; per-pixel
//!   weights are exact solid angles. Cube maps use the OpenGL/Vulkan face orientation.

#[cfg(target_arch = "x86_64")]
pub mod avx2;
#[cfg(target_arch = "x86_64")]
pub mod avx512;
pub mod basis;
pub mod env;
mod error;
pub mod gaunt;
mod generated;
pub mod index;
pub mod lanes;
pub mod product;
pub mod quadrature;
mod real;
pub mod rotation;
pub mod sampling;
pub mod single;
pub mod window;
pub mod zonal;

pub use basis::{eval, eval_batch, eval_batch_f32, eval_direction, eval_recurrence};
pub use error::ShError;
pub use index::{index, num_coeffs, GENERATED_ORDERS, MAX_ORDER};
pub use product::{product, product_matrix, product_sparse, square};
pub use real::{Arith, Real};
pub use rotation::{rotate_once, rotate_once_batch_f32, rotate_z, Rotation};
pub use single::{product_f32, rotate_once_f32};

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
