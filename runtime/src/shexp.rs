//! The pipeline, written once over [`Backend`]: per frame the bones are evaluated on the
//! host, then on the backend the vertices and spheres are skinned, the sphere-tree clusters
//! bounded, log visibility accumulated per receiver vertex with culling, `exp` taken by the
//! scene's method (SHEXP), rigid blockers' occlusion fields multiplied in (PSF), the
//! vertices shaded against the light and rasterised. A [`Plan`] made at set-up leaves out
//! the stages a scene does not need.

use std::time::Instant;

use scene::{BlockerKind, Scene};
use sh_exp::methods::ExpMethod;
use sphere_fit::{Sphere, SphereTree};

use crate::backend::{Backend, RasterPass};
use crate::fields::FieldCache;
use crate::image::Image;
use crate::kernels::{
    AccumulateParams, Kernel, FLAG_BAKED_TRANSFER, FLAG_EMISSIVE, FLAG_RECEIVER, FLAG_SELF_SHADOW,
};
use crate::shells::ShellSet;
use crate::timing::{Stage, StageTimes};
use crate::RuntimeError;

/// Where each object's data sits in the flat buffers.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    pub vertices: usize,
    pub triangles: usize,
    pub spheres: usize,
    pub clusters: usize,
    pub bones: usize,
    /// First vertex of each object (and the total at the end).
    pub vertex_offsets: Vec<usize>,
}

/// Vertex and sphere records of a scene in the kernels' layouts.
struct HostData {
    layout: Layout,
    rest_points: Vec<[f32; 4]>,
    rest_normals: Vec<[f32; 4]>,
    influences: Vec<[u32; 8]>,
    vertex_info: Vec<[u32; 2]>,
    albedo: Vec<[f32; 4]>,
    indices: Vec<[u32; 3]>,
    rest_spheres: Vec<[f32; 4]>,
    sphere_influences: Vec<[u32; 8]>,
    clusters: Vec<[u32; 4]>,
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

impl HostData {
    fn new(scene: &Scene) -> Self {
        let mut data = HostData {
            layout: Layout {
                vertices: 0,
                triangles: 0,
                spheres: 0,
                clusters: 0,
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
        for (o, object) in scene.objects.iter().enumerate() {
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
            for ((p, n), w) in object
                .mesh
                .positions
                .iter()
                .zip(&object.normals)
                .zip(&influences)
            {
                data.rest_points
                    .push([p.x as f32, p.y as f32, p.z as f32, 0.0]);
                data.rest_normals
                    .push([n.x as f32, n.y as f32, n.z as f32, 0.0]);
                data.influences.push(influence_record(w, layout.bones));
                data.vertex_info.push([o as u32, flags]);
                let a = object.albedo.map(|v| v as f32);
                data.albedo.push([a[0], a[1], a[2], 0.0]);
            }
            data.indices.extend(
                object
                    .mesh
                    .triangles
                    .iter()
                    .map(|t| t.map(|i| i + base as u32)),
            );
            if let (BlockerKind::Spheres, Some(blocker)) = (object.kind, &object.blocker) {
                let tree = SphereTree::build(&blocker.spheres);
                for members in cut(&tree, scene.culling.cluster_size) {
                    data.clusters.push([
                        data.rest_spheres.len() as u32,
                        members.len() as u32,
                        o as u32,
                        0,
                    ]);
                    for i in members {
                        let Sphere { center: c, radius } = blocker.spheres[i];
                        data.rest_spheres
                            .push([c.x as f32, c.y as f32, c.z as f32, radius as f32]);
                        data.sphere_influences
                            .push(influence_record(&blocker.bindings[i].bones, layout.bones));
                    }
                }
            }
            layout.bones += object.bone_count();
        }
        layout.vertices = data.rest_points.len();
        layout.vertex_offsets.push(layout.vertices);
        layout.triangles = data.indices.len();
        layout.spheres = data.rest_spheres.len();
        layout.clusters = data.clusters.len();
        data
    }
}

/// Whether a receiver is shaded with its baked transfer: a self-shadowing receiver blocking
/// by its occlusion field (whose own field is left out, so its self-occlusion is baked).
fn bakes_transfer(object: &scene::Object) -> bool {
    object.kind == BlockerKind::Field && shadows_itself(object)
}

/// Whether a receiver gets a self-shadow term: asked for, and its mesh can shadow itself
/// (flat and convex meshes cannot, so the plan leaves the term out for them).
fn shadows_itself(object: &scene::Object) -> bool {
    object.self_shadow && object.receiver && !object.mesh.cannot_shadow_itself()
}

/// Rays per vertex of the baked transfer of rigid self-shadowing receivers.
pub const TRANSFER_RAYS: usize = 1024;

fn words<T: bytemuck::Pod>(data: &[T]) -> &[u32] {
    bytemuck::cast_slice(data)
}

/// Culling counts of one frame, over receiver vertices.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PairStats {
    /// Vertex-sphere pairs whose log was accumulated.
    pub accumulated: u64,
    /// Pairs skipped (too small, below the horizon, own sphere), clusters counted by size.
    pub culled: u64,
    /// Vertex-field pairs multiplied in (PSF).
    pub fields_multiplied: u64,
    /// Vertex-field pairs culled (out of range, below the horizon).
    pub fields_culled: u64,
}

/// One rendered frame.
pub struct FrameResult {
    pub image: Image,
    pub times: StageTimes,
    pub pairs: PairStats,
}

/// One kernel launch of a frame: what [`Backend::dispatch`] is called with.
pub struct Dispatch<'a, B: Backend> {
    pub kernel: Kernel,
    pub bindings: Vec<&'a B::Buffer>,
    pub items: u32,
}

/// Per-vertex results read back from the backend, world space.
#[derive(Clone, Debug, PartialEq)]
pub struct VertexData {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub albedo: Vec<[f32; 3]>,
    pub radiance: Vec<[f32; 3]>,
}

/// The stages a scene needs, decided at set-up: no sphere stages without sphere blockers,
/// no field stage without field blockers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    /// Accumulate log and exp (SHEXP) run.
    pub spheres: bool,
    /// Multiply fields (PSF) runs.
    pub fields: bool,
    /// Gather sources (local lights' SRFs) runs, and shading adds their light.
    pub sources: bool,
    /// Rigid self-shadowing receivers are shaded with their baked transfer.
    pub transfer: bool,
    /// Receivers with a self-shadow term (own spheres, or baked transfer).
    pub self_shadowed: Vec<String>,
    /// Receivers that asked for self-shadowing but cannot shadow themselves (flat or convex).
    pub self_shadow_left_out: Vec<String>,
}

