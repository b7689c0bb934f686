//! # backend-vulkan: the pipelines on raw Vulkan (ash), headless
//!
//! [`VulkanBackend`] implements [`kernel_contract::Backend`] with ash 0.38 and nothing between it and
//! the driver: instance and device selection without a surface, buffers, descriptor sets,
//! compute and graphics pipelines, command buffers, fences, readback, destruction on drop.
//!
//! Design decisions:
//! - Shaders: the same WGSL as backend-wgpu (gpu-kernels), compiled to SPIR-V by naga in
//!   this crate's build script; set `g` / binding `b` as in WGSL; naga's
//!   `ADJUST_COORDINATE_SPACE` negates clip `y`, so the viewport is an ordinary
//!   positive-height one (see `build.rs`).
//! - Memory: every buffer has its own allocation (the pipelines create a few dozen, far
//!   below `maxMemoryAllocationCount`, at least 4096 on every driver). On a discrete GPU
//!   storage buffers live in device-local memory (shaders read host-visible memory across
//!   the bus there): zeroed with `vkCmdFillBuffer`, written with `vkCmdUpdateBuffer` (up to
//!   64 KiB) or a recorded copy from a staging buffer kept until the submission completes,
//!   read through a staging copy (`read_buffers`: every copy in one submission). On unified
//!   memory (integrated GPUs, lavapipe) they are host-visible and coherent, mapped for life,
//!   so writes and readback are plain copies. `PRT_VULKAN_MEMORY=device-local|host-visible`
//!   chooses (the suite runs the staging path on lavapipe that way). Uniform buffers (the
//!   parameter ring, the camera) stay host-visible; render targets are device-local.
//! - Descriptor sets: a compute dispatch's set is written once per pipeline layout and set of
//!   buffers and bound again every frame (the parameter block's slot in the ring is a
//!   dynamic offset), freed when one of its buffers is destroyed; the default scene holds 9.
//! - Synchronisation: dispatches and the raster pass are recorded into one pending command
//!   buffer, each followed by a memory barrier (shader, transfer and attachment writes to
//!   every later read); it is submitted with a fence and waited on when the host needs a
//!   result (a readback, `sync`, a buffer destroyed while work is pending, a full parameter
//!   ring, the backend dropped), ending with a barrier to the host. A frame is one
//!   submission and one wait. Parameter blocks take distinct slots of a uniform ring, so the
//!   host writes a slot no pending command reads; buffer writes while work is pending are
//!   recorded with `vkCmdUpdateBuffer` (up to 64 KiB; larger ones wait first), so they land in
//!   program order. Where the queue has timestamps, every pass sits between two
//!   `vkCmdWriteTimestamp`s, read after the fence (`Backend::device_times`); not on CPU
//!   devices unless `PRT_DEVICE_TIMESTAMPS=1` (their timestamps undercount compute work).
//! - Lifetime: the device and instance live in a shared, reference-counted part that every
//!   buffer holds, so they are destroyed after the last buffer whatever order values are
//!   dropped in.
//! - Validation: with `PRT_VULKAN_VALIDATION=1` the Khronos validation layer is enabled (an
//!   error if it is not installed) and every warning or error it reports is recorded;
//!   [`VulkanBackend::validation_messages`] returns them and the conformance suite fails on
//!   any.
//! - File names follow the other backends': `device.rs`, `raster.rs`.
//!
//! ## Algorithm notes
//!
//! (Moved here from ARCHITECTURE.md: the decisions this crate implements, with the measurements behind them.)
//!
//! - **Vulkan** (backend-vulkan): SPIR-V 1.3 from naga at build time, `@group/@binding` as
//!   set/binding; naga's `ADJUST_COORDINATE_SPACE` negates clip `y` so the viewport stays
//!   positive (wgpu-hal flips the viewport instead); the conformance suite checks the image is
//!   upright. Buffers each get their own host-visible, coherent allocation, mapped for life
//!   (a few dozen per scene, far below `maxMemoryAllocationCount`; writes and readback are
//!   copies); render targets are device-local. A frame is one command buffer with a barrier
//!   after each command, submitted with a fence and waited on once. The device lives in
//!   a reference-counted part every buffer holds, so no drop order can use a destroyed device.
//!   Under `PRT_VULKAN_VALIDATION=1` the Khronos layer is on and every warning or error is
//!   recorded; the suite fails on any (test-all runs it so), and a test provokes one misuse to
//!   prove messages are caught.

mod device;
mod raster;
mod spirv {
    include!(concat!(env!("OUT_DIR"), "/spirv/spirv.rs"));
}

pub use device::{VulkanBackend, VulkanBuffer, MEMORY_ENV, VALIDATION_ENV};
