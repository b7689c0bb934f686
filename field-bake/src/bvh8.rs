//! An 8-wide BVH for the CPU: obvhs's binary BVH collapsed into nodes of 8 children with
//! plain f32 boxes stored axis by axis, so one AVX2 instruction tests a ray against all 8
//! boxes of a node (Embree's layout on CPUs). The rays layer ([`crate::rays`]) traces on it.
//!
//! Why not obvhs's compressed wide BVH (what the rays layer used before): its 8-bit
//! quantised boxes suit a GPU's memory bandwidth, but a CPU pays for decoding them at every
//! node, and its traversal is compiled for the baseline SSE2 (a generic function of another
//! crate that LLVM did not inline into an AVX2 caller). Measured on the bunny
//! (`cargo bench -p field-bake --bench rays`, 2 threads): 6.1 M occlusion rays/s there, 12.2
//! here (Embree 4 through embreex: 9.4 in the next run). A leaf's triangles are tested 4 at a
//! time (SSE, the baseline of x86-64), lane for lane obvhs's own test.
//!
//! Correctness does not rest on the boxes' rounding: a slab test widened by a few ulp keeps
//! every box that holds a hit, and the triangle test is obvhs's own, so occlusion and the
//! closest hit are those of a test of every triangle (a test compares with brute force).

use glam::Vec3A;
use obvhs::bvh2::builder::build_bvh2_from_tris;
use obvhs::bvh2::Bvh2;
use obvhs::ray::Ray;
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use std::time::Duration;

/// Children per node.
const WIDTH: usize = 8;

/// A node: the 8 children's boxes axis by axis, and what each child is (`count` triangles
/// from `first` for a leaf, `count == 0` for an inner node at `first`, an empty slot's box
/// inverted so no ray enters it).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct Node {
    min: [[f32; WIDTH]; 3],
    max: [[f32; WIDTH]; 3],
    first: [u32; WIDTH],
    count: [u32; WIDTH],
    /// A leaf's first [`Packet`].
    packet: [u32; WIDTH],
}

impl Node {
    const EMPTY: Node = Node {
        min: [[f32::INFINITY; WIDTH]; 3],
        max: [[f32::NEG_INFINITY; WIDTH]; 3],
        first: [0; WIDTH],
        count: [0; WIDTH],
        packet: [0; WIDTH],
    };
}

/// Up to 4 of a leaf's triangles, coordinate by coordinate, with what obvhs's
/// `Triangle::intersect` derives from the corners (`e1 = v0 - v1`, `e2 = v2 - v0`,
/// `n = e1 x e2`), so 4 tests run as one with the same operations per lane.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
struct Packet {
    v0: [[f32; 4]; 3],
    e1: [[f32; 4]; 3],
    e2: [[f32; 4]; 3],
    n: [[f32; 4]; 3],
    /// Triangles in the packet (the lanes past them are never reported).
    lanes: u32,
}

impl Packet {
    fn new(triangles: &[Triangle]) -> Self {
        let mut p = Packet {
            v0: [[0.0; 4]; 3],
            e1: [[0.0; 4]; 3],
            e2: [[0.0; 4]; 3],
            n: [[0.0; 4]; 3],
            lanes: triangles.len() as u32,
        };
        for (l, t) in triangles.iter().enumerate() {
            let (e1, e2) = (t.v0 - t.v1, t.v2 - t.v0);
            let n = e1.cross(e2);
            for a in 0..3 {
                p.v0[a][l] = t.v0[a];
                p.e1[a][l] = e1[a];
                p.e2[a][l] = e2[a];
                p.n[a][l] = n[a];
            }
        }
        p
    }
}

/// The tree and its triangles in leaf order.
pub struct Bvh8 {
    nodes: Vec<Node>,
    packets: Vec<Packet>,
    /// The most entries a traversal's stack can hold at once: 7 per level below the root.
    stack_needed: usize,
    triangles: Vec<Triangle>,
    /// Input index of each triangle of [`Bvh8::triangles`].
    original: Vec<u32>,
}

/// How far a slab test widens the far distance: 2 ulp each for the products and the
/// differences of the test (Ize, "Robust BVH Ray Traversal", 2013).
const FAR_WIDENING: f32 = 1.0 + 4.0 * f32::EPSILON;

