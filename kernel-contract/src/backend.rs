//! The Backend trait: what a device must do for the pipelines, at the level of their named
//! kernels (see [`crate::kernels`]) rather than of a graphics API, so the CPU can implement
//! it with plain functions and the GPU backends with compute shaders.
//!
//! Buffers are arrays of 32-bit words (f32 or u32 as each kernel's bindings state).
//! `dispatch` and `raster` may run asynchronously; `read_buffer` and `sync` wait for all
//! work submitted before them.

use crate::kernels::{Dispatch, Kernel};

/// A rendered frame of linear RGB radiance, as [`Backend::raster`] returns it.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major, row 0 at the top: the mean of the pixel's samples (samples no triangle
    /// covered hold the pass's clear colour).
    pub color: Vec<[f32; 3]>,
    /// Per pixel, the fraction of its samples some triangle covered (0 background, 1 fully
    /// covered; quarters with 4x MSAA): what compositing over a background needs.
    pub coverage: Vec<f32>,
}

/// What runs the kernels.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AdapterInfo {
    /// The backend's name as `--backend` spells it (`cpu`, `wgpu`, `vulkan`).
    pub backend: &'static str,
    /// The device (`llvmpipe (LLVM ...)`, a GPU's name, or the CPU's thread count).
    pub device: String,
    /// Driver name and version where the API reports them.
    pub driver: String,
}

/// Why a backend call failed.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    #[error("no adapter: {0}")]
    /// No device to run on (no driver, no suitable adapter).
    NoAdapter(String),
    #[error("kernel {kernel} is not supported here: {reason}")]
    /// The backend cannot run this kernel (its order, its exp method).
    Unsupported {
        /// The kernel's name.
        kernel: &'static str,
        /// Why not.
        reason: String,
    },
    #[error("kernel {kernel}: {reason}")]
    /// The buffers of a dispatch do not fit the kernel's contract.
    Bindings {
        /// The kernel's name.
        kernel: &'static str,
        /// What does not fit.
        reason: String,
    },
    #[error("device: {0}")]
    /// Any other failure of the device or its API.
    Device(String),
    #[error("{what}: out of memory ({source})")]
    /// The device or the host ran out of memory for an API call.
    OutOfMemory {
        /// The call that failed.
        what: String,
        /// The API's own error (e.g. `ash::vk::Result`), kept typed.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("{what}: the device was lost ({source})")]
    /// The device was lost (a driver reset or hang); nothing on it can be used again.
    DeviceLost {
        /// The call that failed.
        what: String,
        /// The API's own error, kept typed.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("{what}: {source}")]
    /// Another failed API call.
    Api {
        /// The call that failed.
        what: String,
        /// The API's own error, kept typed.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("buffer {label} needs {bytes} bytes; this device binds at most {limit} bytes per storage buffer (a smaller scene, a lower order, or the cpu backend)")]
    /// A buffer beyond what the device can bind.
    TooLarge {
        /// The buffer's label.
        label: &'static str,
        /// Bytes it needs.
        bytes: u64,
        /// Bytes the device binds at most.
        limit: u64,
    },
}

impl BackendError {
    /// [`BackendError::TooLarge`] when `words` 32-bit words exceed `limit` bytes.
    pub fn check_size(label: &'static str, words: usize, limit: u64) -> Result<(), Self> {
        let bytes = 4 * words as u64;
        if bytes > limit {
            Err(Self::TooLarge {
                label,
                bytes,
                limit,
            })
        } else {
            Ok(())
        }
    }
}

/// The raster pass: indexed triangles with per-vertex linear RGB, depth-tested, into a
/// `width x height` image cleared to `clear` (rules: `backend-cpu`'s `raster` module), with
/// `samples` samples per pixel resolved to their mean.
#[derive(Clone, Debug, PartialEq)]
pub struct RasterPass {
    /// Pixels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// World to clip space, column-major.
    pub view_projection: [f32; 16],
    /// Linear RGB of the background.
    pub clear: [f32; 3],
    /// Samples per pixel: 1 (at the pixel center) or [`MSAA_SAMPLES`] (at
    /// [`STANDARD_SAMPLE_POSITIONS_4X`]).
    pub samples: u32,
}

/// The multisampled raster pass's samples per pixel.
pub const MSAA_SAMPLES: u32 = 4;

/// Where the 4 samples of a pixel lie, from its top-left corner in pixels (y down): the
/// standard positions of Vulkan (`standardSampleLocations`), D3D and Metal, which the GPU
/// backends get from their devices and the CPU rasterizer uses. All are multiples of 1/16,
/// exact on the rasterizer's 1/256 grid. Coverage and depth are taken at each sample;
/// colour is interpolated once per pixel at its center (no sample shading, no centroid), as
/// GPUs shade a multisampled pixel.
pub const STANDARD_SAMPLE_POSITIONS_4X: [[f32; 2]; 4] = [
    [0.375, 0.125],
    [0.875, 0.375],
    [0.125, 0.625],
    [0.625, 0.875],
];

/// The sample positions of a pass of `samples` samples per pixel (1: the center).
pub fn sample_positions(samples: u32) -> &'static [[f32; 2]] {
    if samples == MSAA_SAMPLES {
        &STANDARD_SAMPLE_POSITIONS_4X
    } else {
        &[[0.5, 0.5]]
    }
}

/// Set to `1` to time stages by device timestamps on software devices too (llvmpipe and
/// other CPU adapters), whose timestamps undercount compute work: measured on llvmpipe, the
/// accumulate stage reads 4 ms by timestamps against 45 ms by waiting for it. Backends
/// leave timestamps off on such devices otherwise.
pub const DEVICE_TIMESTAMPS_ENV: &str = "PRT_DEVICE_TIMESTAMPS";

/// Whether a backend uses timestamp queries on a device (`software`: a CPU adapter).
pub fn timestamps_wanted(software: bool) -> bool {
    !software || std::env::var(DEVICE_TIMESTAMPS_ENV).is_ok_and(|v| v == "1")
}

/// How often a backend has submitted work to its device and waited on the host for it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SubmitCounts {
    /// Queue submissions.
    pub submissions: u64,
    /// Host waits for the device (fences, polls).
    pub waits: u64,
}

