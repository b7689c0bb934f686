//! # backend-cpu: the reference backend
//!
//! The [`kernel_contract::Backend`] trait on the CPU: buffers are host vectors of words, every
//! kernel of [`kernel_contract::kernels`] is a Rust function over them in f32, parallel over items
//! with rayon, and the raster pass is [`raster`], whose rules (pixel centers, top-left fill
//! rule, 8-bit sub-pixel snapping, perspective-correct attributes, depth test) the GPU
//! backends are held to pixel for pixel.
//!
//! Design decisions:
//! - The kernels call sh-core and sh-exp's f32 code (the sphere log table lookup, zonal
//!   rotation, `exp` by each method, generated products), so the reference backend is the
//!   SH library itself, not a second implementation of it.
//! - File names follow the other backends': `device.rs` (the trait: buffers, dispatch,
//!   sync), `kernels.rs` (the kernels), `raster.rs` (the raster pass).
//! - Work is synchronous: `dispatch` returns when the kernel is done; `sync` has nothing to
//!   wait for.

mod device;
pub mod kernels;
pub mod raster;

pub use device::{CpuBackend, CpuBuffer};