/// The pipeline's buffers on a backend.
pub struct ShexpPipeline<B: Backend> {
    pub layout: Layout,
    pub plan: Plan,
    /// Occlusion fields of the rigid blockers (PSF).
    pub fields: ShellSet<B>,
    /// Source radiance fields of the local lights (SRF).
    pub sources: ShellSet<B>,
    shadowed: B::Buffer,
    transfer: B::Buffer,
    transfer_rotation: B::Buffer,
    world_transfer: B::Buffer,
    field_stats: B::Buffer,
    vertex_light: B::Buffer,
    emission: B::Buffer,
    order: usize,
    method: ExpMethod,
    accumulate: AccumulateParams,
    vertex_info: Vec<[u32; 2]>,
    albedo_host: Vec<[f32; 4]>,
    rest_points: B::Buffer,
    rest_normals: B::Buffer,
    influences: B::Buffer,
    vertex_info_buffer: B::Buffer,
    albedo: B::Buffer,
    indices: B::Buffer,
    rest_spheres: B::Buffer,
    sphere_influences: B::Buffer,
    clusters: B::Buffer,
    light: B::Buffer,
    bones: B::Buffer,
    points: B::Buffer,
    normals: B::Buffer,
    spheres: B::Buffer,
    bounds: B::Buffer,
    log: B::Buffer,
    visibility: B::Buffer,
    radiance: B::Buffer,
    stats: B::Buffer,
    colors: B::Buffer,
    buffer_bytes: usize,
}

impl<B: Backend> ShexpPipeline<B> {
    /// Uploads the scene's static data at the scene's order and method; fields come from
    /// the cache the environment names ([`FieldCache::from_env`]).
    pub fn new(backend: &B, scene: &Scene) -> Result<Self, RuntimeError> {
        Self::with_cache(backend, scene, &FieldCache::from_env())
    }

