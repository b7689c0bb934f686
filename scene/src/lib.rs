//! # scene: what the runtime renders
//!
//! A [`Scene`] is objects (rest meshes in object space with albedo, a keyframed rigid
//! [`animation::Track`], optionally a skeleton and clip), which of them receive
//! shadows and which block light as sphere sets, an environment light in SH, a camera, and
//! the frame range. Scenes come from a TOML file ([`format`](mod@format), documented there) or from
//! [`default_scene`], which needs no files; [`stiff`] turns sh-exp's stiff cases into
//! scenes.
//!
//! Everything here is f64 and host-side: the runtime turns a scene into f32 buffers and
//! poses it per frame on a backend; [`Object::posed`] and [`Object::posed_spheres`] are the
//! f64 posing the ray-traced reference and `prt export` use.
//!
//! Design decisions:
//! - Every object is skinned: a rigid object is one bone (its track), so the runtime has one
//!   skinning path. A rigged object's bones are its track times the clip's pose.
//! - Sphere sets are fitted to the rest mesh with sphere-fit at load time and bound to the
//!   bones with [`sphere_fit::bind`], so they deform with the character.
//! - The light is projected once at order [`sh_core::MAX_ORDER`]; a lower runtime order
//!   truncates it (projection onto a smaller basis is truncation).

pub mod animation;
pub mod builtin;
pub mod format;
pub mod method;
pub mod sphere_file;
pub mod stiff;

use glam::{DMat4, DQuat, DVec3, DVec4};
use sh_core::env::LatLongImage;
use sh_exp::methods::ExpMethod;
pub use sh_exp::overlap::Overlap;
use sphere_fit::{Binding, Mesh, Sphere};

use animation::{Clip, Skeleton, Track, TransformKey};

pub use format::{load, parse};
pub use method::Method;

/// A scene that could not be read or makes no sense; names the file and the key.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {key}: {reason}")]
pub struct SceneError {
    /// The scene file.
    pub file: String,
    /// The key, as `table.key` or `object[k] 'name'.key`.
    pub key: String,
    /// What is wrong.
    pub reason: String,
}

/// A perspective camera; `fov_deg` is the vertical field of view.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: DVec3,
    /// The point looked at.
    pub target: DVec3,
    /// Up direction.
    pub up: DVec3,
    /// Vertical field of view in degrees.
    pub fov_deg: f64,
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Near plane distance.
    pub near: f64,
    /// Far plane distance.
    pub far: f64,
    /// Samples per pixel of the raster pass: 4 (4x MSAA at the standard positions, the
    /// default) or 1 (one at the pixel center, aliased).
    pub samples: u32,
}

impl Camera {
    /// World to clip space with depth in `[0, 1]` (wgpu and Vulkan), NDC y up.
    pub fn view_projection(&self) -> DMat4 {
        // glam's right-handed look-at and [0, 1]-depth perspective, written out in f64.
        let f = (self.target - self.eye).normalize();
        let s = f.cross(self.up).normalize();
        let u = s.cross(f);
        let view = DMat4::from_cols(
            DVec4::new(s.x, u.x, -f.x, 0.0),
            DVec4::new(s.y, u.y, -f.y, 0.0),
            DVec4::new(s.z, u.z, -f.z, 0.0),
            DVec4::new(-self.eye.dot(s), -self.eye.dot(u), self.eye.dot(f), 1.0),
        );
        let h = 1.0 / (0.5 * self.fov_deg.to_radians()).tan();
        let w = h * self.height as f64 / self.width as f64;
        let r = self.far / (self.near - self.far);
        let projection = DMat4::from_cols(
            DVec4::new(w, 0.0, 0.0, 0.0),
            DVec4::new(0.0, h, 0.0, 0.0),
            DVec4::new(0.0, 0.0, r, -1.0),
            DVec4::new(0.0, 0.0, r * self.near, 0.0),
        );
        projection * view
    }
}

