//! The frame pipeline, written once over [`Backend`]: per frame the bones are evaluated on
//! the host, then on the backend the vertices and spheres are skinned, the sphere-tree
//! clusters bounded, log visibility accumulated per receiver vertex with culling, `exp`
//! taken by the scene's method (SHEXP), rigid blockers' occlusion fields multiplied in
//! (PSF), local lights' source radiance fields gathered (SRF), a separated sun's visibility
//! traced past every blocker's spheres, the vertices shaded against the light and
//! rasterised.
//!
//! State is grouped by stage: [`Skinning`] and [`Receivers`] always exist; the sphere,
//! field and source stages exist only when the scene needs them (the [`Plan`]), each with
//! its own set-up and its own dispatches, so leaving a stage out is leaving a part out.
//!
//! ## Algorithm notes
//!
//! (Moved here from ARCHITECTURE.md: the decisions this crate implements, with the measurements behind them.)
//!
//! - **SHEXP runtime** (runtime, backend-cpu):
//!   - *Every object is skinned*: a rigid object is one bone (its keyframed track), so vertices
//!     and spheres have one skinning kernel each. Normals use the blended linear part
//!     (no non-uniform scale is allowed, so no inverse transpose). Vertices are posed again
//!     only where their object's bones changed since they were last posed (static geometry
//!     once; the frame's palette is compared with the posed one per object, bit for bit), in
//!     one dispatch per run of changed objects; spheres are few and skinned every frame.
//!   - *Culling*: the sphere-tree cut (clusters of at most `cluster_size` spheres from
//!     sphere-fit's tree, contiguous in the sphere buffer) is bounded per frame on the device
//!     from the posed spheres (mean center, max reach); a cluster is culled as a whole when its
//!     bound subtends less than `min_angle_deg` or lies below the horizon, then each sphere by
//!     the same tests. *Level of detail*: a cluster whose bound subtends less than
//!     `lod_angle_deg` (20 by default) is one pair, its proxy sphere (the bound's center, the
//!     radius whose disc has the mean area of the rest-pose cluster's shadow, kept as a
//!     multiple of its first sphere's radius so it follows the cluster's scale, not its
//!     spread). The crowd's pairs
//!     fall from 54.3 M to 14.2 M (HYB order 4: 1.04 s to 0.41 s per frame on AVX2), and
//!     the error against the reference falls too (full light 9.98e-2 to 7.76e-2): the
//!     spheres' logs count their caps' overlaps that are not near enough to merge twice.
//!     Self-shadowing: a receiver's own sphere is skipped when the vertex lies within `(1 + self_margin) r` of it (that sphere stands for the surface the vertex is on,
//!     which the cosine already accounts for); other objects' spheres that contain a vertex
//!     occlude it totally.
//!   - *Shading*: `albedo / pi * L . (V * H_n)` per channel: one SH product per vertex
//!     (visibility times the clamped cosine turned to the normal) and three dot products. This
//!     is exact for the band-limited light and cheaper than a product matrix of the light; an
//!     unoccluded vertex gets exactly the unshadowed transfer. Then each channel is clamped to
//!     `[0, unshadowed]` (shadows only take light away): on the default scene at order 4 the
//!     truncated visibility puts 9% of the vertices over it by more than 1%, and hundreds of
//!     overlapping spheres ring far more; the frame stats count the vertices moved.
//!   - *A separated sun* (`[light] sun = "separate"`): a sharp sun projected onto SH rings
//!     (negative lobes and overshoot the clamp must catch: 444 of the default scene's 6515
//!     vertices at order 4). Its excess over a luminance threshold becomes a directional light,
//!     shaded with the visibility evaluated toward it, `E clamp(V(s), 0, 1) max(0, n . s)` (a
//!     baked receiver's transfer toward it in place of the cosine), and only the rest of the
//!     image is projected: 79 clamped vertices, full-light RMSE 5.55e-2 to 4.64e-2 (under the
//!     first default sky's 11.6-degree sun). One basis evaluation per dispatch and `n`
//!     multiply-adds per vertex.
//!   - *The sun's shadows from the spheres* (`SunStage`, `[shading] sun_shadows`, default
//!     `spheres`): read from an order-4 visibility a sun a few degrees wide casts faint
//!     smudges (a small blocker's dent is about its solid angle times `n^2 / 4 pi`), so the
//!     sun's visibility is traced past every blocker's fitted spheres, field blockers' too
//!     (`sun_visibility`: the product over spheres of the uncovered fraction of the sun's
//!     disc, radius 1.5 times the separated sun's mean spread, the radius of a uniform disc
//!     of that mean angle). The field blockers' spheres join the one `SphereSet`, after the
//!     SHEXP clusters, so the sphere skinning runs once. Default scene, frame 0, HYB, orders
//!     2..6, full-light RMSE against 1024 rays: 5.62 / 5.18 / 5.10 / 5.05 / 5.06e-2 by the
//!     spheres, 9.88 / 8.59 / 7.94 / 7.26 / 6.66e-2 by SH, 12.09 / 9.78 / 8.92 / 7.48 /
//!     6.92e-2 with the sun not separated; under the earlier broad sun, 4.11e-2 against
//!     4.64e-2 at order 4 (those with the spheres' coverages multiplied, before the union
//!     below). A cluster or sphere whose cap keeps the sun's radius from it costs
//!     a few multiply-adds, no square root (the default scene's sun stage 1.42 to 0.36 ms per
//!     frame with that test before the angles; 0.45 ms of an 8.7 ms frame on the CPU, 2.3 ms
//!     of 57-70 ms on llvmpipe through wgpu and Vulkan, `prt render --frames 20
//!     [--backend B --sync-stages]`). The disc's radius, swept as a multiple of the mean
//!     spread (default scene, frame 0, order 4, full-light RMSE, coverages multiplied): 0.75 /
//!     1.0 / 1.25 / 1.5 /
//!     1.75 / 2.0 / 2.25 / 3.0 give 5.707 / 5.354 / 5.147 / 5.016 / 4.956 / 4.945 / 4.982 /
//!     5.271e-2; 1.5 (the disc of the same mean angle, about twice the lobe's standard
//!     deviation) is kept for its reason, the 1.4% a wider one gains being the blur hedging
//!     the spheres' misfit of the meshes. *Overlapping caps*: a product of uncovered
//!     fractions counts the part of the disc two caps share twice, so denser sphere sets
//!     shaded darker (the crate and the ring fitted with 16 / 32 / 64 spheres: 5.016 / 5.266 /
//!     5.734e-2); where two or more spheres cover part of the disc their analytic coverages
//!     are summed and scaled by the share of the disc they cover twice, which a mask of 32
//!     points per cap sees (the contract's union), and the same sets give 5.102 / 5.108 /
//!     5.051e-2: no longer a function of the sphere count, at 1.7% more error than the
//!     product's darkening happened to hide at 16 (the spheres' rounded box corners let light
//!     under the crate). The union costs nothing where one sphere covers the sun (the sun
//!     stage 0.32 ms per frame).
//!   - *Rigged sphere sets*: fitted part by part (triangles to their heaviest bone, spheres in
//!     proportion to each part's elongation, at least one), then bound to the bones with
//!     sphere-fit's `bind`: one fit over a whole body put 26 of 32 spheres in the torso and none
//!     on the forearms.
//!   - *OL at heavy occlusion*: where many spheres crowd a vertex (a character's crotch and
//!     armpits) `|f^|` leaves OL's fitted range `[0, 8]` and OL's mean visibility exceeds one
//!     (0.45 above in the default scene). HYB (the default) and PS scale first and stay at or
//!     below one; the conformance test states this.
//!   - *Blocker kinds*: every blocker has a fitted sphere set, and every rigid one an
//!     occlusion field too; the scene file picks one per object (`blocker = "spheres" |
//!     "field"`), `prt render --method psf` switches every rigid blocker to its field and
//!     `--method ol|hyb|ps|accurate` every blocker to its spheres, so PSF and SHEXP can be
//!     compared on one scene.
//!   - *PSF*: fields are baked by field-bake at the pipeline's order when it is set up, through
//!     the field cache (`runtime/src/fields.rs`: keyed by an FNV-1a hash of mesh, parameters,
//!     order, kind and field-bake's `BAKE_REVISION`; a file is used only if its CRC, kind,
//!     order, key and dimensions all match, else it is baked again and written atomically with a
//!     per-process temporary name). Per frame the host builds each field's record (world-to-
//!     object affine, world bound, shell layout; `runtime/src/shells.rs`) and SH rotation
//!     (object to world, packed bands); `multiply_fields` looks the field up in the object frame
//!     with field-bake's own generic `shell_lookup` (the same code field-bake tests), turns it
//!     with `apply_packed` and multiplies it into the SHEXP visibility. One product per blocker
//!     in range is the fewest a sequential product allows; culled pairs (beyond the outermost
//!     shell, bound below the horizon) cost nothing.
//!   - *Local lights (SRF)*: an object with `emit = rgb` is a light whose shape is its mesh;
//!     its source radiance field (the projection of the directions that hit the shape, per unit
//!     radiance) is baked and cached like an occlusion field, but sampled only inside the cone
//!     that holds the light's bounding sphere: with whole-sphere sampling a small light got a
//!     handful of the 512 rays and its field was mostly noise (30-50% errors), with the cone
//!     every ray can hit it. `gather_sources` sums `rgb * R s` per vertex (beyond the outer
//!     shell scaled by `(r_last/r)^2`); shading adds `S . (V * H_n)`, so the same blockers
//!     shadow local light. A small light seen past a near blocker is SH's hard case (the
//!     product of two truncated functions); the conformance test states the bounds per order.
//!   - *Rigid self-shadowing*: a rigid receiver with `self_shadow` that blocks by its field
//!     leaves its own field out and is shaded with its baked shadowed transfer (field-bake,
//!     1024 rays per vertex, at set-up), turned to the world each frame by its field's rotation
//!     (`turn_transfer`): `V_others * T_self` replaces `V * H_n`.
//!   - *Plan*: made at set-up from the scene: sphere stages only with sphere blockers (the
//!     visibility buffer then holds one, written once), the field stage only with field
//!     blockers, the source stage and the local-light shading only with local lights, the
//!     transfer path only with rigid self-shadowing receivers, and no self-shadow term for a
//!     receiver that cannot shadow itself (sphere-fit's `cannot_shadow_itself`: no vertex in
//!     front of any triangle's plane, i.e. flat or convex). `prt render` prints it, the
//!     fields' memory and where each field came from (baked, cached, rebuilt).
//!   - *References*: the same vertices posed in f64 and ray traced against the blockers' true
//!     meshes under the same SH light, so the error is visibility alone; vertices buried inside
//!     a blocker's closed mesh (overlapping capsules at the joints) are invisible and excluded
//!     (and counted).

