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

/// View directions [`mean_projected_area`] averages over (a Fibonacci spiral on the upper
/// hemisphere: a union's shadow seen along `w` and along `-w` has the same area).
pub const PROJECTION_DIRECTIONS: usize = 64;

/// Points per disc [`mean_projected_area`] counts a shadow's area with (a sunflower
/// pattern, even in area): a single sphere comes out within 1% of `pi r^2`.
pub const PROJECTION_DISC_POINTS: usize = 512;

/// The area of the shadow the union of `spheres` casts on a plane, averaged over the
/// directions of view: what a union far away occludes of a receiver's sky (its solid angle
/// times the distance squared), on average over where the receiver stands. For each of
/// [`PROJECTION_DIRECTIONS`] directions, disc by disc, the part of its area that no disc
/// before it covers, counted at [`PROJECTION_DISC_POINTS`] points (so the count's accuracy
/// does not fall with the spread of the set); `pi r^2` for one sphere, the sum of the discs
/// for spheres far apart, less where they overlap.
pub fn mean_projected_area(spheres: &[Sphere]) -> f64 {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let pattern: Vec<[f64; 2]> = (0..PROJECTION_DISC_POINTS)
        .map(|k| {
            let radius = ((k as f64 + 0.5) / PROJECTION_DISC_POINTS as f64).sqrt();
            let angle = golden * k as f64;
            [radius * angle.cos(), radius * angle.sin()]
        })
        .collect();
    let mut total = 0.0;
    for k in 0..PROJECTION_DIRECTIONS {
        let z = (k as f64 + 0.5) / PROJECTION_DIRECTIONS as f64;
        let ring = (1.0 - z * z).sqrt();
        let phi = golden * k as f64;
        let w = DVec3::new(ring * phi.cos(), ring * phi.sin(), z);
        let u = w.any_orthonormal_vector();
        let v = w.cross(u);
        let discs: Vec<[f64; 3]> = spheres
            .iter()
            .map(|s| [s.center.dot(u), s.center.dot(v), s.radius])
            .collect();
        for (i, d) in discs.iter().enumerate() {
            let uncovered = pattern
                .iter()
                .filter(|q| {
                    let (x, y) = (d[0] + d[2] * q[0], d[1] + d[2] * q[1]);
                    !discs[..i].iter().any(|e| {
                        let (dx, dy) = (x - e[0], y - e[1]);
                        dx * dx + dy * dy <= e[2] * e[2]
                    })
                })
                .count();
            total += std::f64::consts::PI * d[2] * d[2] * uncovered as f64
                / PROJECTION_DISC_POINTS as f64;
        }
    }
    total / PROJECTION_DIRECTIONS as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(x: f64, radius: f64) -> Sphere {
        Sphere {
            center: DVec3::new(x, 0.3, -0.2),
            radius,
        }
    }

    #[test]
    fn a_sphere_casts_its_disc_and_overlap_is_counted_once() {
        let disc = std::f64::consts::PI * 0.25;
        let one = mean_projected_area(&[sphere(0.0, 0.5)]);
        assert!((one / disc - 1.0).abs() < 0.01, "{one} against {disc}");
        let same = mean_projected_area(&[sphere(0.0, 0.5), sphere(0.0, 0.5)]);
        assert!((same / disc - 1.0).abs() < 0.01, "coincident: {same}");
        // Far apart: two discs, less the few directions along the line where they overlap.
        let apart = mean_projected_area(&[sphere(-5.0, 0.5), sphere(5.0, 0.5)]) / disc;
        assert!((1.9..2.0).contains(&apart), "apart: {apart}");
        // Touching: between one and two discs.
        let touching = mean_projected_area(&[sphere(-0.5, 0.5), sphere(0.5, 0.5)]) / disc;
        assert!((1.4..1.9).contains(&touching), "touching: {touching}");
        assert_eq!(mean_projected_area(&[]), 0.0);
    }
}
