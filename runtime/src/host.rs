//! The scene's static data in the kernels' record layouts, built once on the host: vertex
//! and sphere records, influences, flags, and the sphere-tree cut into clusters.

use scene::{BlockerKind, Scene};
use sphere_fit::metrics::mean_projected_area;
use sphere_fit::{Sphere, SphereTree};

use crate::kernels::{FLAG_BAKED_TRANSFER, FLAG_EMISSIVE, FLAG_RECEIVER, FLAG_SELF_SHADOW};

/// Where each object's data sits in the flat buffers.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Vertices of every object.
    pub vertices: usize,
    /// Triangles of every object.
    pub triangles: usize,
    /// Spheres of every sphere blocker, then (with a separated sun, which every blocker's
    /// spheres shadow) of every field blocker.
    pub spheres: usize,
    /// Clusters of the sphere-tree cuts, in the same order.
    pub clusters: usize,
    /// The first clusters, those of sphere blockers (SHEXP's, `accumulate_log`'s).
    pub shexp_clusters: usize,
    /// The spheres of those clusters, the first ones.
    pub shexp_spheres: usize,
    /// Bones of every object (a rigid object is one bone).
    pub bones: usize,
    /// First vertex of each object (and the total at the end).
    pub vertex_offsets: Vec<usize>,
}

/// Vertex and sphere records of a scene in the kernels' layouts.
pub(crate) struct HostData {
    pub(crate) layout: Layout,
    pub(crate) rest_points: Vec<[f32; 4]>,
    pub(crate) rest_normals: Vec<[f32; 4]>,
    pub(crate) influences: Vec<[u32; 8]>,
    pub(crate) vertex_info: Vec<[u32; 2]>,
    pub(crate) albedo: Vec<[f32; 4]>,
    pub(crate) indices: Vec<[u32; 3]>,
    pub(crate) rest_spheres: Vec<[f32; 4]>,
    pub(crate) sphere_influences: Vec<[u32; 8]>,
    pub(crate) clusters: Vec<[u32; 4]>,
}

fn influence_record(list: &[(u32, f64)], bone_offset: usize) -> [u32; 8] {
    let mut record = [0u32; 8];
    for (k, &(bone, weight)) in list.iter().take(4).enumerate() {
        record[k] = bone + bone_offset as u32;
        record[4 + k] = (weight as f32).to_bits();
    }
    record
}

/// The leaves under each node of a cut of `tree` into subtrees of at most `size` leaves.
fn cut(tree: &SphereTree, size: usize) -> Vec<Vec<usize>> {
    fn leaves(tree: &SphereTree, node: usize, out: &mut Vec<usize>) {
        match (tree.nodes[node].leaf, tree.nodes[node].children) {
            (Some(i), _) => out.push(i),
            (None, Some([a, b])) => {
                leaves(tree, a, out);
                leaves(tree, b, out);
            }
            (None, None) => {}
        }
    }
    fn visit(tree: &SphereTree, node: usize, size: usize, out: &mut Vec<Vec<usize>>) {
        let mut under = Vec::new();
        leaves(tree, node, &mut under);
        match tree.nodes[node].children {
            Some([a, b]) if under.len() > size => {
                visit(tree, a, size, out);
                visit(tree, b, size, out);
            }
            _ => out.push(under),
        }
    }
    let mut out = Vec::new();
    if !tree.nodes.is_empty() {
        visit(tree, tree.nodes.len() - 1, size, &mut out);
    }
    out
}

/// The proxy scale of a cluster of `spheres` (their rest pose): its proxy sphere's radius
/// over its first sphere's, so the proxy follows the cluster's scale when it is posed, and
/// not its spread. The proxy's disc has the area of the cluster's mean shadow
/// (`mean_projected_area`). 0 for one sphere (its own proxy) and where the first sphere
/// has no radius.
fn proxy_scale(spheres: &[Sphere]) -> f32 {
    if spheres.len() < 2 || spheres[0].radius <= 0.0 {
        return 0.0;
    }
    let radius = (mean_projected_area(spheres) / std::f64::consts::PI).sqrt();
    (radius / spheres[0].radius) as f32
}