/// The distant environment light.
#[derive(Clone, Debug)]
pub struct Light {
    /// Where it came from (`builtin sky` or the file).
    pub source: String,
    /// The lat-long image it was projected from (z up, row 0 at the zenith, see sh-core's
    /// `env` module), already scaled by the intensity and rotated.
    pub image: LatLongImage,
    /// RGB SH coefficients at order [`sh_core::MAX_ORDER`], unwindowed: of the image, or of
    /// what is left of it once the sun is separated.
    pub coeffs: Vec<[f64; 3]>,
    /// The sun separated from the image (`[light] sun = "separate"`): shaded as a
    /// directional light with the visibility in its direction, not projected onto SH.
    pub sun: Option<sh_core::env::Sun>,
    /// The radiance the sun took from the image (zero elsewhere), for the reference.
    sun_image: Option<LatLongImage>,
    /// The ringing window applied at each order, if any.
    pub window: Option<LightWindow>,
    /// Per order `0..=MAX_ORDER`, the coefficients the runtime shades with (windowed).
    by_order: Vec<Vec<[f64; 3]>>,
}

/// A ringing window on the light's SH coefficients (`[light] window`): band `l` of the
/// coefficients at order `n` is scaled by `window.factor(l, width.unwrap_or(n))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightWindow {
    /// The window function.
    pub window: sh_core::window::Window,
    /// Its width in bands (bands at or beyond it are zeroed); `None`: the order in use.
    pub width: Option<f64>,
}

impl Light {
    /// From a lat-long image: `intensity` times the image, rotated by `rotate_deg` about `z`.
    pub fn from_image(
        source: String,
        image: &LatLongImage,
        intensity: f64,
        rotate_deg: f64,
    ) -> Self {
        let (w, h) = (image.width, image.height);
        let shift = rotate_deg / 360.0 * w as f64;
        // Turning the light by +phi moves the pixel at phi to phi + rotate: sample back.
        let turned = LatLongImage {
            width: w,
            height: h,
            pixels: (0..w * h)
                .map(|k| {
                    let (i, j) = (k % w, k / w);
                    let source_i = ((i as f64 - shift).round() as i64).rem_euclid(w as i64);
                    image.pixels[j * w + source_i as usize].map(|v| v * intensity as f32)
                })
                .collect(),
        };
        let coeffs = turned.project(sh_core::MAX_ORDER);
        let mut light = Self {
            source,
            image: turned,
            coeffs,
            sun: None,
            sun_image: None,
            window: None,
            by_order: Vec::new(),
        };
        light.set_window(None);
        light
    }

    /// With `Some(threshold)`, separates the image's sun
    /// ([`sh_core::env::LatLongImage::separate_sun`] at `threshold` times the mean luminance)
    /// and projects the rest; with `None`, projects the whole image (no sun). The window, if
    /// any, is applied again. Returns whether the light has a sun now (`false` for
    /// `Some(threshold)` means no texel exceeds it: the whole image is projected). The image
    /// is kept whole: it is the reference's full light and the background.
    pub fn set_sun(&mut self, threshold: Option<f64>) -> bool {
        match threshold.and_then(|t| self.image.separate_sun(t)) {
            Some((sun, rest)) => {
                self.sun = Some(sun);
                self.coeffs = rest.project(sh_core::MAX_ORDER);
                let mut taken = rest;
                for (t, whole) in taken.pixels.iter_mut().zip(&self.image.pixels) {
                    *t = [0, 1, 2].map(|c| whole[c] - t[c]);
                }
                self.sun_image = Some(taken);
            }
            None if self.sun.is_some() => {
                self.sun = None;
                self.sun_image = None;
                self.coeffs = self.image.project(sh_core::MAX_ORDER);
            }
            None => {}
        }
        self.set_window(self.window);
        self.sun.is_some()
    }

    /// The radiance the separated sun took from the image (the image minus what was
    /// projected; zero outside the sun's region), when there is a sun: what the reference
    /// traces for it.
    pub fn sun_image(&self) -> Option<&LatLongImage> {
        self.sun_image.as_ref()
    }

    /// Applies `window` (or none) to the coefficients of every order, once.
    pub fn set_window(&mut self, window: Option<LightWindow>) {
        self.window = window;
        self.by_order = (0..=sh_core::MAX_ORDER)
            .map(|order| {
                let mut c = self.coeffs[..order * order].to_vec();
                if let Some(w) = window {
                    let factors = w
                        .window
                        .band_factors(order, w.width.unwrap_or(order as f64));
                    for (k, rgb) in c.iter_mut().enumerate() {
                        let band = (k as f64).sqrt() as usize;
                        *rgb = rgb.map(|v| v * factors[band]);
                    }
                }
                c
            })
            .collect();
    }

    /// The first `order^2` coefficients, windowed if the light has a window.
    pub fn coeffs(&self, order: usize) -> &[[f64; 3]] {
        &self.by_order[order]
    }
}