use rayon::prelude::*;
use std::sync::Mutex;
use std::time::Instant;

use scene::{BlockerKind, Scene};
use sh_exp::methods::ExpMethod;

use crate::backend::{Backend, BackendError, RasterPass};
use crate::fields::FieldCache;
use crate::host::{bakes_transfer, shadows_itself, traces_sun, HostData};
use crate::image::Image;
use crate::kernels::{AccumulateParams, BandWindow, Dispatch, Kernel, FLAG_RECEIVER};
use crate::shells::ShellSet;
use crate::timing::{Stage, StageTimes};
use crate::RuntimeError;

pub use crate::host::Layout;

/// Rays per vertex of the baked transfer of rigid self-shadowing receivers.
pub const TRANSFER_RAYS: usize = 1024;

fn words<T: bytemuck::Pod>(data: &[T]) -> &[u32] {
    bytemuck::cast_slice(data)
}

/// Culling counts of one frame, over receiver vertices.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairStats {
    /// Vertex-sphere pairs whose log was accumulated.
    pub accumulated: u64,
    /// Pairs skipped (too small, below the horizon, own sphere), clusters counted by size.
    pub culled: u64,
    /// Vertex-field pairs multiplied in (PSF).
    pub fields_multiplied: u64,
    /// Vertex-field pairs culled (out of range, below the horizon).
    pub fields_culled: u64,
    /// Vertices whose shaded radiance the safety net clamped into `[0, unshadowed]` (SH
    /// ringing; see `shade` in [`crate::kernels`]) by more than its tolerance.
    pub clamped: u64,
    /// Over those vertices, the largest move of a channel relative to its unshadowed
    /// radiance (0 with none): how far the clamped radiance was out of bounds.
    pub clamped_largest_move: f32,
    /// Over those vertices, the mean of each one's largest relative move (0 with none).
    pub clamped_mean_move: f32,
}

/// One rendered frame.
pub struct FrameResult {
    /// The rasterised frame.
    pub image: Image,
    /// Time per stage, as [`Self::clock`] says: each stage's work on the host, or its
    /// device work (a wait after every stage, or the device's timestamps inside the one
    /// submission). Untimed frames hold the host's recording time per stage, the device's
    /// work showing up where the frame waits for its image (the raster stage).
    pub times: StageTimes,
    /// Where [`Self::times`] came from.
    pub clock: StageClock,
    /// The host's clock per stage, whatever [`Self::clock`] is: with one submission, each
    /// stage's recording time, and the frame's wait for its image in the raster stage; its
    /// total is the frame's wall time.
    pub host: StageTimes,
    /// Submissions and host waits of the frame (its image readback included; the culling
    /// counters' readback after it not).
    pub submits: kernel_contract::SubmitCounts,
    /// Culling counts.
    pub pairs: PairStats,
}

/// Every object's rest-to-world bone matrices for one frame (a rigid object: one, its
/// placement; a rigged one: its skeleton's, placement included), in scene object order.
#[derive(Clone, Debug, PartialEq)]
pub struct FramePose {
    /// Per object, its bones.
    pub bones: Vec<Vec<glam::DMat4>>,
}

impl FramePose {
    /// The scene's own animation at time `t` seconds.
    pub fn of_scene(scene: &Scene, t: f64) -> Self {
        Self {
            bones: scene.objects.iter().map(|o| o.bones_at(t)).collect(),
        }
    }

    /// Sets object `object`'s placement (a rigid object) or its bones (a rigged one).
    pub fn set(&mut self, object: usize, bones: Vec<glam::DMat4>) {
        self.bones[object] = bones;
    }

    /// One list per object, as many bones as each has, finite.
    fn check(&self, scene: &Scene) -> Result<(), RuntimeError> {
        if self.bones.len() != scene.objects.len() {
            return Err(RuntimeError::Scene(format!(
                "a pose of {} objects for a scene of {}",
                self.bones.len(),
                scene.objects.len()
            )));
        }
        for (object, bones) in scene.objects.iter().zip(&self.bones) {
            if bones.len() != object.bone_count() || bones.iter().any(|m| !m.is_finite()) {
                return Err(RuntimeError::Scene(format!(
                    "object '{}': a pose of {} bones (finite matrices) for its {}",
                    object.name,
                    bones.len(),
                    object.bone_count()
                )));
            }
        }
        Ok(())
    }
}