/// Entries of a traversal's stack on the machine stack (zeroed per ray: a larger array cost
/// 3% of the time in `memset`); a deeper tree traverses with a heap stack.
const STACK: usize = 64;

impl Bvh8 {
    /// Builds the tree over `triangles` (indices into it are what [`Bvh8::closest_hit`]
    /// reports).
    pub fn new(triangles: &[Triangle]) -> Self {
        let bvh2 = build_bvh2_from_tris(
            triangles,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let mut tree = Bvh8 {
            nodes: Vec::new(),
            packets: Vec::new(),
            stack_needed: 1,
            original: bvh2.primitive_indices.clone(),
            triangles: bvh2
                .primitive_indices
                .iter()
                .map(|&i| triangles[i as usize])
                .collect(),
        };
        if !bvh2.nodes.is_empty() && !triangles.is_empty() {
            tree.collapse(&bvh2, 0);
            tree.stack_needed = 7 * tree.depth(0) + 1;
        }
        tree
    }

    /// Node `at` of `bvh2` as a node of up to 8 children (the inner child with the largest
    /// surface area opened until 8 or only leaves remain), recursively; returns its index.
    fn collapse(&mut self, bvh2: &Bvh2, at: usize) -> u32 {
        let root = &bvh2.nodes[at];
        let mut children: Vec<usize> = if root.prim_count > 0 {
            vec![at]
        } else {
            vec![root.first_index as usize, root.first_index as usize + 1]
        };
        while children.len() < WIDTH {
            let area = |k: &usize| bvh2.nodes[*k].aabb.half_area();
            let widest = children
                .iter()
                .enumerate()
                .filter(|(_, &k)| bvh2.nodes[k].prim_count == 0)
                .max_by(|a, b| area(a.1).total_cmp(&area(b.1)))
                .map(|(slot, _)| slot);
            let Some(slot) = widest else { break };
            let first = bvh2.nodes[children[slot]].first_index as usize;
            children[slot] = first;
            children.push(first + 1);
        }
        let index = self.nodes.len();
        self.nodes.push(Node::EMPTY);
        let mut node = Node::EMPTY;
        for (k, &child) in children.iter().enumerate() {
            let c = &bvh2.nodes[child];
            for axis in 0..3 {
                node.min[axis][k] = c.aabb.min[axis];
                node.max[axis][k] = c.aabb.max[axis];
            }
            if c.prim_count > 0 {
                (node.first[k], node.count[k]) = (c.first_index, c.prim_count);
                node.packet[k] = self.packets.len() as u32;
                let range = c.first_index as usize..(c.first_index + c.prim_count) as usize;
                for four in self.triangles[range].chunks(4) {
                    self.packets.push(Packet::new(four));
                }
            } else {
                node.first[k] = self.collapse(bvh2, child);
            }
        }
        self.nodes[index] = node;
        index as u32
    }

    /// Levels of inner nodes below node `at`.
    fn depth(&self, at: usize) -> usize {
        let node = &self.nodes[at];
        (0..WIDTH)
            .filter(|&k| node.count[k] == 0 && node.min[0][k] <= node.max[0][k])
            .map(|k| 1 + self.depth(node.first[k] as usize))
            .max()
            .unwrap_or(0)
    }

    /// Whether the ray hits a triangle at a distance in `[tmin, tmax]`.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: this CPU has AVX2 and FMA (checked above).
            return unsafe { self.traverse_avx2::<true>(ray).is_some() };
        }
        self.traverse::<true, Scalar>(ray).is_some()
    }

    /// The nearest hit `(distance, input triangle index)` in `[tmin, tmax]`.
    #[inline]
    pub fn closest_hit(&self, ray: &Ray) -> Option<(f32, usize)> {
        #[cfg(target_arch = "x86_64")]
        let found = if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: this CPU has AVX2 and FMA (checked above).
            unsafe { self.traverse_avx2::<false>(ray) }
        } else {
            self.traverse::<false, Scalar>(ray)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let found = self.traverse::<false, Scalar>(ray);
        found.map(|(t, k)| (t, self.original[k] as usize))
    }

    /// [`Bvh8::traverse`] with the AVX2 slab test, compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn traverse_avx2<const ANY: bool>(&self, ray: &Ray) -> Option<(f32, usize)> {
        self.traverse::<ANY, Avx2Slab>(ray)
    }

    /// Depth first from the root; `ANY`: stop at the first hit (occlusion), else the nearest
    /// (`(distance, triangle in leaf order)`). `S` tests the 8 boxes of a node.
    #[inline(always)]
    fn traverse<const ANY: bool, S: SlabTest>(&self, ray: &Ray) -> Option<(f32, usize)> {
        if self.nodes.is_empty() {
            return None;
        }
        if self.stack_needed <= STACK {
            self.traverse_with::<ANY, S>(ray, &mut [0; STACK])
        } else {
            self.traverse_with::<ANY, S>(ray, &mut vec![0; self.stack_needed])
        }
    }

    /// [`Bvh8::traverse`] with a stack of at least [`Bvh8::stack_needed`] entries.
    #[inline(always)]
    fn traverse_with<const ANY: bool, S: SlabTest>(
        &self,
        ray: &Ray,
        stack: &mut [u32],
    ) -> Option<(f32, usize)> {
        let prepared = RaySlab::new(ray);
        let mut probe = *ray;
        let mut best: Option<(f32, usize)> = None;
        stack[0] = 0;
        let mut depth = 1;
        while depth > 0 {
            depth -= 1;
            let node = &self.nodes[stack[depth] as usize];
            let mut hits = S::hits(node, &prepared, probe.tmax);
            while hits != 0 {
                let k = hits.trailing_zeros() as usize;
                hits &= hits - 1;
                let (first, count) = (node.first[k] as usize, node.count[k] as usize);
                if count == 0 {
                    stack[depth] = first as u32;
                    depth += 1;
                    continue;
                }
                let packets =
                    node.packet[k] as usize..(node.packet[k] as usize + count.div_ceil(4));
                for (p, packet) in self.packets[packets].iter().enumerate() {
                    let Some((t, lane)) = nearest_in_packet(packet, &probe) else {
                        continue;
                    };
                    let at = first + 4 * p + lane;
                    if ANY {
                        return Some((t, at));
                    }
                    best = Some((t, at));
                    probe.tmax = t;
                }
            }
        }
        best
    }
}