/// How an object blocks light in the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlockerKind {
    /// It blocks nothing.
    None,
    /// Its sphere set (SHEXP).
    Spheres,
    /// Its occlusion field (PSF); rigid objects only.
    Field,
}

/// A sphere set that blocks light, bound to the object's bones.
#[derive(Clone, Debug)]
pub struct SphereBlocker {
    /// Rest pose, object space.
    pub spheres: Vec<Sphere>,
    /// Per sphere, its bones and weights.
    pub bindings: Vec<Binding>,
}

/// What poses a rigged object's bones.
#[derive(Clone, Debug)]
pub enum Animator {
    /// A built-in skeleton (bones rotating about their heads) and its clip.
    Skeleton {
        /// The bones.
        skeleton: Skeleton,
        /// The animation clip.
        clip: Clip,
    },
    /// A glTF asset's node tree and one of its clips.
    Gltf(GltfRig),
}

/// A glTF character's animation as the scene plays it.
#[derive(Clone, Debug)]
pub struct GltfRig {
    /// The imported file (shared: the mesh and bones are also the object's).
    pub asset: std::sync::Arc<gltf_import::Asset>,
    /// The clip played (`None`: the rest pose).
    pub clip: Option<usize>,
    /// Past the clip's end: loop or hold.
    pub wrap: gltf_import::Wrap,
    /// Clip seconds per scene second.
    pub speed: f64,
    /// Clip seconds at scene time 0 (so copies of one character need not walk in step).
    pub offset: f64,
    /// The import's rest transform (`mesh_scale`, `mesh_turn_deg`), applied to the rest
    /// mesh, so bones are conjugated by it.
    pub rest_transform: DMat4,
}

impl GltfRig {
    /// Rest-to-posed bone matrices (object space) at scene time `t`.
    pub fn pose(&self, t: f64) -> Vec<DMat4> {
        let (m, inverse) = (self.rest_transform, self.rest_transform.inverse());
        let clip_time = self.clip.map_or(0.0, |c| {
            self.asset.clips[c].time(self.offset + t * self.speed, self.wrap)
        });
        self.asset
            .bone_matrices(self.clip, clip_time)
            .into_iter()
            .map(|b| m * b * inverse)
            .collect()
    }
}

/// A rigged object's bones and per-vertex weights.
#[derive(Clone, Debug)]
pub struct Rig {
    /// What poses the bones.
    pub animator: Animator,
    /// Per vertex `(bone, weight)`, weights summing to one.
    pub weights: Vec<Vec<(u32, f64)>>,
}

impl Rig {
    /// Bones.
    pub fn bone_count(&self) -> usize {
        match &self.animator {
            Animator::Skeleton { skeleton, .. } => skeleton.bones.len(),
            Animator::Gltf(g) => g.asset.bones.len(),
        }
    }

    /// Rest-to-posed bone matrices in object space at time `t`.
    pub fn pose(&self, t: f64) -> Vec<DMat4> {
        match &self.animator {
            Animator::Skeleton { skeleton, clip } => skeleton.pose(clip, t),
            Animator::Gltf(g) => g.pose(t),
        }
    }
}

/// Diffuse albedo: one per object, or one per vertex (a glTF material's texture).
#[derive(Clone, Debug, PartialEq)]
pub enum Albedo {
    /// Every vertex alike.
    Uniform([f64; 3]),
    /// Per vertex.
    PerVertex(Vec<[f64; 3]>),
}

impl Albedo {
    /// The albedo of vertex `v`.
    pub fn at(&self, v: usize) -> [f64; 3] {
        match self {
            Albedo::Uniform(a) => *a,
            Albedo::PerVertex(list) => list[v],
        }
    }
}

/// One object of the scene.
#[derive(Clone, Debug)]
pub struct Object {
    /// The object's name (unique in the scene).
    pub name: String,
    /// Rest pose, object space, validated.
    pub mesh: Mesh,
    /// Area-weighted rest normals.
    pub normals: Vec<DVec3>,
    /// Diffuse albedo per channel.
    pub albedo: Albedo,
    /// Shaded with shadows (false: unshadowed diffuse).
    pub receiver: bool,
    /// A local light's RGB radiance (its mesh is the light's shape; it blocks nothing).
    pub emission: Option<[f64; 3]>,
    /// Whether its own spheres shadow it (a deforming receiver's self-shadowing).
    pub self_shadow: bool,
    /// How the object blocks light now (see [`Scene::use_psf`], [`Scene::use_spheres`]).
    pub kind: BlockerKind,
    /// The fitted sphere set of every blocker (the SHEXP representation).
    pub blocker: Option<SphereBlocker>,
    /// For rigid blockers, how to bake the object occlusion field (the PSF
    /// representation); for local lights, their source radiance field. The runtime bakes
    /// it at its order when it sets up.
    pub field: Option<field_bake::oof::OofParams>,
    /// Object-to-world transform over time.
    pub track: Track,
    /// Skeleton, clip and weights of a skinned object.
    pub rig: Option<Rig>,
    /// `prt bake` files to use instead of baking at set-up.
    pub baked: BakedFiles,
}

