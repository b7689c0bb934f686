//! The kernels of the pipelines: their names, parameters and bindings. Every backend
//! implements each kernel with these semantics; `backend-cpu` is the reference.
//!
//! Per-vertex and per-sphere records are four words so a GPU can read them as `vec4`.
//! SH vectors are `order^2` consecutive f32 per item.
//!
//! | kernel | items | bindings (words per item) |
//! | --- | --- | --- |
//! | `skin_vertices` | vertices | rest points (4), rest normals (4), influences (8), bones (16 per bone), out points (4), out normals (4) |
//! | `skin_spheres` | spheres | rest spheres (4), influences (8), bones (16 per bone), out spheres (4) |
//! | `bound_clusters` | clusters | spheres (4), clusters (4), out bounds (4) |
//! | `accumulate_log` | vertices | points (4), normals (4), vertex info (2), spheres (4), clusters (4), bounds (4), out log (n²), out stats (2) |
//! | `exp` | vertices | log (n²), out visibility (n²) |
//! | `multiply_fields` | vertices | points (4), normals (4), vertex info (2), visibility (n²), field blockers (32 per blocker), fields (all OCVs), rotations (packed bands per blocker), out visibility (n²), out stats (2) |
//! | `gather_sources` | vertices | points (4), normals (4), vertex info (2), source records (32 per source), source fields, rotations, out vertex light (3 n²) |
//! | `turn_transfer` | vertices | transfer (n²), transfer rotation (1), rotations (packed bands), out world transfer (n²) |
//! | `shade` | vertices | visibility (n²), normals (4), albedo (4), light (3 n² in all), [vertex light (3 n²), emission (4),] [vertex info (2), world transfer (n²),] out radiance (4) |
//!
//! - *influences*: four bone indices (u32) then four weights (f32); unused slots weigh 0.
//! - *bones*: rest-to-world matrices, column-major.
//! - `skin_vertices`: LBS of the point; the normal by the blended linear part, normalised.
//!   `skin_spheres`: LBS of the center; radius times the weighted mean column length.
//! - *clusters*: first sphere, sphere count, object index (u32), unused. *bounds*: center
//!   (the mean of the cluster's centers) and radius `max |c_i - center| + r_i`.
//! - *vertex info*: object index (u32) and flags (bit 0 receiver, bit 1 self-shadowed).
//! - `accumulate_log` per vertex `p` with normal `n` (non-receivers get a zero log):
//!   for every cluster, then each of its spheres `(c, r)` at distance `d = |c - p|`, the
//!   pair is culled when `r < d sin(min_angle)` (too small), when `(c - p).n < -r` (below
//!   the horizon; only with `horizon` set), or when the sphere is the receiver's own and `d < (1 + self_margin) r`
//!   (own spheres of an object without self-shadowing are always culled). A cluster culled
//!   by its bound culls its spheres. Otherwise a point inside (`d < r`) adds the log of total
//!   occlusion to the DC term, and a point outside adds sh-exp's sphere log table at
//!   `asin(r/d)` rotated to `(c - p)/d`. Stats: pairs accumulated, pairs culled.
//! - `exp`: sh-exp's `exp` by the method (DC isolated; OL, HYB, PS; `accurate` only on the
//!   CPU backend, which says so).
//! - `multiply_fields` (PSF): per receiver vertex, the visibility times every field blocker's
//!   occlusion vector, looked up at the vertex in the blocker's frame (field-bake's
//!   `shell_lookup`), turned to the world by the blocker's SH rotation and multiplied in (SH
//!   product). A blocker is skipped for its own vertices, beyond its outermost shell, and
//!   when its bounding sphere lies below the horizon. Non-receivers copy their visibility.
//!   Stats: blockers multiplied in, blockers culled (own objects not counted).
//!   A *field blocker* record: world-to-object affine rows (12 f32), world bound center and
//!   radius (4), field center in the object frame and first shell radius (4), last shell
//!   radius, world scale (f32), shells, face, OCV offset, rotation offset, object (u32), the
//!   light's RGB radiance for sources (3 f32), 2 unused words.
//! - `gather_sources` (SRF): per vertex (emitters excepted), the sum over local lights of
//!   their RGB radiance times their source radiance field, looked up and turned like an
//!   occlusion field; skipped for the light's own vertices and when the light's bound lies
//!   below the horizon. Beyond the outermost shell the outermost value is scaled by
//!   `(r_last / r)^2` (a distant light's solid angle). Out: R, G, B vectors per vertex.
//! - `turn_transfer`: a vertex whose *transfer rotation* is an offset into *rotations* (not
//!   `u32::MAX`) gets its baked transfer (object frame) turned to the world by those packed
//!   band matrices; others get zeros.
//! - `shade`: `radiance_c = albedo_c / pi * L_c . (V * H_n)`, `H_n` the clamped cosine lobe
//!   rotated to `n` and `*` the SH product; *light* is the R, G and B vectors one after the
//!   other. With local lights, `+ albedo_c / pi * S_c . (V * H_n)` with the gathered vertex
//!   light `S` (so the same blockers shadow them), and emitters show their emission. With
//!   transfer, a vertex flagged `FLAG_BAKED_TRANSFER` uses its world transfer in place of
//!   `H_n` (its own object's occlusion is baked in it).

