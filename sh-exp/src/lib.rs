//! # sh-exp: SH exponentiation for sphere blockers (Ren et al. 2006)
//!
//! The numerical heart of the SHEXP pipeline. Seen from a receiver point, a sphere blocker
//! covers a cap whose visibility is a zonal harmonic; the visibility of many blockers is the
//! product of theirs, which SHEXP computes as `exp(sum log g_i)`:
//!
//! - [`logexp`]: the accurate SH log and exp by eigen-decomposition of the product matrix
//!   (f64, nalgebra), with a documented eigenvalue floor so total occlusion has a finite log.
//! - [`tables`]: the per-order sphere log table (1025 samples of `theta_s` in `[0, pi/2]`) and
//!   the OL `a, b` table (least squares over seeded random sphere configurations), built on
//!   first use in a fraction of a second.
//! - [`methods`]: `exp` by `accurate`, `ps`, `ol` and `hyb`, generic over `f32` and `f64`.
//! - [`spheres`]: a point and its spheres: accumulated log and visibility (the CPU reference
//!   of the runtime kernels).
//! - [`truth`]: the exact visibility of the union of the caps, projected (the ground truth).
//! - [`stiff`]: the stiff and extreme configurations the tests and the report share.
//!
//! A separate crate from sh-core because it needs a dense eigen solver (nalgebra) and
//! parallel table fitting (rayon), which sh-core and its shader generator do not.

pub mod logexp;
pub mod methods;
pub mod spheres;
pub mod stiff;
pub mod tables;
pub mod truth;

pub use logexp::{exp_accurate, log, EIGEN_FLOOR, SQRT_4PI};
pub use methods::{exp, ExpMethod};
pub use spheres::{accumulate_log, sphere_visibility};
pub use tables::HasTables;
pub use truth::union_visibility;
