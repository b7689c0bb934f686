//! The ray-casting layer: an 8-wide BVH ([`crate::bvh8`]) over a mesh's triangles,
//! occlusion and closest-hit queries, and deterministic direction sets.

use glam::DVec3;
use obvhs::ray::Ray;
use sphere_fit::Mesh;

use crate::bvh8::{v3a, Bvh8};

/// A static mesh ready for ray queries (f32, like every GPU ray tracer).
pub struct RayScene {
    bvh: Bvh8,
}

impl RayScene {
    /// Builds the BVH over `mesh`'s triangles.
    pub fn new(mesh: &Mesh) -> Self {
        Self {
            bvh: Bvh8::new(&mesh.bvh_triangles()),
        }
    }

    /// Whether the segment from `origin` along the unit `direction` hits anything before `tmax`.
    #[inline]
    pub fn occluded(&self, origin: DVec3, direction: DVec3, tmax: f64) -> bool {
        self.bvh
            .occluded(&Ray::new(v3a(origin), v3a(direction), 0.0, tmax as f32))
    }

    /// The closest hit `(distance, triangle)` along the ray, if any.
    pub fn closest_hit(&self, origin: DVec3, direction: DVec3) -> Option<(f64, usize)> {
        self.bvh
            .closest_hit(&Ray::new_inf(v3a(origin), v3a(direction)))
            .map(|(t, k)| (t as f64, k))
    }
}

/// `count` near-uniform unit directions on the sphere (Fibonacci lattice), deterministic.
pub fn fibonacci_sphere(count: usize) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..count)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / count as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * i as f64;
            DVec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}