/// `prt bake` files an object brings (`transfer_file`, `field_file`), checked by the runtime
/// at set-up for kind, order and source: their `source_hash` must be the FNV-1a 64 of the
/// object's mesh file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BakedFiles {
    /// The baked shadowed transfer of a rigid self-shadowing receiver.
    pub transfer: Option<std::path::PathBuf>,
    /// The occlusion field of a rigid blocker, or the source radiance field of a light.
    pub field: Option<std::path::PathBuf>,
    /// FNV-1a 64 of the mesh file (when a file is given).
    pub mesh_fnv1a64: Option<u64>,
}

impl Object {
    /// Whether the object blocks light (sphere set or occlusion field).
    pub fn blocks(&self) -> bool {
        self.kind != BlockerKind::None
    }

    /// Bones (one for a rigid object).
    pub fn bone_count(&self) -> usize {
        self.rig.as_ref().map_or(1, Rig::bone_count)
    }

    /// Rest-to-world bone matrices at time `t`.
    pub fn bones_at(&self, t: f64) -> Vec<DMat4> {
        let placement = self.track.at(t);
        match &self.rig {
            None => vec![placement],
            Some(rig) => rig.pose(t).into_iter().map(|m| placement * m).collect(),
        }
    }

    /// Per vertex `(bone, weight)` lists (all bone 0 for a rigid object).
    pub fn vertex_influences(&self) -> Vec<Vec<(u32, f64)>> {
        match &self.rig {
            None => vec![vec![(0, 1.0)]; self.mesh.positions.len()],
            Some(rig) => rig.weights.clone(),
        }
    }

    /// World-space positions and normals at time `t` (f64 linear-blend skinning).
    pub fn posed(&self, t: f64) -> (Vec<DVec3>, Vec<DVec3>) {
        let bones = self.bones_at(t);
        let influences = self.vertex_influences();
        let positions = self
            .mesh
            .positions
            .iter()
            .zip(&influences)
            .map(|(p, w)| animation::skin_point(&bones, w, *p))
            .collect();
        let normals = self
            .normals
            .iter()
            .zip(&influences)
            .map(|(n, w)| animation::skin_normal(&bones, w, *n))
            .collect();
        (positions, normals)
    }

    /// The posed mesh at time `t`.
    pub fn posed_mesh(&self, t: f64) -> Mesh {
        Mesh {
            positions: self.posed(t).0,
            triangles: self.mesh.triangles.clone(),
        }
    }

    /// World-space blocker spheres at time `t` (none if the object blocks nothing).
    pub fn posed_spheres(&self, t: f64) -> Vec<Sphere> {
        match &self.blocker {
            None => Vec::new(),
            Some(b) => sphere_fit::pose(&b.spheres, &b.bindings, &self.bones_at(t)),
        }
    }
}

