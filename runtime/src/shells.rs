//! Sets of shell fields on a backend: the occlusion fields of rigid blockers (PSF) and the
//! source radiance fields of local lights (SRF), with their per-frame records and SH
//! rotations (records: [`FieldRecord`]).

use scene::{Object, Scene};
use sh_core::num_coeffs;

use crate::backend::Backend;
use crate::fields::{FieldCache, Provenance};
use crate::kernels::{sample_stride, FieldRecord, FIELD_RECORD_WORDS};
use crate::RuntimeError;

/// One member's static part: its object, where its samples sit, its light's radiance.
struct Member {
    object: usize,
    layout: field_bake::oof::ShellLayout,
    radius: f64,
    offset: usize,
    radiance: [f64; 3],
}

/// The fields of one kind, uploaded.
pub struct ShellSet<B: Backend> {
    members: Vec<Member>,
    /// Per-frame [`FieldRecord`]s, one per member.
    pub records: B::Buffer,
    /// Every member's field samples, one after another.
    pub data: B::Buffer,
    /// Per-frame packed SH rotations (object to world), one block per member.
    pub rotations: B::Buffer,
    /// Bytes of field samples on the device.
    pub bytes: usize,
    /// Bytes of all its buffers (samples, records, rotations).
    pub buffer_bytes: usize,
    /// Per member, its object's name and whether its field came from the cache.
    pub provenance: Vec<(String, Provenance)>,
}

impl<B: Backend> ShellSet<B> {
    /// Bakes (or reads from `cache`) the fields of the objects `select` picks: `Some(None)`
    /// for an occlusion field, `Some(Some(rgb))` for a source radiance field.
    pub fn new(
        backend: &B,
        scene: &Scene,
        cache: &FieldCache,
        order: usize,
        label: &'static str,
        select: impl Fn(&Object) -> Option<Option<[f64; 3]>>,
    ) -> Result<Self, RuntimeError> {
        let (mut members, mut provenance, mut samples) =
            (Vec::new(), Vec::new(), Vec::<f32>::new());
        for (o, object) in scene.objects.iter().enumerate() {
            let (Some(radiance), Some(params)) = (select(object), object.field) else {
                continue;
            };
            let (field, source) = match &object.baked.field {
                Some(path) => (
                    read_field_file(object, path, order, radiance.is_some())?,
                    Provenance::File(path.clone()),
                ),
                None => cache.field(&object.mesh, order, params, radiance),
            };
            provenance.push((object.name.clone(), source));
            members.push(Member {
                object: o,
                layout: field.layout(),
                radius: field.radius,
                offset: samples.len(),
                radiance: radiance.unwrap_or([0.0; 3]),
            });
            // Each texel's coefficients padded with zeros to the contract's stride.
            let (n, stride) = (num_coeffs(order), sample_stride(order));
            for texel in field.ocv.chunks_exact(n) {
                samples.extend_from_slice(texel);
                samples.resize(samples.len() + stride - n, 0.0);
            }
        }
        let count = members.len().max(1);
        // At least one four-word read, so that an empty binding is still a valid one.
        let data = backend.create_buffer(label, samples.len().max(4))?;
        if !samples.is_empty() {
            backend.write_buffer(&data, bytemuck::cast_slice(&samples))?;
        }
        let rotation_words = sh_core::rotation::block_offset(order) * count;
        Ok(Self {
            records: backend.create_buffer("field_records", FIELD_RECORD_WORDS * count)?,
            rotations: backend.create_buffer("field_rotations", rotation_words)?,
            data,
            bytes: 4 * samples.len(),
            buffer_bytes: 4 * (samples.len().max(4) + FIELD_RECORD_WORDS * count + rotation_words),
            provenance,
            members,
        })
    }

    /// The records, samples and rotations as the field kernels bind them.
    pub fn bindings(&self) -> [(&'static str, &B::Buffer); 3] {
        [
            ("records", &self.records),
            ("samples", &self.data),
            ("rotations", &self.rotations),
        ]
    }

    /// The member index of `object`'s field, if it has one here.
    pub fn member_of(&self, object: usize) -> Option<usize> {
        self.members.iter().position(|m| m.object == object)
    }

    /// Members of the set.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// Whether the set has no member.
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// Uploads each member's record and SH rotation (object frame to world) in `pose` (a
    /// rigid member's placement is its one bone).
    pub fn upload(
        &self,
        backend: &B,
        scene: &Scene,
        order: usize,
        pose: &crate::FramePose,
    ) -> Result<(), RuntimeError> {
        let mut records: Vec<FieldRecord> = Vec::new();
        let mut rotations: Vec<f32> = Vec::new();
        for f in &self.members {
            let object = &scene.objects[f.object];
            let placement = pose.bones[f.object][0];
            let scale = placement.x_axis.truncate().length();
            let linear = glam::DMat3::from_mat4(placement) * (1.0 / scale);
            let rows = [0, 1, 2].map(|r| [0, 1, 2].map(|c| linear.col(c)[r]));
            let rotation = sh_core::Rotation::from_matrix(order, rows).map_err(|e| {
                RuntimeError::Scene(format!(
                    "object '{}': its placement is not a rotation and uniform scale: {e}",
                    object.name
                ))
            })?;
            let inverse = placement.inverse();
            let center = placement.transform_point3(glam::DVec3::from_array(f.layout.center));
            let mut world_to_object = [0.0f32; 12];
            for r in 0..3 {
                for c in 0..4 {
                    world_to_object[4 * r + c] = inverse.col(c)[r] as f32;
                }
            }
            let record = FieldRecord {
                world_to_object,
                bound_center: center.to_array().map(|x| x as f32),
                bound_radius: (f.radius * scale) as f32,
                field_center: f.layout.center.map(|x| x as f32),
                first_radius: f.layout.first as f32,
                last_radius: f.layout.last as f32,
                world_scale: scale as f32,
                shells: f.layout.shells as u32,
                face: f.layout.face as u32,
                ocv_offset: f.offset as u32,
                rotation_offset: rotations.len() as u32,
                object: f.object as u32,
                radiance: f.radiance.map(|c| c as f32),
                unused: [0; 2],
            };
            records.push(record);
            rotations.extend(rotation.packed_blocks().iter().map(|x| *x as f32));
        }
        if !records.is_empty() {
            backend.write_buffer(&self.records, bytemuck::cast_slice(&records))?;
            backend.write_buffer(&self.rotations, bytemuck::cast_slice(&rotations))?;
        }
        Ok(())
    }
}

/// A `field_file`: a `prt bake oof` (or `srf`) file of the object's mesh file at the
/// runtime's order, with as many samples as the object's shells need.
fn read_field_file(
    object: &Object,
    path: &std::path::Path,
    order: usize,
    radiance: bool,
) -> Result<field_bake::oof::ShellField, RuntimeError> {
    use field_bake::format::{BakeFile, Kind};
    let fail = |reason: String| {
        RuntimeError::Scene(format!(
            "object '{}': field_file {}: {reason}",
            object.name,
            path.display()
        ))
    };
    let kind = if radiance {
        Kind::RadianceField
    } else {
        Kind::OcclusionField
    };
    let file = BakeFile::read(path, kind, Some(order as u32)).map_err(|e| fail(e.to_string()))?;
    if Some(file.source_hash) != object.baked.mesh_fnv1a64 {
        return Err(fail(format!(
            "baked from another mesh (source hash {:016x}, the mesh file's is {:016x})",
            file.source_hash,
            object.baked.mesh_fnv1a64.unwrap_or(0)
        )));
    }
    field_bake::oof::ShellField::from_file(&file).map_err(|e| fail(e.to_string()))
}