/// A ray as the slab test uses it: `t = b / d - o / d` per axis, with the near and far
/// planes chosen by the direction's signs.
struct RaySlab {
    inv: [f32; 3],
    origin_over: [f32; 3],
    negative: [bool; 3],
    tmin: f32,
}

impl RaySlab {
    #[inline(always)]
    fn new(ray: &Ray) -> Self {
        let inv: [f32; 3] = ray.inv_direction.into();
        let origin: [f32; 3] = ray.origin.into();
        Self {
            inv,
            origin_over: std::array::from_fn(|a| origin[a] * inv[a]),
            negative: std::array::from_fn(|a| inv[a] < 0.0),
            tmin: ray.tmin,
        }
    }
}

/// The children (bits) whose boxes the ray enters between `tmin` and `tmax`.
trait SlabTest {
    fn hits(node: &Node, ray: &RaySlab, tmax: f32) -> u32;
}

/// The packet's nearest hit `(distance, lane)` closer than `ray.tmax`: obvhs's
/// `Triangle::intersect` per lane, operation for operation, from the packet's `v0`, `e1`,
/// `e2` and `n` (exactly what it derives from the corners); here one lane at a time.
#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
fn nearest_in_packet(packet: &Packet, ray: &Ray) -> Option<(f32, usize)> {
    let mut best: Option<(f32, usize)> = None;
    for l in 0..packet.lanes as usize {
        let lane = |c: &[[f32; 4]; 3]| Vec3A::new(c[0][l], c[1][l], c[2][l]);
        let (v0, e1, e2, n) = (
            lane(&packet.v0),
            lane(&packet.e1),
            lane(&packet.e2),
            lane(&packet.n),
        );
        let c = v0 - ray.origin;
        let r = ray.direction.cross(c);
        let inv_det = 1.0 / n.dot(ray.direction);
        let u = r.dot(e2) * inv_det;
        let v = r.dot(e1) * inv_det;
        let w = 1.0 - u - v;
        // As obvhs: every sign bit of u, v, w clear (so -0 misses), and det not 0.
        let signs = u.to_bits() | v.to_bits() | w.to_bits();
        let t = n.dot(c) * inv_det;
        if inv_det != 0.0
            && signs & 0x8000_0000 == 0
            && t >= ray.tmin
            && t < best.map_or(ray.tmax, |b| b.0)
        {
            best = Some((t, l));
        }
    }
    best
}