/// How a frame's stage times were taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StageClock {
    /// On the host, by a backend that runs there (no device queue).
    Host,
    /// On the host, waiting for the device after every stage (`set_sync_stages`).
    HostSynchronised,
    /// The device's timestamp queries around every pass of the one submission.
    DeviceTimestamps,
    /// Not per stage: one submission on a device without timestamps (the total holds).
    Untimed,
}

impl StageClock {
    /// Whether the times are per stage.
    pub fn per_stage(self) -> bool {
        self != StageClock::Untimed
    }

    /// How the output names it.
    pub fn describe(self) -> &'static str {
        match self {
            StageClock::Host => "host clock",
            StageClock::HostSynchronised => "host clock, a device wait after every stage",
            StageClock::DeviceTimestamps => "device timestamps, the frame in one submission",
            StageClock::Untimed => "one submission, no timestamps: the device's time as a whole",
        }
    }
}

/// A frame's device buffers, as [`FramePipeline::frame_buffers`] describes them.
pub struct FrameBuffers<'a, Buffer> {
    /// Posed positions, `(x, y, z, 0)` per vertex.
    pub positions: &'a Buffer,
    /// Posed unit normals, `(x, y, z, 0)` per vertex.
    pub normals: &'a Buffer,
    /// Shaded linear radiance, `(r, g, b, 0)` per vertex.
    pub radiance: &'a Buffer,
    /// Triangles: three u32 vertex indices each.
    pub indices: &'a Buffer,
}

/// Per-vertex results read back from the backend, world space.
#[derive(Clone, Debug, PartialEq)]
pub struct VertexData {
    /// Posed positions.
    pub positions: Vec<[f32; 3]>,
    /// Posed unit normals.
    pub normals: Vec<[f32; 3]>,
    /// Diffuse albedo.
    pub albedo: Vec<[f32; 3]>,
    /// Shaded outgoing radiance.
    pub radiance: Vec<[f32; 3]>,
}

/// The stages a scene needs, decided at set-up: no sphere stages without sphere blockers,
/// no field stage without field blockers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    /// Accumulate log and exp (SHEXP) run.
    pub spheres: bool,
    /// The separated sun's visibility is traced past every blocker's spheres
    /// (`sun_visibility`) and shading reads it in place of the SH visibility toward the sun.
    pub sun: bool,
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

/// Creates buffers on a backend and counts their bytes.
struct Allocator<'a, B: Backend> {
    backend: &'a B,
    bytes: usize,
}

impl<B: Backend> Allocator<'_, B> {
    fn zeroed(&mut self, label: &'static str, words: usize) -> Result<B::Buffer, BackendError> {
        let words = words.max(1);
        self.bytes += 4 * words;
        self.backend.create_buffer(label, words)
    }

    fn upload(&mut self, label: &'static str, data: &[u32]) -> Result<B::Buffer, BackendError> {
        let buffer = self.zeroed(label, data.len())?;
        if !data.is_empty() {
            self.backend.write_buffer(&buffer, data)?;
        }
        Ok(buffer)
    }
}

/// Skinning of the vertices: rest data, the bone palette the host writes per frame, and
/// the posed points and normals every later stage reads.
///
/// Only the objects whose bones changed since their vertices were last posed are skinned
/// (static geometry is posed once; the 1M-vertex bench plane spent 12 ms a frame re-skinning
/// itself): `Skinning::set_palette` compares the frame's palette with the one the posed
/// buffers hold, object by object, and the stage dispatches one `skin_vertices` per run of
/// changed objects.
pub struct Skinning<B: Backend> {
    rest_points: B::Buffer,
    rest_normals: B::Buffer,
    influences: B::Buffer,
    bones: B::Buffer,
    points: B::Buffer,
    normals: B::Buffer,
    posed: Mutex<Posed>,
}

/// What the posed buffers hold and what the skinning stage updates.
struct Posed {
    /// The palette the posed points and normals were last computed with (`None` before the
    /// first frame).
    palette: Option<Vec<f32>>,
    /// The palette written for the frame being recorded, until its skinning stage runs.
    next: Option<Vec<f32>>,
    /// The runs of vertices `(first, count)` the stage poses: those whose objects' bones in
    /// `next` differ from `palette` (every vertex until a palette is written).
    runs: Vec<(u32, u32)>,
}

impl<B: Backend> Skinning<B> {
    fn new(alloc: &mut Allocator<'_, B>, data: &HostData) -> Result<Self, BackendError> {
        alloc.backend.prepare(&Kernel::SkinVertices { first: 0 })?;
        let v = data.layout.vertices;
        Ok(Self {
            rest_points: alloc.upload("rest_points", words(&data.rest_points))?,
            rest_normals: alloc.upload("rest_normals", words(&data.rest_normals))?,
            influences: alloc.upload("influences", words(&data.influences))?,
            bones: alloc.zeroed("bones", 16 * data.layout.bones)?,
            points: alloc.zeroed("points", 4 * v)?,
            normals: alloc.zeroed("normals", 4 * v)?,
            posed: Mutex::new(Posed {
                palette: None,
                next: None,
                runs: vec![(0, v as u32)],
            }),
        })
    }

    /// Writes the frame's bone `palette` (`bones_per_object` matrices per object, in object
    /// order) and notes which objects' vertices (from `vertex_offsets`, the layout's) the
    /// skinning stage must pose again.
    fn set_palette(
        &self,
        backend: &B,
        palette: Vec<f32>,
        bones_per_object: impl Iterator<Item = usize>,
        vertex_offsets: &[usize],
    ) -> Result<(), BackendError> {
        let mut posed = self.posed.lock().expect("posed lock");
        let mut runs: Vec<(u32, u32)> = Vec::new();
        let mut bone = 0;
        for (object, bones) in bones_per_object.enumerate() {
            let words = 16 * bone..16 * (bone + bones);
            bone += bones;
            let changed = posed.palette.as_ref().is_none_or(|old| {
                // Bits, not values: a pose is finite (checked), and -0 against 0 re-skins.
                old[words.clone()]
                    .iter()
                    .zip(&palette[words.clone()])
                    .any(|(a, b)| a.to_bits() != b.to_bits())
            });
            let (first, end) = (vertex_offsets[object], vertex_offsets[object + 1]);
            if !changed || first == end {
                continue;
            }
            match runs.last_mut() {
                Some((start, count)) if (*start + *count) as usize == first => {
                    *count += (end - first) as u32;
                }
                _ => runs.push((first as u32, (end - first) as u32)),
            }
        }
        backend.write_buffer(&self.bones, words(&palette))?;
        posed.next = Some(palette);
        posed.runs = runs;
        Ok(())
    }

    /// The frame's skinning stage ran: the posed buffers hold the pending palette's pose.
    fn mark_posed(&self) {
        let mut posed = self.posed.lock().expect("posed lock");
        if let Some(palette) = posed.next.take() {
            posed.palette = Some(palette);
        }
    }

    /// One `skin_vertices` per run of objects to pose again: those of the frame being
    /// recorded, else of the last frame (every object before the first).
    fn dispatches(&self) -> Result<Vec<Dispatch<'_, B::Buffer>>, BackendError> {
        let posed = self.posed.lock().expect("posed lock");
        posed
            .runs
            .iter()
            .filter(|(_, count)| *count > 0)
            .map(|&(first, count)| {
                Dispatch::new(
                    Kernel::SkinVertices { first },
                    &[
                        ("rest_points", &self.rest_points),
                        ("rest_normals", &self.rest_normals),
                        ("influences", &self.influences),
                        ("bones", &self.bones),
                        ("out_points", &self.points),
                        ("out_normals", &self.normals),
                    ],
                    count,
                )
            })
            .collect()
    }
}

