//! # gltf-import: glTF 2.0 characters as z-up f64 data for the PRT scene
//!
//! Reads a `.gltf` (embedded or external buffers) or `.glb` file with the `gltf` crate and
//! turns the node tree of its default scene into one [`Asset`]: a rest mesh in the scene's
//! z-up metres, per-vertex normals and albedo, per-vertex bone influences, and the clips,
//! which pose the bones at any time ([`Asset::bone_matrices`]). [`export::to_gltf`] writes
//! posed meshes back as glTF (for `prt export`), in the same axis convention.
//!
//! Design decisions:
//! - **Axes.** glTF is y-up with its front along `+z`; scenes are z-up. Import applies
//!   [`Y_UP_TO_Z_UP`], the +90 degree turn about `x` that Blender uses: glTF `(x, y, z)`
//!   becomes `(x, -z, y)`, so glTF's up is `+z` and a character's front (glTF `+z`) faces
//!   `-y`. Units stay metres.
//! - **One bone model for skins and rigid parts.** A bone is a node that moves vertices:
//!   a joint of a skin, or the node a mesh without a skin hangs from (such parts, as in
//!   many game characters, follow their node rigidly). Bone `b` maps rest positions to
//!   posed ones by `C * G(t) * O_b * C^-1`, with `G(t)` the node's global transform at clip
//!   time `t`, `C` the axis change and `O_b` a fixed offset: for a joint, its inverse bind
//!   matrix times the inverse of the primitive's bind placement `R`; for a rigid part, the
//!   inverse of the node's rest global transform. Rest positions are `C * R * p`. With `R`
//!   the bind placement of the primitive's most weighted joint, this reproduces glTF
//!   skinning exactly at every time, and the rest mesh is the bind pose placed in the scene.
//!   Bones with the same node and offset are one; bones no vertex uses are dropped.
//! - **Checked reads.** Every accessor is checked (type, range, count) before a reader
//!   touches it, and every index, joint and weight after, so a damaged file is an error
//!   naming its element (`accessors[12]`, `meshes[0].primitives[1]`), never a panic.
//! - **Materials** give each vertex its albedo: base colour factor times the base colour
//!   texture (sRGB decoded, bilinear, the sampler's wrap modes) at the vertex's texture
//!   coordinate, times `COLOR_0` when present, clamped to `[0, 1]`.
//! - **Morph targets** are applied with their default weights (the node's, else the
//!   mesh's); animated weights are not, and [`Asset::notes`] says so.
//! - More than four influences (`JOINTS_1`) are reduced to the four largest, renormalised,
//!   with a note; weights are always renormalised.

mod clip;
mod data;
pub mod export;

use std::collections::HashMap;
use std::path::Path;

