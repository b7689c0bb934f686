//! The ray-casting layer: an obvhs compressed wide BVH (CWBVH) over a mesh's triangles,
//! occlusion and closest-hit queries, and deterministic direction sets.

use std::time::Duration;

use glam::{DVec3, Vec3A};
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use sphere_fit::Mesh;

/// A static mesh ready for ray queries (f32, like every GPU ray tracer).
pub struct RayScene {
    bvh: CwBvh,
    /// Triangles in the BVH's primitive order, so traversal reads them without indirection.
    ordered: Vec<Triangle>,
}

fn v3a(p: DVec3) -> Vec3A {
    Vec3A::new(p.x as f32, p.y as f32, p.z as f32)
}

impl RayScene {
    /// Builds the BVH over `mesh`'s triangles.
    pub fn new(mesh: &Mesh) -> Self {
        let triangles = mesh.bvh_triangles();
        let bvh = build_cwbvh_from_tris(
            &triangles,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let ordered = bvh
            .primitive_indices
            .iter()
            .map(|&i| triangles[i as usize])
            .collect();
        Self { bvh, ordered }
    }

    /// Whether the segment from `origin` along the unit `direction` hits anything before `tmax`.
    #[inline]
    pub fn occluded(&self, origin: DVec3, direction: DVec3, tmax: f64) -> bool {
        let ray = Ray::new(v3a(origin), v3a(direction), 0.0, tmax as f32);
        !self
            .bvh
            .ray_traverse_miss(ray, |ray, id| self.ordered[id].intersect(ray))
    }

    /// The closest hit `(distance, triangle)` along the ray, if any.
    pub fn closest_hit(&self, origin: DVec3, direction: DVec3) -> Option<(f64, usize)> {
        let ray = Ray::new_inf(v3a(origin), v3a(direction));
        let mut hit = RayHit::none();
        let found = self
            .bvh
            .ray_traverse(ray, &mut hit, |ray, id| self.ordered[id].intersect(ray));
        found.then(|| {
            (
                hit.t as f64,
                self.bvh.primitive_indices[hit.primitive_id as usize] as usize,
            )
        })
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
