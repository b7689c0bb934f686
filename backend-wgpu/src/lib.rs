//! # backend-wgpu: the pipelines on wgpu (Vulkan), headless
//!
//! [`WgpuBackend`] implements [`runtime::Backend`] with wgpu 30: every kernel of
//! `runtime::kernels` is a WGSL compute shader, and the raster pass a render pipeline.
//!
//! Design decisions:
//! - One WGSL source for both GPU backends: `shaders/kernels.wgsl` holds the kernels in
//!   sections; `shaders/sh.wgsl` (written by sh-codegen from sh-core's generated code) holds
//!   the basis, products and squares per order; the prelude's constants (zonal scale, clamped
//!   cosine) come from sh-core. A module is composed per kernel and order (2..=6) and cached.
//! - Constant tables (the sphere log table, the OL table) are uploaded once per order from
//!   sh-exp's f32 tables, the same numbers the CPU backend reads.
//! - Each dispatch is its own submission with its own bind group; `sync` waits on the device.
//!   Simple and correct; batching is a later optimisation.
//! - Readback pads texture rows to `COPY_BYTES_PER_ROW_ALIGNMENT` inside `raster.rs` only.
//! - The accurate exp (an f64 eigen-decomposition) is CPU-only and reported as unsupported.
//! - File names follow the other backends': `device.rs`, `kernels.rs`, `raster.rs`.

mod device;
mod kernels;
mod raster;

pub use device::{WgpuBackend, WgpuBuffer};
pub use kernels::ORDERS;