/// The posed points and normals and the vertex info, as the per-vertex kernels bind them.
fn vertex_bindings<'a, B: Backend>(
    skinning: &'a Skinning<B>,
    receivers: &'a Receivers<B>,
) -> [(&'static str, &'a B::Buffer); 3] {
    [
        ("points", &skinning.points),
        ("normals", &skinning.normals),
        ("vertex_info", &receivers.vertex_info),
    ]
}

/// What every receiver vertex carries through the frame: its flags, albedo, triangles, the
/// visibility the blocker stages build and the radiance shading writes.
pub struct Receivers<B: Backend> {
    vertex_info: B::Buffer,
    vertex_info_host: Vec<[u32; 2]>,
    albedo: B::Buffer,
    albedo_host: Vec<[f32; 4]>,
    indices: B::Buffer,
    light: B::Buffer,
    /// The light's separated sun (zero irradiance without one).
    sun: B::Buffer,
    /// Visibility after SHEXP (unit visibility when no sphere stage runs).
    visibility: B::Buffer,
    radiance: B::Buffer,
    /// Per vertex, the bits of the largest relative move where shading clamped its radiance
    /// (0 elsewhere).
    clamped: B::Buffer,
    /// Per-vertex colours of [`FramePipeline::raster_colors`].
    colors: B::Buffer,
}

/// The kernels' record of `light`'s sun: zero irradiance without one.
fn sun_record(light: &scene::Light) -> kernel_contract::SunLight {
    light
        .sun
        .map_or_else(Default::default, |sun| kernel_contract::SunLight {
            direction: sun.direction.map(|x| x as f32),
            angular_radius: sun.disc_radius() as f32,
            irradiance: sun.irradiance.map(|x| x as f32),
            ..Default::default()
        })
}

impl<B: Backend> Receivers<B> {
    fn new(
        alloc: &mut Allocator<'_, B>,
        scene: &Scene,
        data: &HostData,
        with_spheres: bool,
    ) -> Result<Self, BackendError> {
        let order = scene.order;
        let n = order * order;
        let v = data.layout.vertices;
        let mut light = Vec::with_capacity(3 * n);
        for channel in 0..3 {
            light.extend(scene.light.coeffs(order).iter().map(|l| l[channel] as f32));
        }
        let visibility = alloc.zeroed("visibility", n * v)?;
        if !with_spheres {
            // Without sphere blockers the SHEXP stages do not run: visibility stays one.
            let mut unit = vec![0.0f32; n * v];
            unit.iter_mut()
                .step_by(n)
                .for_each(|x| *x = sh_exp::logexp::SQRT_4PI as f32);
            alloc.backend.write_buffer(&visibility, words(&unit))?;
        }
        Ok(Self {
            vertex_info: alloc.upload("vertex_info", words(&data.vertex_info))?,
            vertex_info_host: data.vertex_info.clone(),
            albedo: alloc.upload("albedo", words(&data.albedo))?,
            albedo_host: data.albedo.clone(),
            indices: alloc.upload("indices", words(&data.indices))?,
            light: alloc.upload("light", words(&light))?,
            sun: alloc.upload("sun", bytemuck::cast_slice(&[sun_record(&scene.light)]))?,
            visibility,
            radiance: alloc.zeroed("radiance", 4 * v)?,
            clamped: alloc.zeroed("clamped", v)?,
            colors: alloc.zeroed("colors", 4 * v)?,
        })
    }
}

/// The blockers' spheres on the device: the rest spheres and their cut into clusters, the
/// posed spheres and the cluster bounds, skinned every frame. Sphere blockers' come first
/// (SHEXP reads those), then under a separated sun field blockers' (the sun's visibility
/// reads them all).
pub struct SphereSet<B: Backend> {
    rest_spheres: B::Buffer,
    influences: B::Buffer,
    clusters: B::Buffer,
    spheres: B::Buffer,
    bounds: B::Buffer,
}

impl<B: Backend> SphereSet<B> {
    fn new(alloc: &mut Allocator<'_, B>, data: &HostData) -> Result<Self, BackendError> {
        let layout = &data.layout;
        let set = Self {
            rest_spheres: alloc.upload("rest_spheres", words(&data.rest_spheres))?,
            influences: alloc.upload("sphere_influences", words(&data.sphere_influences))?,
            clusters: alloc.upload("clusters", words(&data.clusters))?,
            spheres: alloc.zeroed("spheres", 4 * layout.spheres)?,
            bounds: alloc.zeroed("bounds", 4 * layout.clusters)?,
        };
        for kernel in [Kernel::SkinSpheres, Kernel::BoundClusters] {
            alloc.backend.prepare(&kernel)?;
        }
        Ok(set)
    }

    fn skin_dispatches<'a>(
        &'a self,
        skinning: &'a Skinning<B>,
        layout: &Layout,
    ) -> Result<Vec<Dispatch<'a, B::Buffer>>, BackendError> {
        Ok(vec![
            Dispatch::new(
                Kernel::SkinSpheres,
                &[
                    ("rest_spheres", &self.rest_spheres),
                    ("influences", &self.influences),
                    ("bones", &skinning.bones),
                    ("out_spheres", &self.spheres),
                ],
                layout.spheres as u32,
            )?,
            Dispatch::new(
                Kernel::BoundClusters,
                &[
                    ("spheres", &self.spheres),
                    ("clusters", &self.clusters),
                    ("out_bounds", &self.bounds),
                ],
                layout.clusters as u32,
            )?,
        ])
    }

    /// A per-vertex kernel over these spheres: the vertices' bindings, the posed spheres,
    /// the clusters and their bounds, and `others` (the kernel's own).
    fn vertex_dispatch<'a>(
        &'a self,
        kernel: Kernel,
        (skinning, receivers): (&'a Skinning<B>, &'a Receivers<B>),
        others: &[(&'static str, &'a B::Buffer)],
        vertices: u32,
    ) -> Result<Dispatch<'a, B::Buffer>, BackendError> {
        Dispatch::new(
            kernel,
            &[
                vertex_bindings(skinning, receivers).as_slice(),
                &[
                    ("spheres", &self.spheres),
                    ("clusters", &self.clusters),
                    ("bounds", &self.bounds),
                ],
                others,
            ]
            .concat(),
            vertices,
        )
    }
}

/// SHEXP for sphere blockers: the log visibility of their clusters and its exp.
pub struct SphereStage<B: Backend> {
    log: B::Buffer,
    stats: B::Buffer,
    accumulate: AccumulateParams,
    method: ExpMethod,
}

impl<B: Backend> SphereStage<B> {
    fn new(
        alloc: &mut Allocator<'_, B>,
        scene: &Scene,
        layout: &Layout,
    ) -> Result<Self, BackendError> {
        let order = scene.order as u32;
        let n = scene.order * scene.order;
        let accumulate = AccumulateParams {
            order,
            clusters: layout.shexp_clusters as u32,
            min_sin: scene.culling.min_angle_deg.to_radians().sin() as f32,
            lod_sin: scene.culling.lod_angle_deg.to_radians().sin() as f32,
            self_margin: scene.culling.self_margin as f32,
            horizon: scene.culling.horizon,
            list_slots: scene.culling.list_slots as u32,
            overlap: scene.culling.overlap,
        };
        let stage = Self {
            log: alloc.zeroed("log", n * layout.vertices)?,
            stats: alloc.zeroed("stats", 2 * layout.vertices)?,
            accumulate,
            method: scene.method,
        };
        for kernel in [Kernel::AccumulateLog(accumulate), stage.exp_kernel()] {
            alloc.backend.prepare(&kernel)?;
        }
        Ok(stage)
    }

    fn exp_kernel(&self) -> Kernel {
        Kernel::Exp {
            order: self.accumulate.order,
            method: self.method,
        }
    }

