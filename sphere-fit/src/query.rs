//! Surface queries: distance to the surface (obvhs BVH, best-first) and inside tests by the
//! generalized winding number (Jacobson et al. 2013), which stays meaningful on open,
//! non-manifold and badly wound meshes: a point is inside where the winding number is above
//! one half. It is accelerated as in Barill et al. 2018 ("fast winding numbers"): BVH nodes
//! far from the query (distance above `FAR_FIELD` times their radius) contribute their
//! area-weighted dipole; near nodes are opened down to exact per-triangle solid angles. The
//! first-order far field is off by up to about 0.02 (tests compare it with the exact sum),
//! far from the 0.5 threshold the inside test uses.

use std::time::Duration;

use glam::{DVec3, Vec3A};
use obvhs::bvh2::builder::build_bvh2_from_tris;
use obvhs::bvh2::Bvh2;
use obvhs::BvhBuildParams;
use rayon::prelude::*;

use crate::Mesh;

/// Nodes whose center is farther than this many node radii use the dipole approximation.
const FAR_FIELD: f64 = 2.5;

/// Per-BVH-node moments for the far field of the winding number.
#[derive(Clone, Copy, Default)]
struct NodeMoments {
    /// Area-weighted centroid.
    center: DVec3,
    /// Sum of the triangles' area vectors (normal times area).
    area_normal: DVec3,
    /// Radius of a ball about `center` holding the node's triangles.
    radius: f64,
}

/// A mesh prepared for distance and inside queries.
pub struct SurfaceQuery<'a> {
    mesh: &'a Mesh,
    bvh: Bvh2,
    moments: Vec<NodeMoments>,
    /// f32 bounds are conservative only up to rounding: this pads them.
    pad: f32,
}

impl<'a> SurfaceQuery<'a> {
    /// Builds the BVH and winding-number tree over `mesh`.
    pub fn new(mesh: &'a Mesh) -> Self {
        let triangles = mesh.bvh_triangles();
        let bvh = build_bvh2_from_tris(
            &triangles,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let diagonal = mesh.bounds().map_or(1.0, |(lo, hi)| (hi - lo).length());
        let moments = node_moments(mesh, &bvh);
        Self {
            mesh,
            bvh,
            moments,
            pad: (diagonal * 1e-6) as f32,
        }
    }

    /// The triangles of leaf `node`.
    fn leaf_triangles(
        &self,
        node: &obvhs::bvh2::node::Bvh2Node,
    ) -> impl Iterator<Item = usize> + '_ {
        let first = node.first_index as usize;
        self.bvh.primitive_indices[first..first + node.prim_count as usize]
            .iter()
            .map(|&t| t as usize)
    }

    /// Distance from `p` to the closest point of the surface.
    pub fn distance(&self, p: DVec3) -> f64 {
        let q = Vec3A::new(p.x as f32, p.y as f32, p.z as f32);
        let mut best = f64::MAX;
        let mut stack = vec![0u32];
        while let Some(index) = stack.pop() {
            let node = &self.bvh.nodes[index as usize];
            let (lo, hi) = (node.aabb.min - self.pad, node.aabb.max + self.pad);
            let gap = (lo - q).max(q - hi).max(Vec3A::ZERO).length() as f64;
            if gap >= best {
                continue;
            }
            if node.prim_count == 0 {
                stack.push(node.first_index);
                stack.push(node.first_index + 1);
                continue;
            }
            for t in self.leaf_triangles(node) {
                best = best.min(point_triangle_distance(p, self.mesh.corners(t)));
            }
        }
        best
    }

    /// The generalized winding number at `p` (fast: far nodes by their dipole): 1 inside a
    /// closed outward mesh, 0 outside.
    pub fn winding_number(&self, p: DVec3) -> f64 {
        let mut total = 0.0;
        let mut stack = vec![0u32];
        while let Some(index) = stack.pop() {
            let m = &self.moments[index as usize];
            let offset = m.center - p;
            let distance = offset.length();
            if distance > FAR_FIELD * m.radius {
                total += offset.dot(m.area_normal) / (distance * distance * distance);
                continue;
            }
            let node = &self.bvh.nodes[index as usize];
            if node.prim_count == 0 {
                stack.push(node.first_index);
                stack.push(node.first_index + 1);
            } else {
                total += self
                    .leaf_triangles(node)
                    .map(|t| solid_angle(self.mesh.corners(t), p))
                    .sum::<f64>();
            }
        }
        total / (4.0 * std::f64::consts::PI)
    }