use sh_exp::methods::ExpMethod;

use crate::BackendError;

/// The parameters of `accumulate_log`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccumulateParams {
    pub order: u32,
    pub clusters: u32,
    /// `sin` of the culling half-angle.
    pub min_sin: f32,
    pub self_margin: f32,
    /// Skip spheres wholly below the tangent plane.
    pub horizon: bool,
}

/// A kernel with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kernel {
    SkinVertices,
    SkinSpheres,
    BoundClusters,
    AccumulateLog(AccumulateParams),
    Exp {
        order: u32,
        method: ExpMethod,
    },
    MultiplyFields {
        order: u32,
        blockers: u32,
    },
    GatherSources {
        order: u32,
        sources: u32,
    },
    /// Baked transfer turned into the world frame (rigid self-shadowing receivers).
    TurnTransfer {
        order: u32,
    },
    Shade {
        order: u32,
        local_lights: bool,
        transfer: bool,
    },
}

/// Words per field blocker record of `multiply_fields`.
pub const FIELD_RECORD_WORDS: usize = 32;

/// Vertex flag: shaded with shadows.
pub const FLAG_RECEIVER: u32 = 1;
/// Vertex flag: its own object's spheres may shadow it.
pub const FLAG_SELF_SHADOW: u32 = 2;
/// Vertex flag: part of a local light (gathers no light, shows its emission).
pub const FLAG_EMISSIVE: u32 = 4;
/// Vertex flag: shaded with its baked (self-shadowed) transfer instead of the cosine lobe.
pub const FLAG_BAKED_TRANSFER: u32 = 8;

impl Kernel {
    pub fn name(&self) -> &'static str {
        match self {
            Kernel::SkinVertices => "skin_vertices",
            Kernel::SkinSpheres => "skin_spheres",
            Kernel::BoundClusters => "bound_clusters",
            Kernel::AccumulateLog(_) => "accumulate_log",
            Kernel::Exp { .. } => "exp",
            Kernel::MultiplyFields { .. } => "multiply_fields",
            Kernel::GatherSources { .. } => "gather_sources",
            Kernel::TurnTransfer { .. } => "turn_transfer",
            Kernel::Shade { .. } => "shade",
        }
    }

    /// The bindings in dispatch order, or the error a dispatch with `given` buffers gets
    /// when that is not their number.
    pub fn checked_bindings(&self, given: usize) -> Result<Vec<&'static str>, BackendError> {
        let names = self.bindings();
        if given == names.len() {
            Ok(names)
        } else {
            Err(BackendError::Bindings {
                kernel: self.name(),
                reason: format!("{given} bindings given, {} expected", names.len()),
            })
        }
    }

    /// The bindings in dispatch order.
    pub fn bindings(&self) -> Vec<&'static str> {
        let names: &[&str] = match self {
            Kernel::SkinVertices => &[
                "rest_points",
                "rest_normals",
                "influences",
                "bones",
                "out_points",
                "out_normals",
            ],
            Kernel::SkinSpheres => &["rest_spheres", "influences", "bones", "out_spheres"],
            Kernel::BoundClusters => &["spheres", "clusters", "out_bounds"],
            Kernel::AccumulateLog(_) => &[
                "points",
                "normals",
                "vertex_info",
                "spheres",
                "clusters",
                "bounds",
                "out_log",
                "out_stats",
            ],
            Kernel::Exp { .. } => &["log", "out_visibility"],
            Kernel::MultiplyFields { .. } => &[
                "points",
                "normals",
                "vertex_info",
                "visibility",
                "field_blockers",
                "fields",
                "rotations",
                "out_visibility",
                "out_stats",
            ],
            Kernel::GatherSources { .. } => &[
                "points",
                "normals",
                "vertex_info",
                "source_records",
                "source_fields",
                "rotations",
                "out_vertex_light",
            ],
            Kernel::TurnTransfer { .. } => &[
                "transfer",
                "transfer_rotation",
                "rotations",
                "out_world_transfer",
            ],
            Kernel::Shade {
                local_lights,
                transfer,
                ..
            } => {
                let mut names = vec!["visibility", "normals", "albedo", "light"];
                if *local_lights {
                    names.extend(["vertex_light", "emission"]);
                }
                if *transfer {
                    names.extend(["vertex_info", "world_transfer"]);
                }
                names.push("out_radiance");
                return names;
            }
        };
        names.to_vec()
    }
}