    fn accumulate_dispatch<'a>(
        &'a self,
        set: &'a SphereSet<B>,
        skinning: &'a Skinning<B>,
        receivers: &'a Receivers<B>,
        vertices: u32,
    ) -> Result<Dispatch<'a, B::Buffer>, BackendError> {
        set.vertex_dispatch(
            Kernel::AccumulateLog(self.accumulate),
            (skinning, receivers),
            &[("out_log", &self.log), ("out_stats", &self.stats)],
            vertices,
        )
    }

    fn exp_dispatch<'a>(
        &'a self,
        receivers: &'a Receivers<B>,
        vertices: u32,
    ) -> Result<Dispatch<'a, B::Buffer>, BackendError> {
        Dispatch::new(
            self.exp_kernel(),
            &[
                ("log_visibility", &self.log),
                ("out_visibility", &receivers.visibility),
            ],
            vertices,
        )
    }
}

/// The separated sun's visibility past every blocker's spheres, which shading reads in
/// place of the SH visibility toward the sun.
pub struct SunStage<B: Backend> {
    visibility: B::Buffer,
    kernel: Kernel,
}

impl<B: Backend> SunStage<B> {
    fn new(
        alloc: &mut Allocator<'_, B>,
        scene: &Scene,
        layout: &Layout,
    ) -> Result<Self, BackendError> {
        let kernel = Kernel::SunVisibility {
            clusters: layout.clusters as u32,
            self_margin: scene.culling.self_margin as f32,
        };
        alloc.backend.prepare(&kernel)?;
        Ok(Self {
            visibility: alloc.zeroed("sun_visibility", layout.vertices)?,
            kernel,
        })
    }

    fn dispatch<'a>(
        &'a self,
        set: &'a SphereSet<B>,
        skinning: &'a Skinning<B>,
        receivers: &'a Receivers<B>,
        vertices: u32,
    ) -> Result<Dispatch<'a, B::Buffer>, BackendError> {
        set.vertex_dispatch(
            self.kernel,
            (skinning, receivers),
            &[
                ("sun", &receivers.sun),
                ("out_sun_visibility", &self.visibility),
            ],
            vertices,
        )
    }
}

/// Baked transfer of rigid self-shadowing receivers, turned to the world each frame by
/// their field's rotation.
pub struct TransferPart<B: Backend> {
    transfer: B::Buffer,
    transfer_rotation: B::Buffer,
    world_transfer: B::Buffer,
}

/// PSF for rigid blockers: their occlusion fields, the visibility with the fields
/// multiplied in, and the baked transfer of receivers shaded by it.
pub struct FieldStage<B: Backend> {
    set: ShellSet<B>,
    shadowed: B::Buffer,
    stats: B::Buffer,
    transfer: Option<TransferPart<B>>,
}

impl<B: Backend> FieldStage<B> {
    fn new(
        alloc: &mut Allocator<'_, B>,
        scene: &Scene,
        layout: &Layout,
        set: ShellSet<B>,
    ) -> Result<Self, RuntimeError> {
        let order = scene.order;
        let n = order * order;
        let v = layout.vertices;
        alloc.backend.prepare(&Kernel::MultiplyFields {
            order: order as u32,
            blockers: set.len() as u32,
        })?;
        let transfer = if scene.objects.iter().any(bakes_transfer) {
            alloc.backend.prepare(&Kernel::TurnTransfer {
                order: order as u32,
            })?;
            Some(Self::bake_transfer(alloc, scene, layout, &set)?)
        } else {
            None
        };
        Ok(Self {
            shadowed: alloc.zeroed("shadowed", n * v)?,
            stats: alloc.zeroed("field_stats", 2 * v)?,
            set,
            transfer,
        })
    }

    /// Per vertex, its transfer (object frame) and the offset of its object's rotation
    /// among the field rotations (`u32::MAX`: none).
    fn bake_transfer(
        alloc: &mut Allocator<'_, B>,
        scene: &Scene,
        layout: &Layout,
        set: &ShellSet<B>,
    ) -> Result<TransferPart<B>, RuntimeError> {
        let order = scene.order;
        let n = order * order;
        let v = layout.vertices;
        let mut transfer = vec![0.0f32; n * v];
        let mut transfer_rotation = vec![u32::MAX; v];
        for (o, object) in scene.objects.iter().enumerate() {
            if !bakes_transfer(object) {
                continue;
            }
            let member = set.member_of(o).expect("a field blocker has a field");
            let baked: Vec<f64> = match &object.baked.transfer {
                Some(path) => read_transfer_file(object, path, order)?,
                None => {
                    field_bake::transfer::bake_transfer(
                        &object.mesh,
                        order,
                        field_bake::transfer::TransferKind::Shadowed,
                        TRANSFER_RAYS,
                        o as u64,
                    )
                    .transfer
                }
            };
            let first = layout.vertex_offsets[o];
            // Baked with the diffuse 1/pi, which shading applies itself.
            for (k, value) in baked.iter().enumerate() {
                transfer[first * n + k] = (*value * std::f64::consts::PI) as f32;
            }
            let slot = (member * sh_core::rotation::block_offset(order)) as u32;
            transfer_rotation[first..layout.vertex_offsets[o + 1]].fill(slot);
        }
        Ok(TransferPart {
            transfer: alloc.upload("transfer", words(&transfer))?,
            transfer_rotation: alloc.upload("transfer_rotation", &transfer_rotation)?,
            world_transfer: alloc.zeroed("world_transfer", n * v)?,
        })
    }

    fn dispatches<'a>(
        &'a self,
        order: u32,
        skinning: &'a Skinning<B>,
        receivers: &'a Receivers<B>,
        vertices: u32,
    ) -> Result<Vec<Dispatch<'a, B::Buffer>>, BackendError> {
        let mut out = vec![Dispatch::new(
            Kernel::MultiplyFields {
                order,
                blockers: self.set.len() as u32,
            },
            &[
                vertex_bindings(skinning, receivers).as_slice(),
                &self.set.bindings(),
                &[
                    ("visibility", &receivers.visibility),
                    ("out_visibility", &self.shadowed),
                    ("out_stats", &self.stats),
                ],
            ]
            .concat(),
            vertices,
        )?];
        if let Some(t) = &self.transfer {
            out.push(Dispatch::new(
                Kernel::TurnTransfer { order },
                &[
                    ("transfer", &t.transfer),
                    ("transfer_rotation", &t.transfer_rotation),
                    ("rotations", &self.set.rotations),
                    ("out_world_transfer", &t.world_transfer),
                ],
                vertices,
            )?);
        }
        Ok(out)
    }
}

/// SRF for local lights: their source radiance fields, the light gathered per vertex and
/// the emitters' own emission.
pub struct SourceStage<B: Backend> {
    set: ShellSet<B>,
    vertex_light: B::Buffer,
    emission: B::Buffer,
}

impl<B: Backend> SourceStage<B> {
    fn new(
        alloc: &mut Allocator<'_, B>,
        scene: &Scene,
        layout: &Layout,
        set: ShellSet<B>,
    ) -> Result<Self, BackendError> {
        let order = scene.order;
        alloc.backend.prepare(&Kernel::GatherSources {
            order: order as u32,
            sources: set.len() as u32,
        })?;
        let emission: Vec<[f32; 4]> = scene
            .objects
            .iter()
            .flat_map(|o| {
                let e = o.emission.unwrap_or([0.0; 3]).map(|c| c as f32);
                std::iter::repeat_n([e[0], e[1], e[2], 0.0], o.mesh.positions.len())
            })
            .collect();
        Ok(Self {
            vertex_light: alloc.zeroed("vertex_light", 3 * order * order * layout.vertices)?,
            emission: alloc.upload("emission", words(&emission))?,
            set,
        })
    }

