//! Quality of a sphere set, by Monte-Carlo sampling with a stated standard error: volumes
//! (outside, uncovered), and the surface coverage the volumes cannot see (a thin tail that
//! no sphere reaches is little volume but a whole missing shadow).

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
    /// Fractions of the mesh surface (area-weighted samples) within 1%, 2% and 5% of the
    /// diagonal from the union of the spheres.
    pub surface_within: [f64; 3],
    /// Two-sided Hausdorff distance between the union's surface and the mesh surface /
    /// diagonal: the larger of [`Quality::hausdorff`] and the farthest surface sample.
    pub hausdorff_two_sided: f64,
}

/// Surface samples [`quality`] draws (area-weighted, seeded).
pub const SURFACE_SAMPLES: usize = 20_000;

/// The thresholds of [`Quality::surface_within`], as fractions of the diagonal.
pub const SURFACE_THRESHOLDS: [f64; 3] = [0.01, 0.02, 0.05];

/// `count` points on the mesh surface, area-weighted (seeded).
pub fn surface_samples(mesh: &Mesh, count: usize, seed: u64) -> Vec<DVec3> {
    oriented_surface_samples(mesh, count, seed ^ 0x5EED_5A4F)
        .into_iter()
        .map(|(p, _)| p)
        .collect()
}

/// `count` area-weighted points on the mesh surface with the unit normal of their triangle
/// (seeded; none for a mesh without area).
pub fn oriented_surface_samples(mesh: &Mesh, count: usize, seed: u64) -> Vec<(DVec3, DVec3)> {
    let mut total = 0.0;
    let cumulative: Vec<f64> = (0..mesh.triangles.len())
        .map(|t| {
            let [a, b, c] = mesh.corners(t);
            total += 0.5 * (b - a).cross(c - a).length();
            total
        })
        .collect();
    if total <= 0.0 {
        return Vec::new();
    }
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .map(|_| {
            let target = rng.uniform() * total;
            let t = cumulative
                .partition_point(|&c| c <= target)
                .min(cumulative.len() - 1);
            let [a, b, c] = mesh.corners(t);
            let (mut u, mut v) = (rng.uniform(), rng.uniform());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let normal = (b - a).cross(c - a).normalize_or_zero();
            (a + (b - a) * u + (c - a) * v, normal)
        })
        .collect()
}

/// Distance from `p` to the union of `spheres` (0 inside).
pub fn distance_to_union(p: DVec3, spheres: &[Sphere]) -> f64 {
    spheres
        .iter()
        .map(|s| (p - s.center).length() - s.radius)
        .fold(f64::INFINITY, f64::min)
        .max(0.0)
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
    let diagonal = (mesh_hi - mesh_lo).length().max(f64::MIN_POSITIVE);
    let on_surface = surface_samples(mesh, SURFACE_SAMPLES, seed);
    let gaps: Vec<f64> = on_surface
        .par_iter()
        .map(|p| distance_to_union(*p, spheres) / diagonal)
        .collect();
    let within = SURFACE_THRESHOLDS.map(|limit| {
        gaps.iter().filter(|&&g| g <= limit).count() as f64 / gaps.len().max(1) as f64
    });
    let farthest = gaps.iter().copied().fold(0.0, f64::max);
    Quality {
        outside: outside as f64 / mesh_count,
        uncovered: uncovered as f64 / mesh_count,
        standard_error,
        hausdorff: hausdorff / diagonal,
        surface_within: within,
        hausdorff_two_sided: (hausdorff / diagonal).max(farthest),
    }
}
