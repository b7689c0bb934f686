//! # field-bake: everything precomputed, by ray tracing
//!
//! - [`format`](mod@format): the versioned, checksummed file format of baked data (atomic writes, typed
//!   errors for truncated, corrupt, wrong-kind, wrong-version and wrong-order files).
//! - [`rays`]: the ray-casting layer on obvhs (compressed wide BVH), batched occlusion queries
//!   with rayon, deterministic direction sets.
//! - [`transfer`]: static PRT transfer per vertex (Sloan 2002), unshadowed and shadowed,
//!   `T_i = (1/pi) integral y_i(w) V(w) max(0, n.w) dw`.
//!
//! - [`reference`](mod@reference): ray-traced reference shading of posed scenes (the ground truth of error
//!   reports), with a standard error per point.
//! - [`oof`]: object occlusion fields on concentric shells (Zhou 2005), with interpolation.
//!
//! Meshes come from sphere-fit's validated [`sphere_fit::Mesh`].

pub mod format;
pub mod oof;
pub mod rays;
pub mod reference;
pub mod transfer;

pub use format::{Array, BakeFile, FormatError, Kind};
