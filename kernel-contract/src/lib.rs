//! # kernel-contract: what the pipelines ask of a backend, written once as data
//!
//! - [`backend`]: the [`Backend`] trait (buffers of 32-bit words, kernel launches, one
//!   raster pass, readback, sync), its errors and the frame it returns.
//! - [`kernels`]: every kernel's parameters and its bindings as data ([`Binding`]: name,
//!   element, extent per item, access, presence), and [`Dispatch`], a launch whose buffers
//!   are given by name and checked against those bindings when it is made.
//! - [`layout`]: the records and uniform parameter blocks that host, CPU kernels and WGSL
//!   share, each a `#[repr(C)]` struct declared once with [`gpu_struct!`].
//!
//! Design decisions:
//! - **One description, everything derived.** A binding's position in
//!   [`Kernel::bindings`] is its WGSL binding number; the CPU backend slices and checks
//!   lengths from its extent; the pipeline binds by name; the documentation table is
//!   generated and tested; gpu-kernels writes the WGSL structs from [`layout`] and its naga
//!   test checks every composed module's globals (name, binding, access, element type) and
//!   struct offsets against this crate. Swapping two bindings anywhere fails a test that
//!   needs no device.
//! - **A thin crate.** Backends depend on this crate, not on the runtime, so the GPU
//!   backends compile neither the offline ray tracer (field-bake) nor the sphere fitting
//!   nor the scene format. It depends on sh-exp only for [`sh_exp::methods::ExpMethod`],
//!   which the GPU backends need anyway for the tables they bind.
//! - **Checked once, at the edge.** [`Dispatch::new`] refuses unknown, missing, duplicate
//!   or aliased-output bindings with [`BackendError::Bindings`], so backends only map slots
//!   to their API.

pub mod backend;
pub mod kernels;
pub mod layout;

pub use backend::{
    sample_positions, timestamps_wanted, AdapterInfo, Backend, BackendError, Image, RasterPass,
    SubmitCounts, DEVICE_TIMESTAMPS_ENV, MSAA_SAMPLES, STANDARD_SAMPLE_POSITIONS_4X,
};
pub use kernels::{Access, Binding, Dispatch, Element, Extent, Kernel, Presence, GPU_ORDERS};
pub use layout::{FieldRecord, GpuStruct, SunLight, FIELD_RECORD_WORDS, SUN_LIGHT_WORDS};
