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
//!   sync), `kernels.rs` (the kernels), `raster.rs` (the raster pass); `accumulate.rs` holds
//!   the SHEXP accumulate kernel, `exp.rs` the exp kernel, `fields.rs` the PSF
//!   field product and `shade.rs` the shading kernel, the four with a lanes path beside
//!   their scalar one.
//! - SIMD with run-time dispatch (issue 19): kernels with a lanes path ([`sh_core::lanes`])
//!   are compiled once per instruction set (`#[target_feature]`) and the backend picks one
//!   when it is made ([`CpuBackend::with_isa`], by default the best the CPU has), so one
//!   portable binary runs AVX2 where the CPU has it; the scalar path stays the reference
//!   that the conformance suite compares against.
//! - Work is synchronous: `dispatch` returns when the kernel is done; `sync` has nothing to
//!   wait for.

mod accumulate;
mod device;
mod exp;
mod fields;
pub mod kernels;
pub mod raster;
mod shade;

pub use device::{CpuBackend, CpuBuffer};
