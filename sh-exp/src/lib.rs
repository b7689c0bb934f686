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
//! - [`bounded`]: the ringing-free sphere log (`f <= 0` everywhere), a measured candidate.
//! - [`overlap`]: caps inside another dropped, near-coincident caps merged, per receiver.
//! - [`lanes`]: the per-receiver step (cap list, logs) in SIMD lanes for the CPU kernels.
//! - [`spheres`]: a point and its spheres: accumulated log and visibility (the CPU reference
//!   of the runtime kernels).
//! - [`truth`]: the exact visibility of the union of the caps, projected (the ground truth).
//! - [`stiff`]: the stiff and extreme configurations the tests and the report share.
//!
//! A separate crate from sh-core because it needs a dense eigen solver (nalgebra) and
//! parallel table fitting (rayon), which sh-core and its shader generator do not.
//!
//! ## Algorithm notes
//!
//! (Moved here from ARCHITECTURE.md: the decisions this crate implements, with the measurements behind them.)
//!
//! - **SHEXP numerics** (sh-exp):
//!   - *Eigenvalue clamp*: `log` clamps every eigenvalue of `M_g` to `[1e-4, 1]`. Below: total
//!     occlusion gets the finite log `ln(1e-4) ~ -9.21` (visibility 1e-4 after exp). Above:
//!     ringing of a truncated visibility above 1 is not visibility, and its log is never positive.
//!   - *Sphere table*: 1025 samples of `theta_s` over `[0, pi/2]`, linear interpolation; the log
//!     of a zonal function is solved in the `n x n` zonal block (identical to the full log).
//!     Inside a sphere: the log of total occlusion (DC only). Radius 0: no contribution.
//!   - *OL fit*: 20000 seeded configurations of 1 to 64 spheres (log-uniform count, uniform
//!     directions, `sin(theta_s)` uniform in `[0.02, 0.98]`), `exp(f^)` by the accurate method,
//!     least squares per `|f^|` entry (64 entries over `[0, 8]`, tent weights). Because
//!     `1 . f^ = 0` the normal equations decouple into two ratios.
//!   - *PS* scales `f^` into `|f^| <= 1` (then squares back) so its 8-term series stays inside its
//!     radius of accuracy; *HYB* scales into `|f^| <= 1/4` before OL. Both thresholds are
//!     parameters of `ExpMethod`; the report shows their cost and error.
//!   - *Overlap* (issue 16): summing one log per sphere counts every shared direction twice,
//!     and hundreds of crowded spheres pile up their ringing until `exp` leaves the range of a
//!     visibility (400 scattered spheres: DC 121 with HYB at order 4; 300 coincident: 16).
//!     [`overlap`] drops caps inside another (exact) and merges near-coincident ones into
//!     their bounding cap when it grows the larger one's solid angle by at most 10%; the
//!     crowds then stay within 1.05 of full visibility at every order and method (OL: 1.3),
//!     with errors of 0.37 and 0.06 at order 4, and random configurations get slightly
//!     *better* (64 spheres: 0.25 to 0.23). Chosen over a ringing-free table ([`bounded`]:
//!     bounded by construction, but 3 to 5 times the error on ordinary configurations) and
//!     Hanning-windowed logs (worse everywhere with merging on); `prt report exp` prints all
//!     of them against the exact union of caps.

pub mod bounded;
pub mod lanes;
pub mod logexp;
pub mod methods;
pub mod overlap;
pub mod spheres;
pub mod stiff;
pub mod tables;
pub mod truth;

pub use logexp::{exp_accurate, log, EIGEN_FLOOR, SQRT_4PI};
pub use methods::{exp, exp_with, ExpMethod};
pub use overlap::Overlap;
pub use spheres::{accumulate_log, sphere_visibility};
pub use tables::HasTables;
pub use truth::union_visibility;