/// [`nearest_in_packet`] on 4 SSE lanes (the x86-64 build).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn nearest_in_packet(packet: &Packet, ray: &Ray) -> Option<(f32, usize)> {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is part of the x86-64 baseline; the loads read 4 floats from arrays of 4.
    unsafe {
        let load = |row: &[f32; 4]| _mm_loadu_ps(row.as_ptr());
        let [v0, e1, e2, n] =
            [&packet.v0, &packet.e1, &packet.e2, &packet.n].map(|c| c.map(|r| load(&r)));
        let o: [f32; 3] = ray.origin.into();
        let d: [f32; 3] = ray.direction.into();
        let (o, d) = (o.map(|v| _mm_set1_ps(v)), d.map(|v| _mm_set1_ps(v)));
        let cross = |a: [__m128; 3], b: [__m128; 3]| {
            [
                _mm_sub_ps(_mm_mul_ps(a[1], b[2]), _mm_mul_ps(b[1], a[2])),
                _mm_sub_ps(_mm_mul_ps(a[2], b[0]), _mm_mul_ps(b[2], a[0])),
                _mm_sub_ps(_mm_mul_ps(a[0], b[1]), _mm_mul_ps(b[0], a[1])),
            ]
        };
        let dot = |a: [__m128; 3], b: [__m128; 3]| {
            _mm_add_ps(
                _mm_add_ps(_mm_mul_ps(a[0], b[0]), _mm_mul_ps(a[1], b[1])),
                _mm_mul_ps(a[2], b[2]),
            )
        };
        let c = [0, 1, 2].map(|a| _mm_sub_ps(v0[a], o[a]));
        let r = cross(d, c);
        let inv_det = _mm_div_ps(_mm_set1_ps(1.0), dot(n, d));
        let u = _mm_mul_ps(dot(r, e2), inv_det);
        let v = _mm_mul_ps(dot(r, e1), inv_det);
        let w = _mm_sub_ps(_mm_sub_ps(_mm_set1_ps(1.0), u), v);
        // As obvhs: every sign bit of u, v, w clear (so -0 misses), and det not 0.
        let signs = _mm_or_ps(_mm_or_ps(u, v), w);
        let mut valid =
            (!_mm_movemask_ps(signs)) & _mm_movemask_ps(_mm_cmpneq_ps(inv_det, _mm_setzero_ps()));
        let t = _mm_mul_ps(dot(n, c), inv_det);
        valid &= _mm_movemask_ps(_mm_cmpge_ps(t, _mm_set1_ps(ray.tmin)))
            & _mm_movemask_ps(_mm_cmple_ps(t, _mm_set1_ps(ray.tmax)))
            & _mm_movemask_ps(_mm_cmplt_ps(t, _mm_set1_ps(ray.tmax)))
            & ((1 << packet.lanes) - 1);
        if valid == 0 {
            return None;
        }
        let mut ts = [0.0f32; 4];
        _mm_storeu_ps(ts.as_mut_ptr(), t);
        let mut best: Option<(f32, usize)> = None;
        for (l, &t) in ts.iter().enumerate() {
            if valid >> l & 1 != 0 && best.is_none_or(|b| t < b.0) {
                best = Some((t, l));
            }
        }
        best
    }
}

/// One box at a time.
struct Scalar;

impl SlabTest for Scalar {
    #[inline(always)]
    fn hits(node: &Node, ray: &RaySlab, tmax: f32) -> u32 {
        let mut hits = 0;
        for k in 0..WIDTH {
            let (mut near, mut far) = (ray.tmin, tmax * FAR_WIDENING);
            for a in 0..3 {
                let (lo, hi) = if ray.negative[a] {
                    (node.max[a][k], node.min[a][k])
                } else {
                    (node.min[a][k], node.max[a][k])
                };
                near = near.max(lo * ray.inv[a] - ray.origin_over[a]);
                far = far.min((hi * ray.inv[a] - ray.origin_over[a]) * FAR_WIDENING);
            }
            hits |= u32::from(near <= far) << k;
        }
        hits
    }
}