    fn dispatch<'a>(
        &'a self,
        order: u32,
        skinning: &'a Skinning<B>,
        receivers: &'a Receivers<B>,
        vertices: u32,
    ) -> Result<Dispatch<'a, B::Buffer>, BackendError> {
        Dispatch::new(
            Kernel::GatherSources {
                order,
                sources: self.set.len() as u32,
            },
            &[
                vertex_bindings(skinning, receivers).as_slice(),
                &self.set.bindings(),
                &[("out_vertex_light", &self.vertex_light)],
            ]
            .concat(),
            vertices,
        )
    }
}

/// The pipeline's buffers on a backend, by stage.
pub struct FramePipeline<B: Backend> {
    /// Where each object's data sits in the flat buffers.
    pub layout: Layout,
    /// The stages this scene runs.
    pub plan: Plan,
    order: usize,
    /// The scene's visibility window at `order`, as `shade` takes it.
    window: BandWindow,
    skinning: Skinning<B>,
    receivers: Receivers<B>,
    sphere_set: Option<SphereSet<B>>,
    spheres: Option<SphereStage<B>>,
    sun: Option<SunStage<B>>,
    fields: Option<FieldStage<B>>,
    sources: Option<SourceStage<B>>,
    buffer_bytes: usize,
    sync_stages: bool,
    /// The environment behind the geometry, per pixel ([`background`]).
    background: Vec<[f32; 3]>,
}

impl<B: Backend> FramePipeline<B> {
    /// Whether [`Self::render`] waits for the device after every stage, so that each
    /// stage's time includes its device work (today's timing on devices without timestamp
    /// queries), or records the whole frame for one submission (the default).
    pub fn set_sync_stages(&mut self, sync: bool) {
        self.sync_stages = sync;
    }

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
        let data = HostData::new(scene);
        let layout = data.layout.clone();
        let mut alloc = Allocator { backend, bytes: 0 };
        let sphere_set = if layout.spheres > 0 {
            Some(SphereSet::new(&mut alloc, &data)?)
        } else {
            None
        };
        let with_spheres = layout.shexp_clusters > 0;
        let spheres = if with_spheres {
            Some(SphereStage::new(&mut alloc, scene, &layout)?)
        } else {
            None
        };
        let sun = if traces_sun(scene) && sphere_set.is_some() {
            Some(SunStage::new(&mut alloc, scene, &layout)?)
        } else {
            None
        };
        let skinning = Skinning::new(&mut alloc, &data)?;
        let window = BandWindow::from_factors(&scene.visibility_factors(order));
        backend.prepare(&Self::shade_kernel_for(order, false, false, false, window))?;
        let field_set = ShellSet::new(backend, scene, cache, order, "fields", |o| {
            (o.kind == BlockerKind::Field).then_some(None)
        })?;
        let source_set = ShellSet::new(backend, scene, cache, order, "source_fields", |o| {
            o.emission.map(Some)
        })?;
        let fields = if field_set.is_empty() {
            None
        } else {
            alloc.bytes += field_set.buffer_bytes;
            Some(FieldStage::new(&mut alloc, scene, &layout, field_set)?)
        };
        let sources = if source_set.is_empty() {
            None
        } else {
            alloc.bytes += source_set.buffer_bytes;
            Some(SourceStage::new(&mut alloc, scene, &layout, source_set)?)
        };
        let plan = Plan {
            spheres: with_spheres,
            sun: sun.is_some(),
            fields: fields.is_some(),
            sources: sources.is_some(),
            transfer: fields.as_ref().is_some_and(|f| f.transfer.is_some()),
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
        let receivers = Receivers::new(&mut alloc, scene, &data, with_spheres)?;
        backend.prepare(&Self::shade_kernel_for(
            order,
            plan.sources,
            plan.transfer,
            plan.sun,
            window,
        ))?;
        Ok(Self {
            layout,
            plan,
            order,
            window,
            skinning,
            receivers,
            sphere_set,
            spheres,
            sun,
            fields,
            sources,
            buffer_bytes: alloc.bytes,
            sync_stages: false,
            background: background(scene),
        })
    }

    /// The SH order.
    pub fn order(&self) -> usize {
        self.order
    }

    /// The rigid blockers' occlusion fields, if the field stage runs.
    pub fn fields(&self) -> Option<&ShellSet<B>> {
        self.fields.as_ref().map(|f| &f.set)
    }

    /// The local lights' source radiance fields, if the source stage runs.
    pub fn sources(&self) -> Option<&ShellSet<B>> {
        self.sources.as_ref().map(|s| &s.set)
    }

    fn shade_kernel_for(
        order: usize,
        local_lights: bool,
        transfer: bool,
        sun_visibility: bool,
        window: BandWindow,
    ) -> Kernel {
        Kernel::Shade {
            order: order as u32,
            local_lights,
            transfer,
            sun_visibility,
            window,
        }
    }

    /// Renders frame `frame` of `scene` (the scene the pipeline was built from), posed by
    /// the scene's own animation.
    pub fn render(
        &self,
        backend: &B,
        scene: &Scene,
        frame: usize,
    ) -> Result<FrameResult, RuntimeError> {
        self.render_pose(
            backend,
            scene,
            &FramePose::of_scene(scene, scene.time(frame)),
        )
    }