    /// The exact generalized winding number: the sum over every triangle.
    pub fn winding_number_exact(&self, p: DVec3) -> f64 {
        let total: f64 = (0..self.mesh.triangles.len())
            .map(|t| solid_angle(self.mesh.corners(t), p))
            .sum();
        total / (4.0 * std::f64::consts::PI)
    }

    /// Whether `p` is inside (generalized winding number above one half).
    pub fn inside(&self, p: DVec3) -> bool {
        self.winding_number(p) > 0.5
    }

    /// Inside tests for many points, in parallel.
    pub fn inside_many(&self, points: &[DVec3]) -> Vec<bool> {
        points.par_iter().map(|p| self.inside(*p)).collect()
    }

    /// Distances for many points, in parallel.
    pub fn distance_many(&self, points: &[DVec3]) -> Vec<f64> {
        points.par_iter().map(|p| self.distance(*p)).collect()
    }
}

/// Signed solid angle of triangle `corners` seen from `p` (Van Oosterom and Strackee 1983).
fn solid_angle(corners: [DVec3; 3], p: DVec3) -> f64 {
    let [a, b, c] = corners.map(|v| v - p);
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let numerator = a.dot(b.cross(c));
    let denominator = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * numerator.atan2(denominator)
}

/// Bottom-up moments of every BVH node.
fn node_moments(mesh: &Mesh, bvh: &Bvh2) -> Vec<NodeMoments> {
    let mut moments = vec![NodeMoments::default(); bvh.nodes.len()];
    if bvh.nodes.is_empty() {
        return moments;
    }
    // Post-order without recursion: children before parents.
    let mut order = Vec::with_capacity(bvh.nodes.len());
    let mut stack = vec![0u32];
    while let Some(index) = stack.pop() {
        order.push(index);
        let node = &bvh.nodes[index as usize];
        if node.prim_count == 0 {
            stack.push(node.first_index);
            stack.push(node.first_index + 1);
        }
    }
    for &index in order.iter().rev() {
        let node = &bvh.nodes[index as usize];
        let (mut weighted, mut area_sum, mut area_normal) = (DVec3::ZERO, 0.0, DVec3::ZERO);
        if node.prim_count == 0 {
            for child in [node.first_index, node.first_index + 1] {
                let m = &moments[child as usize];
                let area = m.area_normal.length().max(1e-300);
                weighted += m.center * area;
                area_sum += area;
                area_normal += m.area_normal;
            }
        } else {
            let first = node.first_index as usize;
            for &t in &bvh.primitive_indices[first..first + node.prim_count as usize] {
                let [a, b, c] = mesh.corners(t as usize);
                let vector = 0.5 * (b - a).cross(c - a);
                let area = vector.length().max(1e-300);
                weighted += (a + b + c) / 3.0 * area;
                area_sum += area;
                area_normal += vector;
            }
        }
        let center = weighted / area_sum;
        // The node's box bounds its triangles: its farthest corner from the center bounds them.
        let (lo, hi) = (node.aabb.min, node.aabb.max);
        let mut radius: f64 = 0.0;
        for k in 0..8 {
            let corner = DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x } as f64,
                if k & 2 == 0 { lo.y } else { hi.y } as f64,
                if k & 4 == 0 { lo.z } else { hi.z } as f64,
            );
            radius = radius.max((corner - center).length());
        }
        moments[index as usize] = NodeMoments {
            center,
            area_normal,
            radius: radius * (1.0 + 1e-6),
        };
    }
    moments
}

/// Distance from `p` to the triangle `[a, b, c]` (Ericson, Real-Time Collision Detection 5.1.5).
pub fn point_triangle_distance(p: DVec3, [a, b, c]: [DVec3; 3]) -> f64 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.length();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return bp.length();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (p - (a + v * ab)).length();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return cp.length();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (p - (a + w * ac)).length();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + w * (c - b))).length();
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (p - (a + ab * v + ac * w)).length()
}
