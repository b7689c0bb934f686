//! # runtime: the per-frame pipelines, written once over a backend
//!
//! - [`backend`]: the [`Backend`] trait, at the level of the pipelines' named kernels.
//! - [`kernels`]: each kernel's parameters, bindings and semantics (the contract every
//!   backend implements; `backend-cpu` is the reference implementation).
//! - [`shexp`]: the SHEXP pipeline (skin, bound clusters, accumulate log with culling, exp,
//!   shade, raster), generic over the backend.
//! - [`fields`]: baked occlusion and radiance fields, cached on disk with stale and
//!   corrupt files detected and rebuilt.
//! - [`reference`]: ray-traced ground truth for the same frame and its error statistics.
//! - [`image`]: frames and their PNG/EXR output; [`timing`]: time per stage.
//!
//! Design decisions:
//! - The trait sits above the graphics APIs and below the pipelines: buffers of 32-bit
//!   words, named kernels, one raster pass, readback, sync. A CPU backend can honour that
//!   with plain functions; GPU backends map kernels to compute pipelines. The pipelines own
//!   the order of stages and all host work (animation), so every backend runs the same plan.
//! - The trait lives here, with the pipelines, rather than in a crate of its own: the
//!   kernels' contract is the pipelines' contract, and both change together. Backends depend
//!   on this crate; this crate depends on no backend.
//! - Constant tables (the sphere log table, the OL table, the clamped cosine) are not
//!   bindings: each backend takes them from sh-exp and sh-core for the kernel's order, so
//!   one source feeds CPU and GPU alike.

pub mod backend;
pub mod fields;
pub mod image;
pub mod kernels;
pub mod reference;
pub mod shells;
pub mod shexp;
pub mod timing;

pub use backend::{AdapterInfo, Backend, BackendError, RasterPass};
pub use kernels::Kernel;
pub use shexp::{Dispatch, FrameResult, PairStats, Plan, ShexpPipeline, VertexData};

/// Why the runtime failed.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error(transparent)]
    Backend(#[from] BackendError),
    #[error("{0}")]
    Scene(String),
}