impl HostData {
    pub(crate) fn new(scene: &Scene) -> Self {
        let mut data = HostData {
            layout: Layout {
                vertices: 0,
                triangles: 0,
                spheres: 0,
                clusters: 0,
                shexp_clusters: 0,
                shexp_spheres: 0,
                bones: 0,
                vertex_offsets: Vec::new(),
            },
            rest_points: Vec::new(),
            rest_normals: Vec::new(),
            influences: Vec::new(),
            vertex_info: Vec::new(),
            albedo: Vec::new(),
            indices: Vec::new(),
            rest_spheres: Vec::new(),
            sphere_influences: Vec::new(),
            clusters: Vec::new(),
        };
        let layout = &mut data.layout;
        let mut bone_offsets = Vec::with_capacity(scene.objects.len());
        for (o, object) in scene.objects.iter().enumerate() {
            bone_offsets.push(layout.bones);
            let base = data.rest_points.len();
            layout.vertex_offsets.push(base);
            let flags = if object.receiver { FLAG_RECEIVER } else { 0 }
                | if shadows_itself(object) {
                    FLAG_SELF_SHADOW
                } else {
                    0
                }
                | if object.emission.is_some() {
                    FLAG_EMISSIVE
                } else {
                    0
                }
                | if bakes_transfer(object) {
                    FLAG_BAKED_TRANSFER
                } else {
                    0
                };
            let influences = object.vertex_influences();
            for (v, ((p, n), w)) in object
                .mesh
                .positions
                .iter()
                .zip(&object.normals)
                .zip(&influences)
                .enumerate()
            {
                data.rest_points
                    .push([p.x as f32, p.y as f32, p.z as f32, 0.0]);
                data.rest_normals
                    .push([n.x as f32, n.y as f32, n.z as f32, 0.0]);
                data.influences.push(influence_record(w, layout.bones));
                data.vertex_info.push([o as u32, flags]);
                let a = object.albedo.at(v).map(|x| x as f32);
                data.albedo.push([a[0], a[1], a[2], 0.0]);
            }
            data.indices.extend(
                object
                    .mesh
                    .triangles
                    .iter()
                    .map(|t| t.map(|i| i + base as u32)),
            );
            layout.bones += object.bone_count();
        }
        // Sphere blockers first (their clusters are SHEXP's), then, under a separated sun,
        // which every blocker's spheres shadow, field blockers.
        let kinds: &[BlockerKind] = if traces_sun(scene) {
            &[BlockerKind::Spheres, BlockerKind::Field]
        } else {
            &[BlockerKind::Spheres]
        };
        for &kind in kinds {
            for (o, object) in scene.objects.iter().enumerate() {
                if let (true, Some(blocker)) = (object.kind == kind, &object.blocker) {
                    data.add_spheres(blocker, o, bone_offsets[o], scene.culling.cluster_size);
                }
            }
            if kind == BlockerKind::Spheres {
                data.layout.shexp_clusters = data.clusters.len();
                data.layout.shexp_spheres = data.rest_spheres.len();
            }
        }
        let layout = &mut data.layout;
        layout.vertices = data.rest_points.len();
        layout.vertex_offsets.push(layout.vertices);
        layout.triangles = data.indices.len();
        layout.spheres = data.rest_spheres.len();
        layout.clusters = data.clusters.len();
        data
    }
}

impl HostData {
    /// Object `o`'s sphere set, cut into clusters of at most `cluster_size` spheres, bound
    /// to its bones from `bone_offset` on.
    fn add_spheres(
        &mut self,
        blocker: &scene::SphereBlocker,
        o: usize,
        bone_offset: usize,
        cluster_size: usize,
    ) {
        let tree = SphereTree::build(&blocker.spheres);
        for members in cut(&tree, cluster_size) {
            let spheres: Vec<Sphere> = members.iter().map(|&i| blocker.spheres[i]).collect();
            self.clusters.push([
                self.rest_spheres.len() as u32,
                members.len() as u32,
                o as u32,
                proxy_scale(&spheres).to_bits(),
            ]);
            for i in members {
                let Sphere { center: c, radius } = blocker.spheres[i];
                self.rest_spheres
                    .push([c.x as f32, c.y as f32, c.z as f32, radius as f32]);
                self.sphere_influences
                    .push(influence_record(&blocker.bindings[i].bones, bone_offset));
            }
        }
    }
}

/// Whether the scene's separated sun is shaded with its visibility past every blocker's
/// spheres (`sun_visibility`), rather than the SH visibility toward it.
pub(crate) fn traces_sun(scene: &Scene) -> bool {
    scene.light.sun.is_some() && scene.shading.sun_shadows == scene::SunShadows::Spheres
}

/// Whether a receiver is shaded with its baked transfer: a self-shadowing receiver blocking
/// by its occlusion field (whose own field is left out, so its self-occlusion is baked).
pub(crate) fn bakes_transfer(object: &scene::Object) -> bool {
    object.kind == BlockerKind::Field && shadows_itself(object)
}

/// Whether a receiver gets a self-shadow term: asked for, and its mesh can shadow itself
/// (flat and convex meshes cannot, so the plan leaves the term out for them).
pub(crate) fn shadows_itself(object: &scene::Object) -> bool {
    object.self_shadow && object.receiver && !object.mesh.cannot_shadow_itself()
}