/// Per-pair culling of sphere blockers at receiver points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Culling {
    /// Spheres (and sphere-tree clusters) subtending less than this half-angle are skipped.
    pub min_angle_deg: f64,
    /// A receiver's own sphere is skipped when the point lies within `(1 + self_margin) r`
    /// of its center: that sphere stands for the surface the point lies on, which the cosine
    /// term already accounts for.
    pub self_margin: f64,
    /// Spheres per cluster of the sphere-tree cut (clusters are culled as a whole).
    pub cluster_size: usize,
    /// A cluster whose bound subtends less than this half-angle (and is not culled) stands
    /// for its proxy sphere, one pair in place of the cluster's (0: never). A far cluster's
    /// spheres overlap in a receiver's sky into a blot that SH of a low order cannot tell
    /// from a disc of the same area, and the disc has the area of the union's shadow where
    /// the spheres' logs count their caps' overlaps that are not near enough to merge twice.
    /// The default, 20 degrees, is where the error against the ray-traced reference was
    /// lowest on the default scene (HYB order 4, RMSE under the full light over the mean
    /// radiance at 0 / 10 / 15 / 20 / 30 degrees: frame 0 9.23 / 8.83 / 8.64 / 8.48 / 8.55%,
    /// frame 30 9.21 / 8.86 / 8.68 / 8.43 / 8.78%); on the crowd 20 degrees takes the RMSE
    /// from 9.98e-2 to 7.76e-2 and the pairs accumulated from 54.3 M to 14.2 M.
    pub lod_angle_deg: f64,
    /// Spheres (and clusters) wholly below the receiver's tangent plane are skipped: exact
    /// for shading, which only sees the upper hemisphere. `false` (with `min_angle_deg = 0`)
    /// accumulates every pair, the baseline of the culling study in `prt bench`.
    pub horizon: bool,
    /// How caps that overlap at a receiver are treated before their logs add up.
    pub overlap: Overlap,
    /// Caps a receiver's overlap list holds (`1..=MERGE_SLOTS`, default
    /// [`sh_exp::overlap::MERGE_SLOTS`]); caps past them add their logs unmerged. Fewer slots
    /// make a receiver that sees hundreds of spheres cheaper and let crowded skies ring more:
    /// the measured trade is in `MERGE_SLOTS`'s doc.
    pub list_slots: usize,
}

impl Culling {
    /// Whether `slots` may be asked for as `list_slots` beside `overlap`: why not, else
    /// (the scene file's key and the command line's flag say the same).
    pub fn check_list_slots(slots: usize, overlap: Overlap) -> Result<(), String> {
        let most = sh_exp::overlap::MERGE_SLOTS;
        if !(1..=most).contains(&slots) {
            return Err(format!("{slots}: not in 1..={most}"));
        }
        if overlap == Overlap::Sum {
            return Err(format!(
                "{slots}: applies to overlap merge or contained, not sum"
            ));
        }
        Ok(())
    }
}

impl Default for Culling {
    fn default() -> Self {
        Self {
            min_angle_deg: 1.0,
            self_margin: 0.1,
            cluster_size: 8,
            lod_angle_deg: 20.0,
            horizon: true,
            overlap: Overlap::DEFAULT,
            list_slots: sh_exp::overlap::MERGE_SLOTS,
        }
    }
}

/// How the shade stage turns visibility into radiance (`[shading]`); by default the window
/// [`WindowChoice::Auto`] picks, and the separated sun's shadows from the blockers' spheres.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Shading {
    /// The ringing window on each vertex's visibility before it weights the light and
    /// local lights (the separated sun excepted, which reads the visibility unwindowed);
    /// [`Scene::visibility_window`] resolves it.
    pub visibility_window: WindowChoice,
    /// How the separated sun's visibility is found.
    pub sun_shadows: SunShadows,
}

/// How a separated sun's visibility is found at each vertex (`[shading] sun_shadows`).
///
/// A sun a few degrees wide casts shadows far sharper than an order-4..6 visibility can
/// hold: a small blocker's dent in the SH visibility toward the sun is about its solid angle
/// times `n^2 / 4 pi`, so read from SH the sun's shadows are faint smudges. Measured on the
/// default scene, frame 0, HYB order 4 (`prt render --frame 0 --reference [--sun-shadows
/// sh]`, 1024 rays, full-light RMSE): under the built-in sky (its sun 4 degrees in mean
/// spread) 5.102e-2 by the spheres against 7.941e-2 by SH, and under the first default sky's
/// broad sun (11.6 degrees) 4.113e-2 against 4.638e-2 (the spheres' coverages then
/// multiplied, not united).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SunShadows {
    /// The fraction of the sun's disc that every blocker's fitted spheres (field blockers'
    /// too) leave uncovered, per vertex (the runtime's `sun_visibility` kernel): one
    /// sphere's exactly, overlapping ones' as their union (estimated on 32 points of the
    /// disc), so denser sphere sets do not shade darker.
    #[default]
    Spheres,
    /// The vertex's SH visibility evaluated toward the sun, clamped to `[0, 1]`.
    Sh,
}

impl SunShadows {
    /// Every choice with its name in scene files and on the command line.
    pub const NAMED: [(&'static str, SunShadows); 2] =
        [("spheres", SunShadows::Spheres), ("sh", SunShadows::Sh)];

    /// The choice named `name`, or why there is none (the names it could be).
    pub fn parse(name: &str) -> Result<Self, String> {
        Self::NAMED
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, s)| *s)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::NAMED.iter().map(|(n, _)| *n).collect();
                format!("{name:?} is not one of {}", names.join(", "))
            })
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        Self::NAMED
            .iter()
            .find(|(_, s)| *s == self)
            .expect("every choice is named")
            .0
    }
}

