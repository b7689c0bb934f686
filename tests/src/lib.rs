//! # conformance: what every backend must do, written once
//!
//! Bodies: [`shexp`] (sphere blockers) and [`psf`] (occlusion fields), re-exported here.
//!
//! Each test body is a generic function over [`runtime::Backend`]; the test files
//! instantiate them per backend with [`backend_tests!`] (the CubeCL and burn pattern).
//! Physical checks (against closed forms and ray-traced references) live here so each
//! backend answers to the same ground truth.

pub mod psf;
pub mod scenes;
pub mod shexp;

/// Emits one `#[test]` per named body for a backend: `backend_tests!(cpu,
/// backend_cpu::CpuBackend::new(), [unoccluded_receiver_is_unshadowed, ...]);`.
#[macro_export]
macro_rules! backend_tests {
    ($backend:ident, $make:expr, [$($body:ident),* $(,)?]) => {
        mod $backend {
            $(
                #[test]
                fn $body() {
                    let backend = $make;
                    $crate::$body(&backend);
                }
            )*
        }
    };
}

pub use psf::*;
pub use shexp::*;