impl std::ops::Sub for SubmitCounts {
    type Output = SubmitCounts;
    fn sub(self, earlier: SubmitCounts) -> SubmitCounts {
        SubmitCounts {
            submissions: self.submissions - earlier.submissions,
            waits: self.waits - earlier.waits,
        }
    }
}

/// A device that runs the pipelines' kernels.
pub trait Backend {
    /// A buffer of 32-bit words on the device.
    type Buffer;

    /// What runs the kernels.
    fn adapter_info(&self) -> AdapterInfo;

    /// A zeroed buffer of `words` 32-bit words (at least one).
    fn create_buffer(
        &self,
        label: &'static str,
        words: usize,
    ) -> Result<Self::Buffer, BackendError>;

    /// Replaces the buffer's leading `data.len()` words.
    fn write_buffer(&self, buffer: &Self::Buffer, data: &[u32]) -> Result<(), BackendError>;

    /// The buffer's words, after all submitted work.
    fn read_buffer(&self, buffer: &Self::Buffer) -> Result<Vec<u32>, BackendError>;

    /// Whether this backend runs `kernel` at all (its order, its exp method); a kernel it
    /// does not support fails `prepare` and `dispatch` with [`BackendError::Unsupported`].
    fn supports(&self, kernel: &Kernel) -> bool;

    /// Gets `kernel` ready to run (compiles its shader, builds its constant tables), so the
    /// first dispatch is not slower than the rest. Dispatch prepares on demand otherwise.
    fn prepare(&self, kernel: &Kernel) -> Result<(), BackendError>;

    /// Runs one kernel launch; its bindings were checked against the kernel's contract when
    /// the [`Dispatch`] was made, so a backend binds slot `k` at binding number `k`.
    fn dispatch(&self, dispatch: &Dispatch<'_, Self::Buffer>) -> Result<(), BackendError>;

    /// Rasterises `indices` (three `u32` per triangle) over `positions` (four f32 per
    /// vertex, `w` ignored) with `colors` (four f32 per vertex, RGB used).
    fn raster(
        &self,
        pass: &RasterPass,
        positions: &Self::Buffer,
        colors: &Self::Buffer,
        indices: &Self::Buffer,
        triangles: u32,
    ) -> Result<Image, BackendError>;

    /// Waits for all submitted work.
    fn sync(&self) -> Result<(), BackendError>;

    /// Several buffers' words after all submitted work, in one round trip where the device
    /// allows it.
    fn read_buffers(&self, buffers: &[&Self::Buffer]) -> Result<Vec<Vec<u32>>, BackendError> {
        buffers.iter().map(|b| self.read_buffer(b)).collect()
    }

    /// The device time in seconds of each dispatch and raster pass of the last completed
    /// submission, in recording order with the kernel's name (`"raster"` for the pass),
    /// where the device has timestamp queries; `None` elsewhere.
    fn device_times(&self) -> Option<Vec<(&'static str, f64)>> {
        None
    }

    /// Submissions and host waits since the backend was made (zero for a backend without a
    /// device queue, the CPU).
    fn submit_counts(&self) -> SubmitCounts {
        SubmitCounts::default()
    }
}