/// A ringing window on the visibility: band `l` of a vertex's order-`n` visibility scaled by
/// `window.factor(l, n + margin)` (band 0 keeps its value, so an unblocked vertex is
/// unchanged) before it weights the light and local lights. It trades the sharpness of
/// compact shadows read from the windowed SH for fewer clamped vertices: worth it where the
/// sun is separated ([`AUTO_VISIBILITY_WINDOW`], on by [`WindowChoice::Auto`]), not where the
/// sun's shadows come from the windowed SH.
///
/// Why it exists: the shaded radiance `L . (V * H)` of an order-`n` visibility can exceed the
/// unshadowed `L . H` where a blocker's cap lies low in a receiver's sky, even with the exact
/// projection of the true visibility (no exp at all): the projection of `L H` back to order
/// `n` is negative there, so blocking that part adds light. A numpy prototype (8 spheres over
/// a plane under the default sky with its sun in the SH, 300 random receivers, the exact cap
/// projections) found 11% of the receivers above `1.01 L . H` at order 4 (by 1.8% at most),
/// 1.7% at order 3, 0.7% at 6; a Hanning window of width `n + 2` on the visibility left none.
///
/// What it gains (`prt render --frame 0 --reference --order O --visibility-window hanning`
/// against `none`, HYB, 1024 rays; full-light RMSE): the default scene's clamped vertices at
/// orders 2..6 9 / 41 / 77 / 51 / 24 -> 3 / 14 / 15 / 15 / 10 of 6515, its RMSE 5.618 / 5.179
/// / 5.102 / 5.053 / 5.059e-2 -> 5.624 / 5.171 / 5.095 / 5.043 / 5.038e-2 (under the earlier
/// sky's 11.6-degree sun, with its shadows read from SH: 66 / 54 / 79 / 55 / 25 -> 38 / 20 /
/// 11 / 14 / 9, RMSE 6.739 / 5.298 / 4.638 / 4.193 / 3.995e-2 -> 6.751 / 5.309 / 4.640 /
/// 4.174 / 3.962e-2); the 1M-receiver
/// plane at order 4 166,873 -> 0 clamped, RMSE 5.677 -> 5.790e-2 (256 rays); the robot with
/// its sun separated 297 -> 49 clamped, 7.535 -> 7.578e-2; the crowd likewise 3253 -> 1053,
/// 7.890 -> 7.784e-2. What it costs, on the conformance suite's compact shadows (relative
/// RMSE against the ray-traced reference under the projected light): one sphere over a
/// plane at order 4 (OL) 0.0157 with no window, 0.0355 / 0.0287 / 0.0244 / 0.0218 / 0.0189 /
/// 0.0176 at margins 1 / 2 / 3 / 4 / 6 / 8; a tile under a local light at order 6 0.0356
/// against 0.0588 / 0.0539 / 0.0502 / 0.0475 / 0.0438 / 0.0416. The clamped vertices it saves
/// are mostly small moves (the prototype's largest 1.8%), while a blurred shadow is seen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VisibilityWindow {
    /// The window function.
    pub window: sh_core::window::Window,
    /// Bands past the order: the window's width is `order + margin` (bands at or beyond it
    /// zeroed), in `[0.5, 16]`.
    pub margin: f64,
}

impl VisibilityWindow {
    /// The factor of each band `0..order` at `order`.
    pub fn band_factors(&self, order: usize) -> Vec<f64> {
        self.window.band_factors(order, order as f64 + self.margin)
    }

    /// Why `margin` is out of range, if it is.
    fn check_margin(margin: f64) -> Result<(), String> {
        if margin.is_finite() && (0.5..=16.0).contains(&margin) {
            Ok(())
        } else {
            Err(format!("{margin} is not in [0.5, 16] bands"))
        }
    }