    /// [`Self::new`] with an explicit field cache.
    pub fn with_cache(
        backend: &B,
        scene: &Scene,
        cache: &FieldCache,
    ) -> Result<Self, RuntimeError> {
        let order = scene.order;
        let n = order * order;
        let data = HostData::new(scene);
        let layout = data.layout.clone();
        let (v, s, c) = (
            layout.vertices,
            layout.spheres.max(1),
            layout.clusters.max(1),
        );
        let allocated = std::cell::Cell::new(0usize);
        let create = |label: &'static str, words: usize| {
            allocated.set(allocated.get() + 4 * words);
            backend.create_buffer(label, words)
        };
        let upload = |label: &'static str, words: &[u32]| -> Result<B::Buffer, RuntimeError> {
            let buffer = create(label, words.len().max(1))?;
            if !words.is_empty() {
                backend.write_buffer(&buffer, words)?;
            }
            Ok(buffer)
        };
        let mut light = Vec::with_capacity(3 * n);
        for channel in 0..3 {
            light.extend(scene.light.coeffs(order).iter().map(|l| l[channel] as f32));
        }
        let accumulate = AccumulateParams {
            order: order as u32,
            clusters: layout.clusters as u32,
            min_sin: scene.culling.min_angle_deg.to_radians().sin() as f32,
            self_margin: scene.culling.self_margin as f32,
            horizon: scene.culling.horizon,
        };
        for kernel in [
            Kernel::SkinVertices,
            Kernel::SkinSpheres,
            Kernel::BoundClusters,
            Kernel::AccumulateLog(accumulate),
            Kernel::Exp {
                order: order as u32,
                method: scene.method,
            },
            Kernel::Shade {
                order: order as u32,
                local_lights: false,
                transfer: false,
            },
        ] {
            backend.prepare(&kernel)?;
        }
        let fields = ShellSet::new(backend, scene, cache, order, "fields", |o| {
            (o.kind == BlockerKind::Field).then_some(None)
        })?;
        let sources = ShellSet::new(backend, scene, cache, order, "source_fields", |o| {
            o.emission.map(Some)
        })?;
        let plan = Plan {
            spheres: layout.spheres > 0,
            fields: !fields.is_empty(),
            sources: !sources.is_empty(),
            transfer: scene.objects.iter().any(bakes_transfer),
            self_shadowed: scene
                .objects
                .iter()
                .filter(|o| shadows_itself(o))
                .map(|o| o.name.clone())
                .collect(),
            self_shadow_left_out: scene
                .objects
                .iter()
                .filter(|o| o.self_shadow && !shadows_itself(o))
                .map(|o| o.name.clone())
                .collect(),
        };
        // Per vertex, its transfer (object frame) and the offset of its object's rotation
        // among the field rotations (`u32::MAX`: none).
        let mut transfer = vec![0.0f32; if plan.transfer { n * v } else { 1 }];
        let mut transfer_rotation = vec![u32::MAX; v];
        for (o, object) in scene.objects.iter().enumerate() {
            if !bakes_transfer(object) {
                continue;
            }
            let member = fields.member_of(o).expect("a field blocker has a field");
            let bake = field_bake::transfer::bake_transfer(
                &object.mesh,
                order,
                field_bake::transfer::TransferKind::Shadowed,
                TRANSFER_RAYS,
                o as u64,
            );
            let first = layout.vertex_offsets[o];
            // Baked with the diffuse 1/pi, which shading applies itself.
            for (k, value) in bake.transfer.iter().enumerate() {
                transfer[first * n + k] = (*value * std::f64::consts::PI) as f32;
            }
            let slot = (member * sh_core::rotation::block_offset(order)) as u32;
            transfer_rotation[first..layout.vertex_offsets[o + 1]].fill(slot);
        }
        if plan.fields {
            backend.prepare(&Kernel::MultiplyFields {
                order: order as u32,
                blockers: fields.len() as u32,
            })?;
        }
        if plan.sources {
            backend.prepare(&Kernel::GatherSources {
                order: order as u32,
                sources: sources.len() as u32,
            })?;
        }
        let visibility = create("visibility", n * v)?;
        if !plan.spheres {
            // Without sphere blockers the SHEXP stages do not run: visibility stays one.
            let mut unit = vec![0.0f32; n * v];
            unit.iter_mut()
                .step_by(n)
                .for_each(|x| *x = sh_exp::logexp::SQRT_4PI as f32);
            backend.write_buffer(&visibility, words(&unit))?;
        }
        let emission: Vec<[f32; 4]> = scene
            .objects
            .iter()
            .flat_map(|o| {
                let e = o.emission.unwrap_or([0.0; 3]).map(|c| c as f32);
                std::iter::repeat_n([e[0], e[1], e[2], 0.0], o.mesh.positions.len())
            })
            .collect();
        Ok(Self {
            shadowed: create("shadowed", n * v)?,
            transfer: upload("transfer", words(&transfer))?,
            transfer_rotation: upload("transfer_rotation", &transfer_rotation)?,
            world_transfer: backend
                .create_buffer("world_transfer", if plan.transfer { n * v } else { 1 })?,
            field_stats: create("field_stats", 2 * v)?,
            vertex_light: backend
                .create_buffer("vertex_light", if plan.sources { 3 * n * v } else { 1 })?,
            emission: upload("emission", words(&emission))?,
            visibility,
            order,
            method: scene.method,
            accumulate,
            rest_points: upload("rest_points", words(&data.rest_points))?,
            rest_normals: upload("rest_normals", words(&data.rest_normals))?,
            influences: upload("influences", words(&data.influences))?,
            vertex_info_buffer: upload("vertex_info", words(&data.vertex_info))?,
            albedo: upload("albedo", words(&data.albedo))?,
            indices: upload("indices", words(&data.indices))?,
            rest_spheres: upload("rest_spheres", words(&data.rest_spheres))?,
            sphere_influences: upload("sphere_influences", words(&data.sphere_influences))?,
            clusters: upload("clusters", words(&data.clusters))?,
            light: upload("light", words(&light))?,
            bones: create("bones", 16 * layout.bones)?,
            points: create("points", 4 * v)?,
            normals: create("normals", 4 * v)?,
            spheres: create("spheres", 4 * s)?,
            bounds: create("bounds", 4 * c)?,
            log: create("log", n * v)?,
            radiance: create("radiance", 4 * v)?,
            stats: create("stats", 2 * v)?,
            colors: create("colors", 4 * v)?,
            vertex_info: data.vertex_info,
            albedo_host: data.albedo,
            buffer_bytes: allocated.get() + fields.buffer_bytes + sources.buffer_bytes,
            fields,
            sources,
            layout,
            plan,
        })
    }

    pub fn order(&self) -> usize {
        self.order
    }

    /// Renders frame `frame` of `scene` (the scene the pipeline was built from).
    pub fn render(
        &self,
        backend: &B,
        scene: &Scene,
        frame: usize,
    ) -> Result<FrameResult, RuntimeError> {
        let mut times = StageTimes::default();
        let mut stage = |stage: Stage, work: &mut dyn FnMut() -> Result<(), RuntimeError>| {
            let start = Instant::now();
            work()?;
            backend.sync()?;
            times.add(stage, start.elapsed());
            Ok::<(), RuntimeError>(())
        };
        stage(Stage::Animate, &mut || {
            let t = scene.time(frame);
            let mut palette: Vec<f32> = Vec::with_capacity(16 * self.layout.bones);
            for object in &scene.objects {
                for m in object.bones_at(t) {
                    palette.extend(m.to_cols_array().iter().map(|x| *x as f32));
                }
            }
            Ok(backend.write_buffer(&self.bones, words(&palette))?)
        })?;
        for step in [Stage::Skin, Stage::Accumulate, Stage::Exp] {
            stage(step, &mut || self.run(backend, step))?;
        }
        stage(Stage::Fields, &mut || {
            if self.plan.fields {
                self.fields
                    .upload(backend, scene, self.order, scene.time(frame))?;
            }
            self.run(backend, Stage::Fields)
        })?;
        stage(Stage::Sources, &mut || {
            if self.plan.sources {
                self.sources
                    .upload(backend, scene, self.order, scene.time(frame))?;
            }
            self.run(backend, Stage::Sources)
        })?;
        stage(Stage::Shade, &mut || self.run(backend, Stage::Shade))?;
        let mut image = None;
        stage(Stage::Raster, &mut || {
            image = Some(self.raster(backend, scene)?);
            Ok(())
        })?;
        let mut pairs = PairStats::default();
        let spheres = backend.read_buffer(&self.stats)?;
        let fields = if self.plan.fields {
            backend.read_buffer(&self.field_stats)?
        } else {
            Vec::new()
        };
        for (k, info) in self.vertex_info.iter().enumerate() {
            if info[1] & FLAG_RECEIVER != 0 {
                pairs.accumulated += spheres[2 * k] as u64;
                pairs.culled += spheres[2 * k + 1] as u64;
                if let Some(f) = fields.get(2 * k..2 * k + 2) {
                    pairs.fields_multiplied += f[0] as u64;
                    pairs.fields_culled += f[1] as u64;
                }
            }
        }
        Ok(FrameResult {
            image: image.expect("the raster stage ran"),
            times,
            pairs,
        })
    }

    fn run(&self, backend: &B, stage: Stage) -> Result<(), RuntimeError> {
        for d in self.dispatches(stage) {
            backend.dispatch(&d.kernel, &d.bindings, d.items)?;
        }
        Ok(())
    }

    /// The kernel dispatches of `stage` in a frame, in order (none for the host stage and
    /// the raster pass). `render` runs exactly these; benches replay them one by one.
    pub fn dispatches(&self, stage: Stage) -> Vec<Dispatch<'_, B>> {
        let (v, s, c) = (
            self.layout.vertices as u32,
            self.layout.spheres as u32,
            self.layout.clusters as u32,
        );
        let order = self.order as u32;
        fn one<B: Backend>(
            kernel: Kernel,
            bindings: Vec<&B::Buffer>,
            items: u32,
        ) -> Dispatch<'_, B> {
            Dispatch {
                kernel,
                bindings,
                items,
            }
        }
        let spheres = self.plan.spheres;
        match stage {
            Stage::Animate | Stage::Raster => Vec::new(),
            Stage::Skin => {
                let mut out = vec![one(
                    Kernel::SkinVertices,
                    vec![
                        &self.rest_points,
                        &self.rest_normals,
                        &self.influences,
                        &self.bones,
                        &self.points,
                        &self.normals,
                    ],
                    v,
                )];
                if s > 0 {
                    out.push(one(
                        Kernel::SkinSpheres,
                        vec![
                            &self.rest_spheres,
                            &self.sphere_influences,
                            &self.bones,
                            &self.spheres,
                        ],
                        s,
                    ));
                    out.push(one(
                        Kernel::BoundClusters,
                        vec![&self.spheres, &self.clusters, &self.bounds],
                        c,
                    ));
                }
                out
            }
            Stage::Accumulate if spheres => vec![one(
                Kernel::AccumulateLog(self.accumulate),
                vec![
                    &self.points,
                    &self.normals,
                    &self.vertex_info_buffer,
                    &self.spheres,
                    &self.clusters,
                    &self.bounds,
                    &self.log,
                    &self.stats,
                ],
                v,
            )],
            Stage::Exp if spheres => vec![one(
                Kernel::Exp {
                    order,
                    method: self.method,
                },
                vec![&self.log, &self.visibility],
                v,
            )],
            Stage::Accumulate | Stage::Exp => Vec::new(),
            Stage::Fields => {
                let mut out = Vec::new();
                if self.plan.fields {
                    out.push(one(
                        Kernel::MultiplyFields {
                            order,
                            blockers: self.fields.len() as u32,
                        },
                        vec![
                            &self.points,
                            &self.normals,
                            &self.vertex_info_buffer,
                            &self.visibility,
                            &self.fields.records,
                            &self.fields.data,
                            &self.fields.rotations,
                            &self.shadowed,
                            &self.field_stats,
                        ],
                        v,
                    ));
                    if self.plan.transfer {
                        out.push(one(
                            Kernel::TurnTransfer { order },
                            vec![
                                &self.transfer,
                                &self.transfer_rotation,
                                &self.fields.rotations,
                                &self.world_transfer,
                            ],
                            v,
                        ));
                    }
                }
                out
            }
            Stage::Sources if self.plan.sources => vec![one(
                Kernel::GatherSources {
                    order,
                    sources: self.sources.len() as u32,
                },
                vec![
                    &self.points,
                    &self.normals,
                    &self.vertex_info_buffer,
                    &self.sources.records,
                    &self.sources.data,
                    &self.sources.rotations,
                    &self.vertex_light,
                ],
                v,
            )],
            Stage::Sources => Vec::new(),
            Stage::Shade => {
                let visibility = if self.plan.fields {
                    &self.shadowed
                } else {
                    &self.visibility
                };
                let mut bindings = vec![visibility, &self.normals, &self.albedo, &self.light];
                if self.plan.sources {
                    bindings.extend([&self.vertex_light, &self.emission]);
                }
                if self.plan.transfer {
                    bindings.extend([&self.vertex_info_buffer, &self.world_transfer]);
                }
                bindings.push(&self.radiance);
                vec![one(
                    Kernel::Shade {
                        order,
                        local_lights: self.plan.sources,
                        transfer: self.plan.transfer,
                    },
                    bindings,
                    v,
                )]
            }
        }
    }

    /// The raster pass of the last shaded frame.
    pub fn raster(&self, backend: &B, scene: &Scene) -> Result<Image, RuntimeError> {
        Ok(backend.raster(
            &raster_pass(scene),
            &self.points,
            &self.radiance,
            &self.indices,
            self.layout.triangles as u32,
        )?)
    }

    /// Bytes of every buffer the pipeline holds on the backend (fields and sources
    /// included): its device memory on a GPU.
    pub fn buffer_bytes(&self) -> usize {
        self.buffer_bytes
    }

    /// The last rendered frame's vertices (all objects, in object order).
    pub fn vertices(&self, backend: &B) -> Result<VertexData, RuntimeError> {
        let xyz = |words: Vec<u32>| -> Vec<[f32; 3]> {
            bytemuck::cast_slice::<u32, [f32; 4]>(&words)
                .iter()
                .map(|p| [p[0], p[1], p[2]])
                .collect()
        };
        Ok(VertexData {
            positions: xyz(backend.read_buffer(&self.points)?),
            normals: xyz(backend.read_buffer(&self.normals)?),
            albedo: self
                .albedo_host
                .iter()
                .map(|a| [a[0], a[1], a[2]])
                .collect(),
            radiance: xyz(backend.read_buffer(&self.radiance)?),
        })
    }

    /// The last frame's visibility vectors (sphere and field blockers together), `order^2`
    /// per vertex.
    pub fn visibility(&self, backend: &B) -> Result<Vec<f32>, RuntimeError> {
        let buffer = if self.plan.fields {
            &self.shadowed
        } else {
            &self.visibility
        };
        Ok(bytemuck::cast_slice(&backend.read_buffer(buffer)?).to_vec())
    }

    /// Which vertices receive shadows.
    pub fn receivers(&self) -> Vec<bool> {
        self.vertex_info
            .iter()
            .map(|i| i[1] & FLAG_RECEIVER != 0)
            .collect()
    }

    /// The last frame's geometry rasterised with other per-vertex colors (a reference).
    pub fn raster_colors(
        &self,
        backend: &B,
        scene: &Scene,
        colors: &[[f32; 3]],
    ) -> Result<Image, RuntimeError> {
        let padded: Vec<[f32; 4]> = colors.iter().map(|c| [c[0], c[1], c[2], 0.0]).collect();
        backend.write_buffer(&self.colors, words(&padded))?;
        Ok(backend.raster(
            &raster_pass(scene),
            &self.points,
            &self.colors,
            &self.indices,
            self.layout.triangles as u32,
        )?)
    }
}

/// The scene camera's raster pass (black background).
pub fn raster_pass(scene: &Scene) -> RasterPass {
    let m = scene.camera.view_projection().to_cols_array();
    RasterPass {
        width: scene.camera.width as u32,
        height: scene.camera.height as u32,
        view_projection: m.map(|x| x as f32),
        clear: [0.0; 3],
    }
}