    /// Renders `scene` in `pose`: the application, not the scene's tracks and clips, places
    /// every object and poses every bone (a game's own animation system driving the frame).
    pub fn render_pose(
        &self,
        backend: &B,
        scene: &Scene,
        pose: &FramePose,
    ) -> Result<FrameResult, RuntimeError> {
        let mut times = StageTimes::default();
        let before = backend.submit_counts();
        // Every pass recorded, with its stage, to read device timestamps against.
        let mut passes: Vec<(Stage, &'static str)> = Vec::new();
        self.record_stages(backend, scene, pose, &mut times, &mut passes)?;
        let start = Instant::now();
        let image = self.raster(backend, scene)?;
        times.add(Stage::Raster, start.elapsed());
        passes.push((Stage::Raster, "raster"));
        let submits = backend.submit_counts() - before;
        let host = times.clone();
        let sync = self.sync_stages;
        let (times, clock) = if sync {
            (times, StageClock::HostSynchronised)
        } else if submits.submissions == 0 {
            (times, StageClock::Host)
        } else {
            match (submits.submissions, backend.device_times()) {
                (1, Some(device)) => match Self::device_stage_times(&device, &passes, &times) {
                    Some(device_times) => (device_times, StageClock::DeviceTimestamps),
                    None => (times, StageClock::Untimed),
                },
                _ => (times, StageClock::Untimed),
            }
        };
        Ok(FrameResult {
            image,
            times,
            clock,
            host,
            submits,
            pairs: self.pair_stats(backend)?,
        })
    }

    /// Records every stage of `pose`'s frame up to shading, and no raster pass and no
    /// readback: the frame's [`Self::frame_buffers`] then hold its posed vertices and shaded
    /// radiance for the application's own passes (on the GPU backends, once the recorded work
    /// is submitted), or [`Self::raster_view`] draws them from any camera. Returns the host's
    /// time per stage (recording only, unless [`Self::set_sync_stages`] is on).
    pub fn shade_pose(
        &self,
        backend: &B,
        scene: &Scene,
        pose: &FramePose,
    ) -> Result<StageTimes, RuntimeError> {
        let mut times = StageTimes::default();
        self.record_stages(backend, scene, pose, &mut times, &mut Vec::new())?;
        Ok(times)
    }

    /// Animation, skinning, SHEXP, fields, sources and shading of one frame, each stage's
    /// host time added to `times` and each recorded pass noted in `passes`.
    fn record_stages(
        &self,
        backend: &B,
        scene: &Scene,
        pose: &FramePose,
        times: &mut StageTimes,
        passes: &mut Vec<(Stage, &'static str)>,
    ) -> Result<(), RuntimeError> {
        pose.check(scene)?;
        let sync = self.sync_stages;
        let mut stage = |stage: Stage, work: &mut dyn FnMut() -> Result<(), RuntimeError>| {
            let start = Instant::now();
            work()?;
            if sync {
                backend.sync()?;
            }
            times.add(stage, start.elapsed());
            Ok::<(), RuntimeError>(())
        };
        stage(Stage::Animate, &mut || self.upload_bones(backend, pose))?;
        for step in [Stage::Skin, Stage::Accumulate, Stage::Exp] {
            stage(step, &mut || self.run(backend, step, passes))?;
        }
        stage(Stage::Fields, &mut || {
            if let Some(f) = &self.fields {
                f.set.upload(backend, scene, self.order, pose)?;
            }
            self.run(backend, Stage::Fields, passes)
        })?;
        stage(Stage::Sources, &mut || {
            if let Some(s) = &self.sources {
                s.set.upload(backend, scene, self.order, pose)?;
            }
            self.run(backend, Stage::Sources, passes)
        })?;
        for step in [Stage::Sun, Stage::Shade] {
            stage(step, &mut || self.run(backend, step, passes))?;
        }
        Ok(())
    }

    /// Stage times from the device's per-pass times of a frame's one submission, when they
    /// are exactly the `passes` the frame recorded (host animation keeps its host time).
    fn device_stage_times(
        device: &[(&'static str, f64)],
        passes: &[(Stage, &'static str)],
        host: &StageTimes,
    ) -> Option<StageTimes> {
        if device.len() != passes.len() {
            return None;
        }
        let mut times = StageTimes::default();
        times[Stage::Animate] = host[Stage::Animate];
        for ((name, seconds), (stage, recorded)) in device.iter().zip(passes) {
            if name != recorded {
                return None;
            }
            times[*stage] += seconds;
        }
        Some(times)
    }

    /// Writes the bone palette of `pose`.
    fn upload_bones(&self, backend: &B, pose: &FramePose) -> Result<(), RuntimeError> {
        let mut palette: Vec<f32> = Vec::with_capacity(16 * self.layout.bones);
        for m in pose.bones.iter().flatten() {
            palette.extend(m.to_cols_array().iter().map(|x| *x as f32));
        }
        Ok(self.skinning.set_palette(
            backend,
            palette,
            pose.bones.iter().map(Vec::len),
            &self.layout.vertex_offsets,
        )?)
    }

    /// The last frame's culling counts over receiver vertices (one readback).
    pub fn pair_stats(&self, backend: &B) -> Result<PairStats, RuntimeError> {
        let mut pairs = PairStats::default();
        // One round trip for the three counters.
        let mut wanted = vec![&self.receivers.clamped];
        wanted.extend(self.spheres.as_ref().map(|s| &s.stats));
        wanted.extend(self.fields.as_ref().map(|f| &f.stats));
        let mut read = backend.read_buffers(&wanted)?.into_iter();
        let clamped = read.next().expect("read");
        let spheres = self.spheres.as_ref().and_then(|_| read.next());
        let fields = self.fields.as_ref().and_then(|_| read.next());
        let moves = clamped[..self.layout.vertices]
            .iter()
            .filter(|c| **c != 0)
            .map(|c| f32::from_bits(*c));
        let (count, sum, largest) = moves.fold((0u64, 0.0f64, 0.0f32), |(n, sum, top), m| {
            (n + 1, sum + m as f64, top.max(m))
        });
        pairs.clamped = count;
        pairs.clamped_largest_move = largest;
        pairs.clamped_mean_move = if count == 0 {
            0.0
        } else {
            (sum / count as f64) as f32
        };
        for (k, info) in self.receivers.vertex_info_host.iter().enumerate() {
            if info[1] & FLAG_RECEIVER == 0 {
                continue;
            }
            if let Some(s) = &spheres {
                pairs.accumulated += s[2 * k] as u64;
                pairs.culled += s[2 * k + 1] as u64;
            }
            if let Some(f) = &fields {
                pairs.fields_multiplied += f[2 * k] as u64;
                pairs.fields_culled += f[2 * k + 1] as u64;
            }
        }
        Ok(pairs)
    }

    /// Dispatches `stage`'s kernels, noting each that runs (some items) in `passes`.
    fn run(
        &self,
        backend: &B,
        stage: Stage,
        passes: &mut Vec<(Stage, &'static str)>,
    ) -> Result<(), RuntimeError> {
        for d in self.dispatches(stage)? {
            backend.dispatch(&d)?;
            if d.items() > 0 {
                passes.push((stage, d.kernel().name()));
            }
        }
        if stage == Stage::Skin {
            self.skinning.mark_posed();
        }
        Ok(())
    }

    /// The kernel dispatches of `stage` in a frame, in order (none for the host stage and
    /// the raster pass). `render` runs exactly these; benches replay them one by one.
    pub fn dispatches(&self, stage: Stage) -> Result<Vec<Dispatch<'_, B::Buffer>>, BackendError> {
        let v = self.layout.vertices as u32;
        let order = self.order as u32;
        let (skinning, receivers) = (&self.skinning, &self.receivers);
        Ok(match stage {
            Stage::Animate | Stage::Raster => Vec::new(),
            Stage::Skin => {
                let mut out = skinning.dispatches()?;
                if let Some(set) = &self.sphere_set {
                    out.extend(set.skin_dispatches(skinning, &self.layout)?);
                }
                out
            }
            Stage::Accumulate => match (&self.spheres, &self.sphere_set) {
                (Some(s), Some(set)) => vec![s.accumulate_dispatch(set, skinning, receivers, v)?],
                _ => Vec::new(),
            },
            Stage::Exp => match &self.spheres {
                Some(s) => vec![s.exp_dispatch(receivers, v)?],
                None => Vec::new(),
            },
            Stage::Fields => match &self.fields {
                Some(f) => f.dispatches(order, skinning, receivers, v)?,
                None => Vec::new(),
            },
            Stage::Sources => match &self.sources {
                Some(s) => vec![s.dispatch(order, skinning, receivers, v)?],
                None => Vec::new(),
            },
            Stage::Sun => match (&self.sun, &self.sphere_set) {
                (Some(s), Some(set)) => vec![s.dispatch(set, skinning, receivers, v)?],
                _ => Vec::new(),
            },
            Stage::Shade => vec![self.shade_dispatch(v)?],
        })
    }

    fn shade_dispatch(&self, vertices: u32) -> Result<Dispatch<'_, B::Buffer>, BackendError> {
        let r = &self.receivers;
        let mut named: Vec<(&str, &B::Buffer)> = vec![
            ("visibility", self.final_visibility()),
            ("normals", &self.skinning.normals),
            ("albedo", &r.albedo),
            ("light", &r.light),
            ("sun", &r.sun),
            ("out_radiance", &r.radiance),
            ("out_clamped", &r.clamped),
        ];
        if let Some(s) = &self.sources {
            named.extend([("vertex_light", &s.vertex_light), ("emission", &s.emission)]);
        }
        if let Some(t) = self.fields.as_ref().and_then(|f| f.transfer.as_ref()) {
            named.extend([
                ("vertex_info", &r.vertex_info),
                ("world_transfer", &t.world_transfer),
            ]);
        }
        if let Some(s) = &self.sun {
            named.push(("sun_visibility", &s.visibility));
        }
        Dispatch::new(
            Self::shade_kernel_for(
                self.order,
                self.plan.sources,
                self.plan.transfer,
                self.plan.sun,
                self.window,
            ),
            &named,
            vertices,
        )
    }

    /// The visibility shading reads: with the fields multiplied in when the field stage runs.
    fn final_visibility(&self) -> &B::Buffer {
        match &self.fields {
            Some(f) => &f.shadowed,
            None => &self.receivers.visibility,
        }
    }

    /// The raster pass of the last shaded frame, from the scene's camera, the environment
    /// behind the geometry.
    pub fn raster(&self, backend: &B, scene: &Scene) -> Result<Image, RuntimeError> {
        self.raster_with(backend, scene, &self.receivers.radiance)
    }

    /// The last shaded frame from `pass`'s camera (any camera, any size, any sample count;
    /// `pass.clear` is ignored): cleared to black, so each pixel's colour is premultiplied by
    /// its [`Image::coverage`] and the caller composites what it shows behind the scene as
    /// `color + (1 - coverage) * background` (a viewer's orbiting camera).
    pub fn raster_view(&self, backend: &B, pass: &RasterPass) -> Result<Image, RuntimeError> {
        let pass = RasterPass {
            clear: [0.0; 3],
            ..pass.clone()
        };
        Ok(backend.raster(
            &pass,
            &self.skinning.points,
            &self.receivers.radiance,
            &self.receivers.indices,
            self.layout.triangles as u32,
        )?)
    }

    fn raster_with(
        &self,
        backend: &B,
        scene: &Scene,
        colors: &B::Buffer,
    ) -> Result<Image, RuntimeError> {
        let mut image = backend.raster(
            &raster_pass(scene),
            &self.skinning.points,
            colors,
            &self.receivers.indices,
            self.layout.triangles as u32,
        )?;
        // The environment shows where triangles leave a pixel's samples uncovered (on the
        // host, so every backend composites the same background); the raster pass cleared
        // to black, so the colour is already weighted by its coverage.
        // In parallel: on one thread this was a twentieth of the default scene's raster pass.
        const CHUNK: usize = 1 << 13;
        image
            .color
            .par_chunks_mut(CHUNK)
            .zip(self.background.par_chunks(CHUNK))
            .zip(image.coverage.par_chunks(CHUNK))
            .for_each(|((pixels, sky), coverage)| {
                for ((pixel, sky), coverage) in pixels.iter_mut().zip(sky).zip(coverage) {
                    let behind = 1.0 - coverage;
                    if behind > 0.0 {
                        for k in 0..3 {
                            pixel[k] += behind * sky[k];
                        }
                    }
                }
            });
        Ok(image)
    }

    /// Bytes of every buffer the pipeline holds on the backend (fields and sources
    /// included): its device memory on a GPU.
    pub fn buffer_bytes(&self) -> usize {
        self.buffer_bytes
    }

    /// The device buffers a renderer binds to draw the last frame itself, without a
    /// readback: four f32 per vertex each (all objects, in object order; the offsets in
    /// [`Self::layout`]), world-space posed positions `(x, y, z, 0)`, unit normals
    /// `(x, y, z, 0)` and shaded linear radiance `(r, g, b, 0)`; and the triangles, three
    /// u32 vertex indices each. On the GPU backends, the frame's recorded work reaches the
    /// device queue at the next `Backend::sync` or readback.
    pub fn frame_buffers(&self) -> FrameBuffers<'_, B::Buffer> {
        FrameBuffers {
            positions: &self.skinning.points,
            normals: &self.skinning.normals,
            radiance: &self.receivers.radiance,
            indices: &self.receivers.indices,
        }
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
            positions: xyz(backend.read_buffer(&self.skinning.points)?),
            normals: xyz(backend.read_buffer(&self.skinning.normals)?),
            albedo: self
                .receivers
                .albedo_host
                .iter()
                .map(|a| [a[0], a[1], a[2]])
                .collect(),
            radiance: xyz(backend.read_buffer(&self.receivers.radiance)?),
        })
    }

    /// The last frame's visibility vectors (sphere and field blockers together), `order^2`
    /// per vertex.
    pub fn visibility(&self, backend: &B) -> Result<Vec<f32>, RuntimeError> {
        Ok(bytemuck::cast_slice(&backend.read_buffer(self.final_visibility())?).to_vec())
    }

    /// Which vertices receive shadows.
    pub fn receivers(&self) -> Vec<bool> {
        self.receivers
            .vertex_info_host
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
        backend.write_buffer(&self.receivers.colors, words(&padded))?;
        self.raster_with(backend, scene, &self.receivers.colors)
    }
}

/// What the scene's camera sees of its environment at each pixel center (row-major, row 0
/// at the top): the light's image itself, not its SH projection.
pub fn background(scene: &Scene) -> Vec<[f32; 3]> {
    let camera = &scene.camera;
    let inverse = camera.view_projection().inverse();
    let (w, h) = (camera.width, camera.height);
    let mut out = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let x = 2.0 * (i as f64 + 0.5) / w as f64 - 1.0;
            let y = 1.0 - 2.0 * (j as f64 + 0.5) / h as f64;
            let near = inverse.project_point3(glam::DVec3::new(x, y, 0.0));
            let far = inverse.project_point3(glam::DVec3::new(x, y, 1.0));
            let d = (far - near).normalize_or(glam::DVec3::Z);
            out.push(scene.light.image.sample(d.to_array()));
        }
    }
    out
}

