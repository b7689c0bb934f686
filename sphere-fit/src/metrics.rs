//! Quality of a sphere set, by Monte-Carlo sampling with a stated standard error.

use glam::DVec3;
use rayon::prelude::*;
use sh_core::sampling::SplitMix64;

use crate::fit::Sphere;
use crate::query::SurfaceQuery;
use crate::Mesh;

/// Volumes as fractions of the mesh volume, and the one-sided Hausdorff distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quality {
    /// Volume of the spheres outside the mesh / mesh volume.
    pub outside: f64,
    /// Volume of the mesh not covered by any sphere / mesh volume.
    pub uncovered: f64,
    /// One standard error of either fraction.
    pub standard_error: f64,
    /// Largest distance from the union's surface to the mesh surface / bounding-box diagonal.
    pub hausdorff: f64,
}

/// Measures `spheres` against `mesh` with `samples` uniform points in the union of their
/// bounding boxes, and 64 points per sphere on the union's surface.
pub fn quality(
    mesh: &Mesh,
    query: &SurfaceQuery,
    spheres: &[Sphere],
    samples: usize,
    seed: u64,
) -> Quality {
    let (mut lo, mut hi) = mesh.bounds().expect("validated meshes are not empty");
    for s in spheres {
        lo = lo.min(s.center - DVec3::splat(s.radius));
        hi = hi.max(s.center + DVec3::splat(s.radius));
    }
    let mut rng = SplitMix64::new(seed);
    let points: Vec<DVec3> = (0..samples)
        .map(|_| lo + (hi - lo) * DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()))
        .collect();
    let inside = query.inside_many(&points);
    let (mut in_mesh, mut outside, mut uncovered) = (0usize, 0usize, 0usize);
    for (p, &i) in points.iter().zip(&inside) {
        let in_spheres = spheres.iter().any(|s| s.contains(*p));
        in_mesh += usize::from(i);
        outside += usize::from(in_spheres && !i);
        uncovered += usize::from(i && !in_spheres);
    }
    let mesh_count = in_mesh.max(1) as f64;
    // Counts are close to Poisson: a fraction X / M has a standard error near sqrt(X) / M.
    let standard_error = (outside.max(uncovered).max(1) as f64).sqrt() / mesh_count;
    // Points on each sphere that no other sphere contains: the union's surface.
    let surface: Vec<DVec3> = spheres
        .iter()
        .enumerate()
        .flat_map(|(k, s)| {
            let mut rng = SplitMix64::new(seed ^ (k as u64 + 1));
            (0..64).map(move |_| {
                let d = rng.direction();
                (k, s.center + s.radius * DVec3::new(d[0], d[1], d[2]))
            })
        })
        .filter(|(k, p)| {
            spheres
                .iter()
                .enumerate()
                .all(|(j, s)| j == *k || !s.contains(*p))
        })
        .map(|(_, p)| p)
        .collect();
    let hausdorff = surface
        .par_iter()
        .map(|p| query.distance(*p))
        .reduce(|| 0.0, f64::max);
    let (mesh_lo, mesh_hi) = mesh.bounds().expect("validated meshes are not empty");
    Quality {
        outside: outside as f64 / mesh_count,
        uncovered: uncovered as f64 / mesh_count,
        standard_error,
        hausdorff: hausdorff / (mesh_hi - mesh_lo).length().max(f64::MIN_POSITIVE),
    }
}