use glam::{DMat3, DMat4, DQuat, DVec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use gltf::Semantic;
use sphere_fit::Mesh;

pub use clip::{Channel, Clip, Interpolation, Property, Trs, Wrap};
use data::{Buffers, Texture};

/// At most this many bone influences per vertex (the runtime's skinning record).
pub const MAX_INFLUENCES: usize = sphere_fit::skin::MAX_INFLUENCES;

/// glTF's y-up frame to the scene's z-up frame: +90 degrees about `x`.
pub const Y_UP_TO_Z_UP: DMat4 = DMat4::from_cols_array(&[
    1.0, 0.0, 0.0, 0.0, //
    0.0, 0.0, 1.0, 0.0, //
    0.0, -1.0, 0.0, 0.0, //
    0.0, 0.0, 0.0, 1.0,
]);

/// A file that cannot be read as a character; names the file and the element.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {element}: {reason}")]
pub struct GltfError {
    /// The file.
    pub file: String,
    /// The glTF element, as a JSON path (`accessors[3]`, `skins[0].inverseBindMatrices`).
    pub element: String,
    /// What is wrong.
    pub reason: String,
}

impl GltfError {
    fn new(file: &str, element: &str, reason: String) -> Self {
        Self {
            file: file.into(),
            element: element.into(),
            reason,
        }
    }
}

/// A bone: a node that moves vertices (a skin joint or a rigid part's node).
#[derive(Clone, Debug, PartialEq)]
pub struct Bone {
    /// The node's name (or `nodes[k]`).
    pub name: String,
    /// The node's index in the file.
    pub node: usize,
}

/// A node's rest state.
#[derive(Clone, Debug)]
struct Node {
    parent: Option<usize>,
    rest: Trs,
    /// A node given as a matrix keeps it exactly (such nodes cannot be animated).
    matrix: Option<DMat4>,
}

/// What a glTF file holds for the runtime (see the crate docs for the conventions).
#[derive(Clone, Debug)]
pub struct Asset {
    /// The file.
    pub source: String,
    /// Rest pose, z-up, every triangle primitive of every mesh node of the scene.
    pub mesh: Mesh,
    /// Rest normals (the file's, else area-weighted).
    pub normals: Vec<DVec3>,
    /// Linear albedo per vertex.
    pub albedo: Vec<[f64; 3]>,
    /// Per vertex `(bone, weight)`, at most [`MAX_INFLUENCES`], weights summing to one.
    pub influences: Vec<Vec<(u32, f64)>>,
    /// The bones.
    pub bones: Vec<Bone>,
    /// The clips.
    pub clips: Vec<Clip>,
    /// Things the import changed or left out, for the user to read.
    pub notes: Vec<String>,
    /// Whether a skin or a clip moves the vertices (else it is a rigid object).
    pub animated: bool,
    nodes: Vec<Node>,
    /// Per node, its index in a parents-first order.
    order: Vec<usize>,
    offsets: Vec<DMat4>,
}

impl Asset {
    /// Reads a `.gltf` or `.glb` file (external buffers and images beside it).
    pub fn load(path: &Path) -> Result<Self, GltfError> {
        let file = path.display().to_string();
        let bytes =
            std::fs::read(path).map_err(|e| GltfError::new(&file, "file", e.to_string()))?;
        Self::from_slice(&bytes, &file, path.parent())
    }

    /// Reads glTF or GLB bytes; `file` names them in errors, `folder` resolves external
    /// files (none: only embedded data).
    pub fn from_slice(bytes: &[u8], file: &str, folder: Option<&Path>) -> Result<Self, GltfError> {
        let gltf =
            gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| gltf_error(file, e))?;
        // gltf-json's validation indexes `accessors` by each primitive's POSITION without a
        // bounds check (a panic on a damaged file): check those indices first (the fuzz test
        // in tests/files.rs found both gaps).
        let json = gltf.document.into_json();
        for (m, mesh) in json.meshes.iter().enumerate() {
            for (p, primitive) in mesh.primitives.iter().enumerate() {
                let position = gltf::json::validation::Checked::Valid(Semantic::Positions);
                if let Some(index) = primitive.attributes.get(&position) {
                    if index.value() >= json.accessors.len() {
                        return Err(GltfError::new(
                            file,
                            &format!("meshes[{m}].primitives[{p}].attributes.POSITION"),
                            format!(
                                "accessor {} does not exist ({} accessors)",
                                index.value(),
                                json.accessors.len()
                            ),
                        ));
                    }
                }
            }
        }
        // Nor does it check animation channels' target nodes.
        for (a, animation) in json.animations.iter().enumerate() {
            for (c, channel) in animation.channels.iter().enumerate() {
                if channel.target.node.value() >= json.nodes.len() {
                    return Err(GltfError::new(
                        file,
                        &format!("animations[{a}].channels[{c}].target.node"),
                        format!(
                            "node {} does not exist ({} nodes)",
                            channel.target.node.value(),
                            json.nodes.len()
                        ),
                    ));
                }
            }
        }
        let gltf = gltf::Gltf {
            document: gltf::Document::from_json(json).map_err(|e| gltf_error(file, e))?,
            blob: gltf.blob,
        };
        if let Some(ext) = gltf.document.extensions_required().next() {
            return Err(GltfError::new(
                file,
                "extensionsRequired",
                format!("'{ext}' is required by the file and not supported"),
            ));
        }
        let buffers = Buffers::load(file, &gltf.document, gltf.blob.clone(), folder)?;
        Builder::new(file, &gltf.document, &buffers, folder)?.build()
    }

    /// The index of the clip called `name`, or given as a decimal index.
    pub fn clip_index(&self, name: &str) -> Option<usize> {
        self.clips
            .iter()
            .position(|c| c.name == name)
            .or_else(|| name.parse::<usize>().ok().filter(|&k| k < self.clips.len()))
    }

    /// Per node, its local transform at clip time `t` of `clip` (rest where not animated).
    fn locals(&self, clip: Option<usize>, t: f64) -> Vec<DMat4> {
        let mut trs: Vec<Trs> = self.nodes.iter().map(|n| n.rest).collect();
        let mut animated = vec![false; self.nodes.len()];
        if let Some(c) = clip.and_then(|c| self.clips.get(c)) {
            for channel in &c.channels {
                trs[channel.node] = trs[channel.node].with(channel, t);
                animated[channel.node] = true;
            }
        }
        self.nodes
            .iter()
            .zip(trs)
            .zip(animated)
            .map(|((node, trs), moved)| match node.matrix {
                Some(m) if !moved => m,
                _ => trs.matrix(),
            })
            .collect()
    }

    /// Per node, its global transform (glTF frame) at clip time `t`.
    fn globals(&self, clip: Option<usize>, t: f64) -> Vec<DMat4> {
        let locals = self.locals(clip, t);
        let mut globals = vec![DMat4::IDENTITY; self.nodes.len()];
        for &n in &self.order {
            globals[n] = match self.nodes[n].parent {
                Some(p) => globals[p] * locals[n],
                None => locals[n],
            };
        }
        globals
    }

    /// Rest-to-posed bone matrices (z-up) at clip time `t` of `clip` (`None`: the rest
    /// pose of the nodes).
    pub fn bone_matrices(&self, clip: Option<usize>, t: f64) -> Vec<DMat4> {
        let globals = self.globals(clip, t);
        let c = Y_UP_TO_Z_UP;
        self.bones
            .iter()
            .zip(&self.offsets)
            .map(|(bone, offset)| c * globals[bone.node] * *offset * c.inverse())
            .collect()
    }
}