/// All 8 boxes at once on AVX registers. Used only by [`Bvh8::traverse_avx2`], which runs
/// where the CPU has AVX2 and FMA; `#[inline(always)]` without a target feature so that its
/// intrinsics become instructions inside that function (a `#[target_feature]` function
/// cannot be passed as a generic parameter, and a closure would be compiled without it).
#[cfg(target_arch = "x86_64")]
struct Avx2Slab;

#[cfg(target_arch = "x86_64")]
impl SlabTest for Avx2Slab {
    #[inline(always)]
    fn hits(node: &Node, ray: &RaySlab, tmax: f32) -> u32 {
        use std::arch::x86_64::*;
        // SAFETY: this type is private and only instantiated in `Bvh8::traverse_avx2`, which
        // is called only where the CPU has AVX2 and FMA; the loads read 8 floats from arrays
        // of 8.
        unsafe {
            let mut near = _mm256_set1_ps(ray.tmin);
            let mut far = _mm256_set1_ps(tmax * FAR_WIDENING);
            let widen = _mm256_set1_ps(FAR_WIDENING);
            for a in 0..3 {
                let (lo, hi) = if ray.negative[a] {
                    (&node.max[a], &node.min[a])
                } else {
                    (&node.min[a], &node.max[a])
                };
                let inv = _mm256_set1_ps(ray.inv[a]);
                let shift = _mm256_set1_ps(ray.origin_over[a]);
                let lo = _mm256_fmsub_ps(_mm256_loadu_ps(lo.as_ptr()), inv, shift);
                let hi = _mm256_fmsub_ps(_mm256_loadu_ps(hi.as_ptr()), inv, shift);
                near = _mm256_max_ps(near, lo);
                far = _mm256_min_ps(far, _mm256_mul_ps(hi, widen));
            }
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32
        }
    }
}

/// `Vec3A` from `f64` coordinates.
pub(crate) fn v3a(p: glam::DVec3) -> Vec3A {
    Vec3A::new(p.x as f32, p.y as f32, p.z as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rays::fibonacci_sphere;
    use sphere_fit::Mesh;
    use std::path::Path;

    /// Every triangle tested: the occlusion and nearest hit the tree must reproduce.
    fn brute_force(triangles: &[Triangle], ray: &Ray) -> Option<(f32, usize)> {
        let mut best: Option<(f32, usize)> = None;
        for (k, t) in triangles.iter().enumerate() {
            let d = t.intersect(ray);
            if d < ray.tmax && best.is_none_or(|(b, _)| d < b) {
                best = Some((d, k));
            }
        }
        best
    }

    #[test]
    fn the_tree_finds_what_testing_every_triangle_finds() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/meshes/bunny.obj");
        let (mesh, _) = Mesh::load_obj(&path).expect("the bunny ships in assets/meshes");
        let triangles = mesh.bvh_triangles();
        let tree = Bvh8::new(&triangles);
        let directions = fibonacci_sphere(64);
        let normals = mesh.vertex_normals();
        let mut hits = 0;
        for (p, n) in mesh.positions.iter().zip(&normals).step_by(7) {
            for (j, d) in directions.iter().enumerate() {
                // Rays from just off the surface, finite and infinite.
                let origin = v3a(*p + *n * 1e-4);
                let tmax = if j % 3 == 0 { 0.05 } else { f32::INFINITY };
                let ray = Ray::new(origin, v3a(*d), 0.0, tmax);
                let want = brute_force(&triangles, &ray);
                assert_eq!(tree.occluded(&ray), want.is_some(), "ray {origin} {d}");
                let scalar = tree.traverse::<true, Scalar>(&ray);
                assert_eq!(scalar.is_some(), want.is_some(), "ray {origin} {d}");
                let got = tree.closest_hit(&ray);
                assert_eq!(got.map(|h| h.0), want.map(|h| h.0), "ray {origin} {d}");
                hits += usize::from(want.is_some());
            }
        }
        assert!(
            hits > 1000,
            "{hits} hits: the rays should hit the bunny often"
        );
    }

    #[test]
    fn an_empty_mesh_occludes_nothing() {
        let tree = Bvh8::new(&[]);
        let ray = Ray::new(Vec3A::ZERO, Vec3A::X, 0.0, f32::INFINITY);
        assert!(!tree.occluded(&ray));
        assert_eq!(tree.closest_hit(&ray), None);
    }
}
