//! # runtime: the per-frame pipeline, written once over a backend
//!
//! - [`backend`] and [`kernels`]: re-exported from kernel-contract, the thin crate that
//!   holds the [`Backend`] trait and every kernel's bindings as data (backends depend on it,
//!   not on this crate).
//! - [`pipeline`]: the [`FramePipeline`] (skin, bound clusters, accumulate log with culling,
//!   exp, multiply fields, gather sources, shade, raster), generic over the backend, its
//!   state grouped by stage, each stage present only when the scene's [`Plan`] needs it.
//! - [`shells`]: sets of shell fields on a backend and their per-frame
//!   [`kernels::FieldRecord`]s; [`fields`]: baked occlusion and radiance fields, cached on
//!   disk with stale and corrupt files detected and rebuilt.
//! - [`reference`](mod@reference): ray-traced ground truth for the same frame and its error statistics.
//! - [`image`]: frames and their PNG/EXR output; [`timing`]: time per [`timing::Stage`].
//!
//! Design decisions:
//! - The trait sits above the graphics APIs and below the pipeline: buffers of 32-bit
//!   words, named kernels, one raster pass, readback, sync. A CPU backend can honour that
//!   with plain functions; GPU backends map kernels to compute pipelines. The pipeline owns
//!   the order of stages and all host work (animation), so every backend runs the same plan.
//! - The pipeline binds buffers by the contract's names ([`Dispatch::new`] checks them), never
//!   by position.
//! - Constant tables (the sphere log table, the OL table, the clamped cosine) are not
//!   bindings: each backend takes them from sh-exp and sh-core for the kernel's order, so
//!   one source feeds CPU and GPU alike.

pub mod fields;
mod host;
pub mod image;
pub mod pipeline;
pub mod reference;
pub mod shells;
pub mod timing;

pub use image::ImageFile;
pub use kernel_contract::{backend, kernels};
pub use kernel_contract::{
    AdapterInfo, Backend, BackendError, Dispatch, Kernel, RasterPass, SubmitCounts,
    DEVICE_TIMESTAMPS_ENV,
};
pub use pipeline::{
    FrameBuffers, FramePipeline, FramePose, FrameResult, PairStats, Plan, StageClock, VertexData,
};

/// Why the runtime failed.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error(transparent)]
    /// The backend failed.
    Backend(#[from] BackendError),
    #[error("{0}")]
    /// The scene cannot be run as given (the message names the object).
    Scene(String),
}