fn gltf_error(file: &str, e: gltf::Error) -> GltfError {
    match e {
        gltf::Error::Validation(list) => {
            let (path, error) = &list[0];
            let more = if list.len() > 1 {
                format!(" (and {} more)", list.len() - 1)
            } else {
                String::new()
            };
            GltfError::new(file, &path.to_string(), format!("{error}{more}"))
        }
        gltf::Error::Deserialize(e) => GltfError::new(file, "json", e.to_string()),
        gltf::Error::Binary(e) => {
            let reason = match e {
                gltf::binary::Error::Length {
                    length,
                    length_read,
                } => format!(
                    "the header says {length} bytes, the file has {length_read} (truncated?)"
                ),
                gltf::binary::Error::ChunkLength {
                    length,
                    length_read,
                    ..
                } => format!("{e}: {length} bytes, {length_read} present (truncated?)"),
                other => other.to_string(),
            };
            GltfError::new(file, "glb", reason)
        }
        other => GltfError::new(file, "file", other.to_string()),
    }
}

/// Vertex data of one primitive before assembly.
struct Part {
    positions: Vec<DVec3>,
    normals: Vec<DVec3>,
    albedo: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    /// Per vertex, its influences.
    influences: Vec<Influences>,
}

/// One vertex's `(node, offset key, weight)` triples before bones are numbered.
type Influences = Vec<(usize, usize, f64)>;

struct Builder<'a> {
    file: &'a str,
    document: &'a gltf::Document,
    buffers: &'a Buffers,
    folder: Option<&'a Path>,
    nodes: Vec<Node>,
    order: Vec<usize>,
    rest_globals: Vec<DMat4>,
    /// Distinct bone offsets and the bone list keyed by (node, offset).
    offsets: Vec<DMat4>,
    notes: Vec<String>,
    /// Primitives whose morph targets were applied at their default weights.
    morphed: Vec<String>,
    textures: HashMap<usize, Texture>,
}

impl<'a> Builder<'a> {
    fn new(
        file: &'a str,
        document: &'a gltf::Document,
        buffers: &'a Buffers,
        folder: Option<&'a Path>,
    ) -> Result<Self, GltfError> {
        let count = document.nodes().count();
        let mut parent: Vec<Option<usize>> = vec![None; count];
        for node in document.nodes() {
            for child in node.children() {
                if parent[child.index()].is_some() || child.index() == node.index() {
                    return Err(GltfError::new(
                        file,
                        &format!("nodes[{}]", child.index()),
                        "has more than one parent (the node hierarchy must be a tree)".into(),
                    ));
                }
                parent[child.index()] = Some(node.index());
            }
        }
        // Parents first; a cycle leaves nodes unvisited.
        let mut order = Vec::with_capacity(count);
        let mut stack: Vec<usize> = (0..count).filter(|&n| parent[n].is_none()).collect();
        stack.reverse();
        while let Some(n) = stack.pop() {
            order.push(n);
            let node = document.nodes().nth(n).expect("index in range");
            stack.extend(node.children().map(|c| c.index()));
        }
        if order.len() != count {
            let lost = (0..count).find(|n| !order.contains(n)).unwrap_or(0);
            return Err(GltfError::new(
                file,
                &format!("nodes[{lost}]"),
                "is its own ancestor (the node hierarchy has a cycle)".into(),
            ));
        }
        let mut nodes = Vec::with_capacity(count);
        for node in document.nodes() {
            let element = format!("nodes[{}]", node.index());
            let (matrix, rest) = match node.transform() {
                gltf::scene::Transform::Matrix { matrix } => {
                    let m = DMat4::from_cols_array_2d(&matrix.map(|c| c.map(f64::from)));
                    if !m.is_finite() {
                        return Err(GltfError::new(
                            file,
                            &element,
                            "matrix is not finite".into(),
                        ));
                    }
                    let (s, r, t) = m.to_scale_rotation_translation();
                    (
                        Some(m),
                        Trs {
                            translation: t,
                            rotation: r,
                            scale: s,
                        },
                    )
                }
                gltf::scene::Transform::Decomposed {
                    translation,
                    rotation,
                    scale,
                } => {
                    let t = DVec3::from(translation.map(f64::from));
                    let r = DQuat::from_array(rotation.map(f64::from));
                    let s = DVec3::from(scale.map(f64::from));
                    if !(t.is_finite() && r.is_finite() && s.is_finite()) || r.length() < 1e-6 {
                        return Err(GltfError::new(
                            file,
                            &element,
                            "translation, rotation or scale is not finite (or a zero quaternion)"
                                .into(),
                        ));
                    }
                    (
                        None,
                        Trs {
                            translation: t,
                            rotation: r.normalize(),
                            scale: s,
                        },
                    )
                }
            };
            nodes.push(Node {
                parent: parent[node.index()],
                rest,
                matrix,
            });
        }
        let mut rest_globals = vec![DMat4::IDENTITY; count];
        for &n in &order {
            let local = nodes[n].matrix.unwrap_or_else(|| nodes[n].rest.matrix());
            rest_globals[n] = match nodes[n].parent {
                Some(p) => rest_globals[p] * local,
                None => local,
            };
        }
        Ok(Self {
            file,
            document,
            buffers,
            folder,
            nodes,
            order,
            rest_globals,
            offsets: Vec::new(),
            notes: Vec::new(),
            morphed: Vec::new(),
            textures: HashMap::new(),
        })
    }

