//! # field-bake: everything precomputed, by ray tracing
//!
//! - [`format`](mod@format): the versioned, checksummed file format of baked data (atomic writes, typed
//!   errors for truncated, corrupt, wrong-kind, wrong-version and wrong-order files).
//! - [`bvh8`]: an 8-wide BVH (obvhs's binary BVH collapsed) with AVX2 box tests and 4-wide
//!   triangle tests, what [`rays`] traces on.
//! - [`rays`]: the ray-casting layer, batched occlusion queries
//!   with rayon, deterministic direction sets.
//! - [`transfer`]: static PRT transfer per vertex (Sloan 2002), unshadowed and shadowed,
//!   `T_i = (1/pi) integral y_i(w) V(w) max(0, n.w) dw`.
//!
//! - [`reference`](mod@reference): ray-traced reference shading of posed scenes (the ground truth of error
//!   reports), with a standard error per point.
//! - [`oof`]: object occlusion fields on concentric shells (Zhou 2005), with interpolation.
//!
//! Meshes come from sphere-fit's validated [`sphere_fit::Mesh`].
//!
//! ## Algorithm notes
//!
//! (Moved here from ARCHITECTURE.md: the decisions this crate implements, with the measurements behind them.)
//!
//! - **Baked files** (field-bake): a 64-byte header (magic, version, kind, order, dimensions,
//!   source-mesh FNV-1a hash, section count, payload length, CRC-32) and named little-endian
//!   sections. The CRC covers the header too: the property test found that header damage (the
//!   dimensions) otherwise passed unnoticed. Writes go to `FILE.tmp`, then a rename.
//! - **Transfer integration**: a Fibonacci direction set turned by a seeded rotation per vertex;
//!   the unshadowed integral computed alongside is compared with its closed form, and that RMS
//!   difference is the error estimate stored in the file.
//! - **Shell fields**: 16 shells, radii geometric from 0.2 R to 8 R, each a 6 x 16 x 16 cube-face
//!   grid (OpenGL face convention of sh-core's env module); lookup linear in ln r, bilinear within
//!   a face (clamped at edges); innermost/outermost shell values below/above the range. Radiance
//!   fields store the per-unit-radiance projection of the light's shape (the complement of its
//!   visibility) and the RGB radiance beside it. Optional f16 storage.

pub mod bvh8;
pub mod format;
pub mod oof;
pub mod rays;
pub mod reference;
pub mod transfer;

pub use format::{Array, BakeFile, FormatError, Kind};
