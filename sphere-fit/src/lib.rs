//! # sphere-fit: sphere sets that hug real meshes, for SHEXP blockers
//!
//! - [`mesh`]: OBJ input with validation (non-finite positions are errors; degenerate
//!   triangles, open, non-manifold and inconsistently wound meshes are reported and fitting
//!   proceeds).
//! - [`query`]: distance to the surface (obvhs BVH) and the generalized winding number, so
//!   inside/outside survives open and non-manifold input.
//! - [`fit`](mod@fit): exactly `N` spheres by the medial method (greedy cover with inscribed balls,
//!   grown to cover) or the variational method (Lloyd-like refinement of the medial result).
//!   The coverage method ([`cover`]) picks inscribed balls as a cover of surface samples and
//!   volume together, with balls of their own for parts thinner than the grid, mends the
//!   greedy picks by swaps, then refines them variationally with the covered surface samples
//!   as a constraint, and last relocates spheres (out of the local minimum the sliding moves
//!   stop in) where that lowers the volume outside within the same constraint.
//! - [`metrics`]: outside and uncovered volume fractions, the fraction of the surface within
//!   1%, 2% and 5% of the diagonal from the union, and the one- and two-sided Hausdorff
//!   distances, by sampling with a stated standard error.
//! - [`tree`]: a bounding-sphere hierarchy over the set, for culling.
//! - [`skin`]: binding spheres to bones from per-vertex weights, and posing them (LBS).
//!
//! ## Algorithm notes
//!
//! (Moved here from ARCHITECTURE.md: the decisions this crate implements, with the measurements behind them.)
//!
//! - **Sphere fitting** (sphere-fit): inside tests use the generalized winding number, so open
//!   and badly wound meshes still have an inside; far BVH nodes use the dipole approximation
//!   (Barill et al. 2018, error below 0.02, 30x faster than the exact sum on the bunny). Both
//!   methods fit on one seeded jittered grid (80 cells along the longest side): medial = lazy
//!   greedy cover by inscribed balls, then one common inflation minimising outside + uncovered;
//!   variational = coordinate descent on centers and radii, first on outside + uncovered, then
//!   on outside alone with 5% of the medial start's uncovered samples in reserve (moves chosen by
//!   grid samples are biased toward volume the samples miss). Neither may end with more outside
//!   or uncovered grid samples than the medial start.

pub mod cover;
pub mod fit;
pub mod mesh;
pub mod metrics;
pub mod query;
pub mod skin;
pub mod tree;

pub use fit::{fit, FitParams, Method, Sphere};
pub use mesh::{Mesh, MeshReport};
pub use metrics::{quality, Quality};
pub use query::SurfaceQuery;
pub use skin::{bind, pose, Binding};
pub use tree::{SphereTree, TreeNode};

/// Errors at sphere-fit's boundary.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// A mesh that cannot be read or fitted.
    #[error("{path}: {reason}")]
    Mesh {
        /// The mesh's file (or its name).
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// Fit parameters out of range.
    #[error("{0}")]
    Parameters(String),
}