    fn fail(&self, element: &str, reason: String) -> GltfError {
        GltfError::new(self.file, element, reason)
    }

    /// An offset matrix's key (equal offsets within rounding are one).
    fn offset_key(&mut self, offset: DMat4) -> usize {
        let scale = offset
            .abs()
            .to_cols_array()
            .iter()
            .fold(1.0f64, |a, b| a.max(*b));
        if let Some(k) = self.offsets.iter().position(|o| {
            (*o - offset)
                .abs()
                .to_cols_array()
                .iter()
                .all(|d| *d <= 1e-9 * scale)
        }) {
            return k;
        }
        self.offsets.push(offset);
        self.offsets.len() - 1
    }

    /// The mesh nodes of the default scene (else the first, else every root), parents first.
    fn mesh_nodes(&self) -> Vec<usize> {
        let scene = self
            .document
            .default_scene()
            .or_else(|| self.document.scenes().next());
        let roots: Vec<usize> = match &scene {
            Some(s) => s.nodes().map(|n| n.index()).collect(),
            None => (0..self.nodes.len())
                .filter(|&n| self.nodes[n].parent.is_none())
                .collect(),
        };
        let mut inside = vec![false; self.nodes.len()];
        for &n in &self.order {
            inside[n] = roots.contains(&n) || self.nodes[n].parent.is_some_and(|p| inside[p]);
        }
        self.order
            .iter()
            .copied()
            .filter(|&n| inside[n])
            .filter(|&n| {
                self.document
                    .nodes()
                    .nth(n)
                    .is_some_and(|x| x.mesh().is_some())
            })
            .collect()
    }

    fn build(mut self) -> Result<Asset, GltfError> {
        let mut parts = Vec::new();
        for n in self.mesh_nodes() {
            let node = self.document.nodes().nth(n).expect("index in range");
            let mesh = node.mesh().expect("a mesh node");
            let skin = node.skin();
            let joints = match &skin {
                Some(skin) => Some(self.skin_joints(skin)?),
                None => None,
            };
            let weights: Option<Vec<f64>> = node
                .weights()
                .or_else(|| mesh.weights())
                .map(|w| w.iter().map(|&x| f64::from(x)).collect());
            for primitive in mesh.primitives() {
                let element = format!("meshes[{}].primitives[{}]", mesh.index(), primitive.index());
                parts.push(self.primitive(
                    &primitive,
                    &element,
                    n,
                    joints.as_deref(),
                    weights.as_deref(),
                )?);
            }
        }
        if parts.is_empty() {
            return Err(self.fail("scenes", "no mesh nodes in the scene".into()));
        }
        let clips = self.clips()?;
        // Assemble, keeping only the bones some vertex uses.
        let mut bone_of: HashMap<(usize, usize), u32> = HashMap::new();
        let mut bones: Vec<Bone> = Vec::new();
        let mut offsets = Vec::new();
        let (mut positions, mut normals, mut albedo, mut triangles, mut influences) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for part in parts {
            let base = positions.len() as u32;
            positions.extend(part.positions);
            normals.extend(part.normals);
            albedo.extend(part.albedo);
            triangles.extend(part.triangles.iter().map(|t| t.map(|i| i + base)));
            for list in part.influences {
                let mut mapped: Vec<(u32, f64)> = Vec::with_capacity(list.len());
                for (node, key, w) in list {
                    let b = *bone_of.entry((node, key)).or_insert_with(|| {
                        let name = self
                            .document
                            .nodes()
                            .nth(node)
                            .and_then(|x| x.name().map(str::to_owned))
                            .unwrap_or_else(|| format!("nodes[{node}]"));
                        bones.push(Bone { name, node });
                        offsets.push(self.offsets[key]);
                        bones.len() as u32 - 1
                    });
                    match mapped.iter_mut().find(|(x, _)| *x == b) {
                        Some(entry) => entry.1 += w,
                        None => mapped.push((b, w)),
                    }
                }
                influences.push(mapped);
            }
        }
        let (mesh, _) = Mesh {
            positions,
            triangles,
        }
        .validate()
        .map_err(|e| self.fail("meshes", e))?;
        let animated = bones.len() > 1
            || clips.iter().any(|c| {
                c.channels
                    .iter()
                    .any(|ch| moves(&self.nodes, ch.node, bones[0].node))
            });
        if !self.morphed.is_empty() {
            self.notes.push(format!(
                "morph targets of {} applied at their default weights (animated weights are \
                 not)",
                self.morphed.join(", ")
            ));
        }
        Ok(Asset {
            source: self.file.to_string(),
            mesh,
            normals,
            albedo,
            influences,
            bones,
            clips,
            notes: self.notes,
            animated,
            nodes: self.nodes,
            order: self.order,
            offsets,
        })
    }