/// The scene camera's raster pass (black background; the pipeline's own passes show the
/// environment behind the geometry instead, see [`background`]).
pub fn raster_pass(scene: &Scene) -> RasterPass {
    let m = scene.camera.view_projection().to_cols_array();
    RasterPass {
        width: scene.camera.width as u32,
        height: scene.camera.height as u32,
        view_projection: m.map(|x| x as f32),
        clear: [0.0; 3],
        samples: scene.camera.samples,
    }
}

/// A `transfer_file`: a `prt bake transfer` file of the object's mesh file at the runtime's
/// order, shadowed, one transfer vector per vertex.
fn read_transfer_file(
    object: &scene::Object,
    path: &std::path::Path,
    order: usize,
) -> Result<Vec<f64>, RuntimeError> {
    use field_bake::format::{BakeFile, Kind};
    let fail = |reason: String| {
        RuntimeError::Scene(format!(
            "object '{}': transfer_file {}: {reason}",
            object.name,
            path.display()
        ))
    };
    let file = BakeFile::read(path, Kind::Transfer, Some(order as u32))
        .map_err(|e| fail(e.to_string()))?;
    if Some(file.source_hash) != object.baked.mesh_fnv1a64 {
        return Err(fail(format!(
            "baked from another mesh (source hash {:016x}, the mesh file's is {:016x})",
            file.source_hash,
            object.baked.mesh_fnv1a64.unwrap_or(0)
        )));
    }
    let vertices = object.mesh.positions.len();
    if file.dims[0] as usize != vertices {
        return Err(fail(format!(
            "{} vertices, the mesh has {vertices}",
            file.dims[0]
        )));
    }
    let shadowed = file.section("shadowed").map(|s| s.to_f64());
    if shadowed.as_deref() != Some(&[1.0][..]) {
        return Err(fail(
            "unshadowed transfer (bake it without --unshadowed: the receiver shadows itself)"
                .into(),
        ));
    }
    let transfer = file
        .section("transfer")
        .ok_or_else(|| fail("no 'transfer' section".into()))?
        .to_f64();
    if transfer.len() != vertices * order * order || transfer.iter().any(|v| !v.is_finite()) {
        return Err(fail(
            "the transfer section is not one finite vector per vertex".into(),
        ));
    }
    Ok(transfer)
}