    /// The window a scene file's `[shading]` or the command line asks for, over `current`
    /// (the scene's; [`WindowChoice::Auto`] in a scene file): `name` a window, `none`,
    /// `auto`, or absent (keep `current`, with `margin` if given); `margin` absent keeps
    /// `current`'s, else [`format::DEFAULT_VISIBILITY_WINDOW_MARGIN`]. An error names the
    /// argument at fault.
    pub fn choose(
        name: Option<&str>,
        margin: Option<f64>,
        current: WindowChoice,
    ) -> Result<WindowChoice, (WindowArgument, String)> {
        if let Some(margin) = margin {
            Self::check_margin(margin).map_err(|e| (WindowArgument::Margin, e))?;
        }
        let needs_window = |current: &str| {
            (
                WindowArgument::Margin,
                format!(
                    "needs a window: the scene's visibility window is {current} (name one: \
                     hanning, lanczos or cosine)"
                ),
            )
        };
        match (name, margin) {
            (None, None) => Ok(current),
            (None, Some(margin)) => match current {
                WindowChoice::Fixed(Some(w)) => {
                    Ok(WindowChoice::Fixed(Some(VisibilityWindow { margin, ..w })))
                }
                WindowChoice::Fixed(None) => Err(needs_window("none")),
                WindowChoice::Auto => Err(needs_window("auto")),
            },
            (Some("none"), None) => Ok(WindowChoice::Fixed(None)),
            (Some("auto"), None) => Ok(WindowChoice::Auto),
            (Some(choice @ ("none" | "auto")), Some(_)) => Err((
                WindowArgument::Margin,
                format!("applies to a named window, not {choice}"),
            )),
            (Some(name), margin) => Ok(WindowChoice::Fixed(Some(VisibilityWindow {
                window: name.parse().map_err(|_| {
                    (
                        WindowArgument::Window,
                        format!("unknown window '{name}' (auto, none, hanning, lanczos, cosine)"),
                    )
                })?,
                margin: margin.unwrap_or(match current {
                    WindowChoice::Fixed(Some(w)) => w.margin,
                    _ => format::DEFAULT_VISIBILITY_WINDOW_MARGIN,
                }),
            }))),
        }
    }
}

/// Which argument of [`VisibilityWindow::choose`] an error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WindowArgument {
    /// The window's name.
    Window,
    /// Its margin.
    Margin,
}

/// Which visibility window a scene asks for (`[shading] visibility_window`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum WindowChoice {
    /// [`AUTO_VISIBILITY_WINDOW`] where the light's sun is separated, none where it is not.
    #[default]
    Auto,
    /// This window, or none.
    Fixed(Option<VisibilityWindow>),
}

/// The window [`WindowChoice::Auto`] takes under a separated sun: Hanning of width `order +
/// 1`. Then the sun's shadows do not come from the windowed SH (they are traced past the
/// spheres, or read from the unwindowed visibility), so the window touches only the sky
/// left after the sun and the local lights, and removes most of the ringing that the
/// shading clamps at little cost in error. Measured (`prt render --frame 0 --reference
/// --order O --visibility-window hanning --visibility-window-margin M`, full-light RMSE,
/// clamped vertices): the default scene at orders 2..6 unwindowed 5.618 / 5.179 / 5.102 /
/// 5.053 / 5.059e-2, 9 / 41 / 77 / 51 / 24 of 6515 clamped; margin 1: 5.630 / 5.171 / 5.097
/// / 5.045 / 5.038e-2, 0 / 5 / 5 / 7 / 4 (margin 0.5: 0 / 4 / 4 / 3 / 2 at 5.637 / 5.172 /
/// 5.100 / 5.047 / 5.039e-2; margin 2: 3 / 14 / 15 / 15 / 10 at 5.624 / 5.171 / 5.095 /
/// 5.043 / 5.038e-2); the robot (`--scene assets/scenes/robot.toml`, 256 rays) unwindowed
/// 8.587 / 8.443 / 8.476 / 8.509 / 8.490e-2, 167 / 104 / 141 / 148 / 55 of 12,321 clamped,
/// margin 1: 8.636 / 8.456 / 8.466 / 8.478 / 8.456e-2, 60 / 2 / 11 / 4 / 0. Tried and not
/// kept: the window on the sky alone, local lights weighted by the unwindowed visibility
/// (so that a lamp's compact shadows stay sharp): on the default scene 3 / 35 / 76 / 46 / 20
/// clamped at 5.637 / 5.185 / 5.118 / 5.075 / 5.076e-2, worse than either, so the lamp's term
/// is where most of the remaining ringing was. With the sun in the SH, a window blurs the
/// sun's compact shadows (see [`VisibilityWindow`]), so `Auto` leaves it off there.
pub const AUTO_VISIBILITY_WINDOW: VisibilityWindow = VisibilityWindow {
    window: sh_core::window::Window::Hanning,
    margin: 1.0,
};