    /// Per joint, its node and inverse bind matrix.
    fn skin_joints(&mut self, skin: &gltf::Skin<'_>) -> Result<Vec<(usize, DMat4)>, GltfError> {
        let element = format!("skins[{}]", skin.index());
        let nodes: Vec<usize> = skin.joints().map(|j| j.index()).collect();
        if nodes.is_empty() {
            return Err(self.fail(&element, "has no joints".into()));
        }
        let matrices: Vec<DMat4> = match skin.inverse_bind_matrices() {
            None => vec![DMat4::IDENTITY; nodes.len()],
            Some(accessor) => {
                self.buffers.check(
                    self.file,
                    &accessor,
                    "inverseBindMatrices",
                    false,
                    &[(Dimensions::Mat4, DataType::F32)],
                )?;
                let matrices: Vec<DMat4> = skin
                    .reader(|b| self.buffers.get(b))
                    .read_inverse_bind_matrices()
                    .ok_or_else(|| self.fail(&element, "inverse bind matrices unreadable".into()))?
                    .map(|m| DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from))))
                    .collect();
                if matrices.len() != nodes.len() {
                    return Err(self.fail(
                        &format!("{element}.inverseBindMatrices"),
                        format!("{} matrices for {} joints", matrices.len(), nodes.len()),
                    ));
                }
                if let Some(k) = matrices
                    .iter()
                    .position(|m| !m.is_finite() || m.determinant().abs() < 1e-300)
                {
                    return Err(self.fail(
                        &format!("{element}.inverseBindMatrices"),
                        format!("matrix {k} is not finite or not invertible"),
                    ));
                }
                matrices
            }
        };
        Ok(nodes.into_iter().zip(matrices).collect())
    }

    fn read_vec3(
        &self,
        primitive: &gltf::Primitive<'_>,
        semantic: Semantic,
        name: &str,
    ) -> Result<Option<Vec<DVec3>>, GltfError> {
        let Some(accessor) = primitive.get(&semantic) else {
            return Ok(None);
        };
        self.buffers.check(
            self.file,
            &accessor,
            name,
            false,
            &[(Dimensions::Vec3, DataType::F32)],
        )?;
        let reader = primitive.reader(|b| self.buffers.get(b));
        let values: Vec<[f32; 3]> = match semantic {
            Semantic::Positions => reader.read_positions().map(|i| i.collect()),
            _ => reader.read_normals().map(|i| i.collect()),
        }
        .unwrap_or_default();
        if let Some(k) = values.iter().position(|v| v.iter().any(|x| !x.is_finite())) {
            return Err(self.fail(
                &format!("accessors[{}]", accessor.index()),
                format!("{name}: element {k} is not finite"),
            ));
        }
        Ok(Some(
            values
                .into_iter()
                .map(|v| DVec3::from(v.map(f64::from)))
                .collect(),
        ))
    }

    fn primitive(
        &mut self,
        primitive: &gltf::Primitive<'_>,
        element: &str,
        node: usize,
        joints: Option<&[(usize, DMat4)]>,
        morph_weights: Option<&[f64]>,
    ) -> Result<Part, GltfError> {
        if primitive.mode() != Mode::Triangles {
            return Err(self.fail(
                element,
                format!(
                    "mode {:?} is not supported (triangles only)",
                    primitive.mode()
                ),
            ));
        }
        let mut positions = self
            .read_vec3(primitive, Semantic::Positions, "POSITION")?
            .ok_or_else(|| self.fail(element, "has no POSITION".into()))?;
        let count = positions.len();
        let mut normals = self.read_vec3(primitive, Semantic::Normals, "NORMAL")?;
        if normals.as_ref().is_some_and(|n| n.len() != count) {
            return Err(self.fail(element, "NORMAL and POSITION counts differ".into()));
        }
        self.apply_morph_targets(
            primitive,
            element,
            morph_weights,
            &mut positions,
            &mut normals,
        )?;
        let reader = primitive.reader(|b| self.buffers.get(b));
        let triangles: Vec<[u32; 3]> = match primitive.indices() {
            None => {
                if count % 3 != 0 {
                    return Err(self.fail(element, format!("{count} vertices, not triangles")));
                }
                (0..count as u32 / 3)
                    .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
                    .collect()
            }
            Some(accessor) => {
                self.buffers.check(
                    self.file,
                    &accessor,
                    "indices",
                    false,
                    &[
                        (Dimensions::Scalar, DataType::U8),
                        (Dimensions::Scalar, DataType::U16),
                        (Dimensions::Scalar, DataType::U32),
                    ],
                )?;
                let indices: Vec<u32> = reader
                    .read_indices()
                    .map(|i| i.into_u32().collect())
                    .unwrap_or_default();
                if !indices.len().is_multiple_of(3) {
                    return Err(self.fail(
                        &format!("accessors[{}]", accessor.index()),
                        format!("{} indices, not a multiple of 3", indices.len()),
                    ));
                }
                if let Some(k) = indices.iter().position(|&i| i as usize >= count) {
                    return Err(self.fail(
                        &format!("accessors[{}]", accessor.index()),
                        format!("index {k} is {} for {count} vertices", indices[k]),
                    ));
                }
                indices
                    .chunks_exact(3)
                    .map(|t| [t[0], t[1], t[2]])
                    .collect()
            }
        };
        let albedo = self.albedo(primitive, element, count)?;
        // Rest placement and influences.
        let (placement, influences) = match joints {
            None => {
                if primitive.get(&Semantic::Joints(0)).is_some() {
                    self.notes.push(format!(
                        "{element}: JOINTS_0 on a node without a skin is ignored (rigid part)"
                    ));
                }
                let rest = self.rest_globals[node];
                let key = self.offset_key(rest.inverse());
                (rest, vec![vec![(node, key, 1.0)]; count])
            }
            Some(joints) => self.skin_influences(primitive, element, count, joints)?,
        };
        let c = Y_UP_TO_Z_UP;
        let to_rest = c * placement;
        let normal_matrix = DMat3::from_mat4(to_rest).inverse().transpose();
        let positions: Vec<DVec3> = positions
            .iter()
            .map(|p| to_rest.transform_point3(*p))
            .collect();
        let normals = match normals {
            Some(n) => n
                .iter()
                .map(|v| (normal_matrix * *v).try_normalize().unwrap_or(DVec3::Z))
                .collect(),
            None => Mesh {
                positions: positions.clone(),
                triangles: triangles.clone(),
            }
            .vertex_normals(),
        };
        if let Some(k) = positions.iter().position(|p| !p.is_finite()) {
            return Err(self.fail(element, format!("vertex {k} is not finite after placement")));
        }
        Ok(Part {
            positions,
            normals,
            albedo,
            triangles,
            influences,
        })
    }

    fn apply_morph_targets(
        &mut self,
        primitive: &gltf::Primitive<'_>,
        element: &str,
        weights: Option<&[f64]>,
        positions: &mut [DVec3],
        normals: &mut Option<Vec<DVec3>>,
    ) -> Result<(), GltfError> {
        let targets: Vec<_> = primitive.morph_targets().collect();
        if targets.is_empty() {
            return Ok(());
        }
        for (k, target) in targets.iter().enumerate() {
            let w = weights.and_then(|w| w.get(k)).copied().unwrap_or(0.0);
            if !w.is_finite() {
                return Err(self.fail(element, format!("morph weight {k} is not finite")));
            }
            for (accessor, into_normals) in [(target.positions(), false), (target.normals(), true)]
            {
                let Some(accessor) = accessor else { continue };
                self.buffers.check(
                    self.file,
                    &accessor,
                    "morph target",
                    false,
                    &[(Dimensions::Vec3, DataType::F32)],
                )?;
                if accessor.count() != positions.len() {
                    return Err(self.fail(
                        &format!("accessors[{}]", accessor.index()),
                        format!(
                            "{} morph deltas for {} vertices",
                            accessor.count(),
                            positions.len()
                        ),
                    ));
                }
                if w == 0.0 {
                    continue;
                }
                let deltas =
                    gltf::accessor::Iter::<[f32; 3]>::new(accessor, |b| self.buffers.get(b))
                        .ok_or_else(|| self.fail(element, "morph deltas unreadable".into()))?;
                let into: &mut [DVec3] = match (into_normals, normals.as_mut()) {
                    (false, _) => positions,
                    (true, Some(n)) => n,
                    (true, None) => continue,
                };
                for (p, d) in into.iter_mut().zip(deltas) {
                    *p += w * DVec3::from(d.map(f64::from));
                }
            }
        }
        self.morphed.push(element.to_string());
        Ok(())
    }

    fn albedo(
        &mut self,
        primitive: &gltf::Primitive<'_>,
        element: &str,
        count: usize,
    ) -> Result<Vec<[f64; 3]>, GltfError> {
        let material = primitive.material();
        let pbr = material.pbr_metallic_roughness();
        let factor = pbr.base_color_factor();
        if factor.iter().any(|x| !x.is_finite()) {
            return Err(self.fail(
                &format!("materials[{}]", material.index().unwrap_or(0)),
                "baseColorFactor is not finite".into(),
            ));
        }
        let mut albedo = vec![[factor[0], factor[1], factor[2]].map(f64::from); count];
        let reader = primitive.reader(|b| self.buffers.get(b));
        if let Some(accessor) = primitive.get(&Semantic::Colors(0)) {
            let types: Vec<(Dimensions, DataType)> = [Dimensions::Vec3, Dimensions::Vec4]
                .into_iter()
                .flat_map(|d| [DataType::F32, DataType::U8, DataType::U16].map(|t| (d, t)))
                .collect();
            self.buffers
                .check(self.file, &accessor, "COLOR", true, &types)?;
            let colors: Vec<[f32; 3]> = reader
                .read_colors(0)
                .map(|c| c.into_rgb_f32().collect())
                .unwrap_or_default();
            if colors.len() != count {
                return Err(self.fail(element, "COLOR_0 and POSITION counts differ".into()));
            }
            for (a, c) in albedo.iter_mut().zip(colors) {
                *a = [0, 1, 2].map(|k| a[k] * f64::from(c[k]));
            }
        }
        if let Some(info) = pbr.base_color_texture() {
            let set = info.tex_coord();
            let accessor = primitive.get(&Semantic::TexCoords(set)).ok_or_else(|| {
                self.fail(
                    element,
                    format!("the base colour texture needs TEXCOORD_{set}"),
                )
            })?;
            self.buffers.check(
                self.file,
                &accessor,
                "TEXCOORD",
                true,
                &[
                    (Dimensions::Vec2, DataType::F32),
                    (Dimensions::Vec2, DataType::U8),
                    (Dimensions::Vec2, DataType::U16),
                ],
            )?;
            let uvs: Vec<[f32; 2]> = reader
                .read_tex_coords(set)
                .map(|t| t.into_f32().collect())
                .unwrap_or_default();
            if uvs.len() != count {
                return Err(self.fail(
                    element,
                    format!("TEXCOORD_{set} and POSITION counts differ"),
                ));
            }
            if let Some(k) = uvs
                .iter()
                .position(|uv| !(uv[0].is_finite() && uv[1].is_finite()))
            {
                return Err(self.fail(
                    &format!("accessors[{}]", accessor.index()),
                    format!("TEXCOORD_{set}: element {k} is not finite"),
                ));
            }
            let texture = info.texture();
            if !self.textures.contains_key(&texture.index()) {
                let decoded = Texture::load(self.file, &texture, self.buffers, self.folder)?;
                self.textures.insert(texture.index(), decoded);
            }
            let image = &self.textures[&texture.index()];
            for (a, uv) in albedo.iter_mut().zip(uvs) {
                let t = image.sample(uv);
                *a = [0, 1, 2].map(|k| a[k] * f64::from(t[k]));
            }
        }
        for a in &mut albedo {
            *a = a.map(|v| v.clamp(0.0, 1.0));
        }
        Ok(albedo)
    }

    /// The rest placement `R` and per-vertex `(node, offset, weight)` of a skinned primitive.
    fn skin_influences(
        &mut self,
        primitive: &gltf::Primitive<'_>,
        element: &str,
        count: usize,
        joints: &[(usize, DMat4)],
    ) -> Result<(DMat4, Vec<Influences>), GltfError> {
        let reader = primitive.reader(|b| self.buffers.get(b));
        let mut lists: Vec<Vec<(usize, f64)>> = vec![Vec::new(); count];
        let mut sets = 0;
        for set in 0.. {
            let (Some(j), Some(w)) = (
                primitive.get(&Semantic::Joints(set)),
                primitive.get(&Semantic::Weights(set)),
            ) else {
                break;
            };
            self.buffers.check(
                self.file,
                &j,
                "JOINTS",
                false,
                &[
                    (Dimensions::Vec4, DataType::U8),
                    (Dimensions::Vec4, DataType::U16),
                ],
            )?;
            self.buffers.check(
                self.file,
                &w,
                "WEIGHTS",
                true,
                &[
                    (Dimensions::Vec4, DataType::F32),
                    (Dimensions::Vec4, DataType::U8),
                    (Dimensions::Vec4, DataType::U16),
                ],
            )?;
            let ids: Vec<[u16; 4]> = reader
                .read_joints(set)
                .map(|i| i.into_u16().collect())
                .unwrap_or_default();
            let weights: Vec<[f32; 4]> = reader
                .read_weights(set)
                .map(|i| i.into_f32().collect())
                .unwrap_or_default();
            if ids.len() != count || weights.len() != count {
                return Err(self.fail(
                    element,
                    format!("JOINTS_{set} / WEIGHTS_{set} counts differ from POSITION"),
                ));
            }
            for (v, (ids, ws)) in ids.iter().zip(&weights).enumerate() {
                for (&joint, &weight) in ids.iter().zip(ws) {
                    if !(weight.is_finite() && weight >= 0.0) {
                        return Err(self.fail(
                            &format!("accessors[{}]", w.index()),
                            format!("WEIGHTS_{set}: vertex {v} has weight {weight}"),
                        ));
                    }
                    if weight == 0.0 {
                        continue;
                    }
                    if joint as usize >= joints.len() {
                        return Err(self.fail(
                            &format!("accessors[{}]", j.index()),
                            format!(
                                "JOINTS_{set}: vertex {v} names joint {joint}, the skin has {}",
                                joints.len()
                            ),
                        ));
                    }
                    lists[v].push((joint as usize, f64::from(weight)));
                }
            }
            sets += 1;
        }
        if sets == 0 {
            return Err(self.fail(
                element,
                "a skinned mesh needs JOINTS_0 and WEIGHTS_0".into(),
            ));
        }
        let mut reduced = 0;
        for (v, list) in lists.iter_mut().enumerate() {
            // Merge repeats of a joint, keep the strongest four, renormalise.
            let mut merged: Vec<(usize, f64)> = Vec::new();
            for &(j, w) in list.iter() {
                match merged.iter_mut().find(|(x, _)| *x == j) {
                    Some(e) => e.1 += w,
                    None => merged.push((j, w)),
                }
            }
            merged.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            if merged.len() > MAX_INFLUENCES {
                merged.truncate(MAX_INFLUENCES);
                reduced += 1;
            }
            let sum: f64 = merged.iter().map(|(_, w)| w).sum();
            if sum <= 0.0 {
                return Err(self.fail(element, format!("vertex {v} has no positive weight")));
            }
            merged.iter_mut().for_each(|(_, w)| *w /= sum);
            *list = merged;
        }
        if reduced > 0 {
            self.notes.push(format!(
                "{element}: {reduced} vertices had more than {MAX_INFLUENCES} influences; \
                 kept the {MAX_INFLUENCES} largest, renormalised"
            ));
        }
        // The placement of the most weighted joint (see the crate docs).
        let mut totals = vec![0.0; joints.len()];
        for list in &lists {
            for &(j, w) in list {
                totals[j] += w;
            }
        }
        let main = (0..joints.len())
            .max_by(|&a, &b| totals[a].total_cmp(&totals[b]))
            .unwrap_or(0);
        let placement = self.rest_globals[joints[main].0] * joints[main].1;
        if placement.determinant().abs() < 1e-300 || !placement.is_finite() {
            return Err(self.fail(element, "the bind placement is not invertible".into()));
        }
        let inverse = placement.inverse();
        let keys: Vec<usize> = joints
            .iter()
            .map(|&(_, ibm)| self.offset_key(ibm * inverse))
            .collect();
        let influences = lists
            .into_iter()
            .map(|list| {
                list.into_iter()
                    .map(|(j, w)| (joints[j].0, keys[j], w))
                    .collect()
            })
            .collect();
        Ok((placement, influences))
    }

    fn clips(&mut self) -> Result<Vec<Clip>, GltfError> {
        let mut clips = Vec::new();
        let mut morph_channels = 0;
        for animation in self.document.animations() {
            let element = format!("animations[{}]", animation.index());
            let mut channels = Vec::new();
            for (index, channel) in animation.channels().enumerate() {
                let at = format!("{element}.channels[{index}]");
                let node = channel.target().node().index();
                let property = match channel.target().property() {
                    gltf::animation::Property::Translation => Property::Translation,
                    gltf::animation::Property::Rotation => Property::Rotation,
                    gltf::animation::Property::Scale => Property::Scale,
                    gltf::animation::Property::MorphTargetWeights => {
                        morph_channels += 1;
                        continue;
                    }
                };
                if self.nodes[node].matrix.is_some() {
                    return Err(self.fail(
                        &at,
                        format!("animates nodes[{node}], which is given as a matrix"),
                    ));
                }
                let sampler = channel.sampler();
                let interpolation = match sampler.interpolation() {
                    gltf::animation::Interpolation::Linear => Interpolation::Linear,
                    gltf::animation::Interpolation::Step => Interpolation::Step,
                    gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
                };
                self.buffers.check(
                    self.file,
                    &sampler.input(),
                    "animation input",
                    false,
                    &[(Dimensions::Scalar, DataType::F32)],
                )?;
                let output_types: Vec<(Dimensions, DataType)> = match property {
                    Property::Rotation => [
                        DataType::F32,
                        DataType::I8,
                        DataType::U8,
                        DataType::I16,
                        DataType::U16,
                    ]
                    .map(|t| (Dimensions::Vec4, t))
                    .to_vec(),
                    _ => vec![(Dimensions::Vec3, DataType::F32)],
                };
                let use_ = if property == Property::Rotation {
                    "rotation"
                } else {
                    "animation output"
                };
                self.buffers.check(
                    self.file,
                    &sampler.output(),
                    use_,
                    property == Property::Rotation,
                    &output_types,
                )?;
                let reader = channel.reader(|b| self.buffers.get(b));
                let times: Vec<f64> = reader
                    .read_inputs()
                    .map(|i| i.map(f64::from).collect())
                    .unwrap_or_default();
                if times.is_empty()
                    || times.iter().any(|t| !t.is_finite() || *t < 0.0)
                    || times.windows(2).any(|w| w[1] <= w[0])
                {
                    return Err(self.fail(
                        &format!("accessors[{}]", sampler.input().index()),
                        "key times must be finite, >= 0 and strictly increasing".into(),
                    ));
                }
                let values: Vec<[f64; 4]> = match reader.read_outputs() {
                    Some(gltf::animation::util::ReadOutputs::Translations(v))
                    | Some(gltf::animation::util::ReadOutputs::Scales(v)) => {
                        v.map(|x| [x[0], x[1], x[2], 0.0].map(f64::from)).collect()
                    }
                    Some(gltf::animation::util::ReadOutputs::Rotations(r)) => {
                        r.into_f32().map(|x| x.map(f64::from)).collect()
                    }
                    _ => Vec::new(),
                };
                let per_key = if interpolation == Interpolation::CubicSpline {
                    3
                } else {
                    1
                };
                if values.len() != per_key * times.len() {
                    return Err(self.fail(
                        &format!("accessors[{}]", sampler.output().index()),
                        format!(
                            "{} values for {} keys ({per_key} per key under {interpolation:?})",
                            values.len(),
                            times.len()
                        ),
                    ));
                }
                if values.iter().any(|v| v.iter().any(|x| !x.is_finite())) {
                    return Err(self.fail(
                        &format!("accessors[{}]", sampler.output().index()),
                        "values are not finite".into(),
                    ));
                }
                channels.push(Channel {
                    node,
                    property,
                    interpolation,
                    times,
                    values,
                });
            }
            let duration = channels
                .iter()
                .map(|c| *c.times.last().expect("non-empty"))
                .fold(0.0, f64::max);
            clips.push(Clip {
                name: animation
                    .name()
                    .map(str::to_owned)
                    .unwrap_or_else(|| element.clone()),
                duration,
                channels,
            });
        }
        if morph_channels > 0 {
            self.notes.push(format!(
                "{morph_channels} animation channels of morph target weights are not applied"
            ));
        }
        Ok(clips)
    }
}

/// Whether animating `node` moves `bone`'s node (it is the node or an ancestor).
fn moves(nodes: &[Node], node: usize, bone: usize) -> bool {
    let mut at = Some(bone);
    while let Some(n) = at {
        if n == node {
            return true;
        }
        at = nodes[n].parent;
    }
    false
}