impl Scene {
    /// The visibility window in force: the scene's choice, [`WindowChoice::Auto`] resolved
    /// by whether the light's sun is separated.
    pub fn visibility_window(&self) -> Option<VisibilityWindow> {
        match self.shading.visibility_window {
            WindowChoice::Fixed(window) => window,
            WindowChoice::Auto => self.light.sun.is_some().then_some(AUTO_VISIBILITY_WINDOW),
        }
    }

    /// The visibility window's factor of each band `0..order` (all 1 without a window).
    pub fn visibility_factors(&self, order: usize) -> Vec<f64> {
        match self.visibility_window() {
            Some(w) => w.band_factors(order),
            None => vec![1.0; order],
        }
    }
}

/// A scene ready for the runtime.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The file it came from, or `<default scene>`.
    pub source: String,
    /// SH order.
    pub order: usize,
    /// The exp method of sphere blockers.
    pub method: ExpMethod,
    /// Frames rendered by default.
    pub frames: usize,
    /// Frames per second (frame k is at time k / fps).
    pub fps: f64,
    /// Exposure of the tone mapping.
    pub exposure: f64,
    /// The camera.
    pub camera: Camera,
    /// The environment light.
    pub light: Light,
    /// Culling of vertex-sphere pairs.
    pub culling: Culling,
    /// How visibility turns into radiance.
    pub shading: Shading,
    /// Every object.
    pub objects: Vec<Object>,
    /// What loading changed or left out (glTF imports), for the user to read.
    pub notes: Vec<String>,
}

impl Scene {
    /// The time of frame `k` in seconds.
    pub fn time(&self, frame: usize) -> f64 {
        frame as f64 / self.fps
    }

    /// PSF for every rigid blocker (its occlusion field); deforming blockers keep spheres.
    pub fn use_psf(&mut self) {
        for o in &mut self.objects {
            if o.kind != BlockerKind::None && o.field.is_some() {
                o.kind = BlockerKind::Field;
            }
        }
    }

    /// SHEXP for every blocker (rigid ones by their fitted spheres).
    pub fn use_spheres(&mut self) {
        for o in &mut self.objects {
            if o.kind != BlockerKind::None {
                o.kind = BlockerKind::Spheres;
            }
        }
    }

    /// Every blocker by `method`: PSF ([`Self::use_psf`]) or SHEXP by its exp method for
    /// every blocker ([`Self::use_spheres`]).
    pub fn use_method(&mut self, method: Method) {
        match method {
            Method::Psf => self.use_psf(),
            Method::Shexp(exp) => {
                self.method = exp;
                self.use_spheres();
            }
        }
    }
}

/// The embedded default scene (what `prt render` shows with no `--scene`): a 6 m ground grid
/// (64 x 64 cells), the humanoid walking a circle of radius 0.7 m (72 frames at 24 fps, three
/// walk cycles, one lap) as a skinned receiver with 32 fitted spheres and self-shadowing, a
/// sliding crate and a tumbling ring as rigid blockers with occlusion fields, and a warm
/// local light circling at knee height, under the built-in sky, at order 4 with HYB.
pub fn default_scene() -> Scene {
    format::parse(
        DEFAULT_SCENE_TOML,
        "<default scene>",
        std::path::Path::new("."),
    )
    .expect("the embedded default scene is valid")
}

/// The default scene in the scene format (also a worked example of it).
pub const DEFAULT_SCENE_TOML: &str = include_str!("default_scene.toml");

/// Keys of a walk around a circle: one turn of `radius` about `center` over `duration`
/// seconds, counter-clockwise from the angle `phase` (radians from `+x`), facing the
/// direction of travel (the humanoid faces `+y`).
pub fn circle_walk(radius: f64, center: [f64; 2], phase: f64, duration: f64, keys: usize) -> Track {
    Track {
        keys: (0..=keys)
            .map(|k| {
                let s = k as f64 / keys as f64;
                let angle = phase + std::f64::consts::TAU * s;
                TransformKey {
                    time: duration * s,
                    translate: DVec3::new(
                        center[0] + radius * angle.cos(),
                        center[1] + radius * angle.sin(),
                        0.0,
                    ),
                    // Tangent of a counter-clockwise circle is angle + 90 degrees; +y is at 90.
                    rotate: DQuat::from_rotation_z(angle),
                    scale: 1.0,
                }
            })
            .collect(),
    }
}
