//! The pipelines' kernels in f32 (semantics and bindings: `kernel_contract::kernels`).
//! Each kernel takes its buffers from [`Bound`] by the contract's binding names; the
//! device has already checked each against the lengths the contract states.

use field_bake::oof::{shell_lookup, ShellLayout};
use kernel_contract::kernels::{
    sample_stride, AccumulateParams, BandWindow, FieldRecord, SunLight, FIELD_RECORD_WORDS,
    FLAG_EMISSIVE, SUN_LIGHT_WORDS,
};
use kernel_contract::{BackendError, Kernel};
use rayon::prelude::*;
use sh_core::lanes::Isa;
use sh_core::num_coeffs;
use sh_core::rotation::{apply_packed, block_offset};
use sh_exp::tables::HasTables;

/// A dispatch's buffers by binding name: inputs as word slices, outputs to be taken once
/// each as mutable slices.
pub struct Bound<'a> {
    kernel: &'a Kernel,
    inputs: Vec<(&'static str, &'a [u32])>,
    outputs: Vec<(&'static str, Option<&'a mut [u32]>)>,
}

impl<'a> Bound<'a> {
    /// The buffers of one dispatch of `kernel`.
    pub fn new(
        kernel: &'a Kernel,
        inputs: Vec<(&'static str, &'a [u32])>,
        outputs: Vec<(&'static str, &'a mut [u32])>,
    ) -> Self {
        Self {
            kernel,
            inputs,
            outputs: outputs.into_iter().map(|(n, o)| (n, Some(o))).collect(),
        }
    }

    /// The input bound as `name`, if the dispatch binds it.
    fn optional(&self, name: &str) -> Option<&'a [u32]> {
        self.inputs
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, s)| *s)
    }

    /// The input bound as `name`.
    fn input(&self, name: &str) -> Result<&'a [u32], BackendError> {
        self.optional(name)
            .ok_or_else(|| invalid(self.kernel, format!("input {name} is not bound")))
    }

    /// The input bound as `name`, as floats.
    fn floats(&self, name: &str) -> Result<&'a [f32], BackendError> {
        Ok(floats(self.input(name)?))
    }

    /// The output bound as `name` (each output is taken once).
    fn output(&mut self, name: &str) -> Result<&'a mut [u32], BackendError> {
        self.outputs
            .iter_mut()
            .find(|(n, _)| *n == name)
            .and_then(|(_, o)| o.take())
            .ok_or_else(|| invalid(self.kernel, format!("output {name} is not bound")))
    }

    /// The output bound as `name`, as floats.
    fn output_floats(&mut self, name: &str) -> Result<&'a mut [f32], BackendError> {
        Ok(floats_mut(self.output(name)?))
    }
}

fn floats(words: &[u32]) -> &[f32] {
    bytemuck::cast_slice(words)
}

fn floats_mut(words: &mut [u32]) -> &mut [f32] {
    bytemuck::cast_slice_mut(words)
}

fn invalid(kernel: &Kernel, reason: String) -> BackendError {
    BackendError::Bindings {
        kernel: kernel.name(),
        reason,
    }
}

/// The kernel's order, checked against what sh-core supports.
fn checked_order(kernel: &Kernel) -> Result<usize, BackendError> {
    let order = kernel.order().unwrap_or(2);
    if (2..=sh_core::MAX_ORDER as u32).contains(&order) {
        Ok(order as usize)
    } else {
        Err(invalid(
            kernel,
            format!("order {order} is not in 2..={}", sh_core::MAX_ORDER),
        ))
    }
}

/// Checks that every influence names an existing bone.
fn check_bones(
    kernel: &Kernel,
    influences: &[u32],
    bones: &[u32],
    items: usize,
) -> Result<(), BackendError> {
    let count = bones.len() / 16;
    for record in influences[..8 * items].chunks_exact(8) {
        for k in 0..4 {
            if f32::from_bits(record[4 + k]) != 0.0 && record[k] as usize >= count {
                return Err(invalid(
                    kernel,
                    format!("bone {} beyond the {count} bones", record[k]),
                ));
            }
        }
    }
    Ok(())
}

/// Builds the sh-exp tables the kernel reads (cached for the process).
pub fn prepare(kernel: &Kernel) -> Result<(), BackendError> {
    let order = checked_order(kernel)?;
    if matches!(kernel, Kernel::AccumulateLog(_) | Kernel::Exp { .. }) {
        f32::tables(order);
    }
    Ok(())
}

/// Runs `kernel` on `items` items with the buffers `bound` holds.
pub fn run(
    kernel: &Kernel,
    bound: &mut Bound<'_>,
    items: usize,
    isa: Isa,
) -> Result<(), BackendError> {
    let order = checked_order(kernel)?;
    match *kernel {
        Kernel::SkinVertices { first } => run_skin_vertices(bound, first as usize, items),
        Kernel::SkinSpheres => run_skin_spheres(bound, items),
        Kernel::BoundClusters => run_bound_clusters(bound, items),
        Kernel::AccumulateLog(params) => run_accumulate_log(bound, &params, order, items, isa),
        Kernel::Exp { method, .. } => {
            let n = num_coeffs(order);
            crate::exp::exp_all(
                isa,
                order,
                method,
                &bound.floats("log_visibility")?[..n * items],
                &mut bound.output_floats("out_visibility")?[..n * items],
            );
            Ok(())
        }
        Kernel::MultiplyFields { blockers, .. } => {
            run_multiply_fields(bound, order, blockers as usize, items, isa)
        }
        Kernel::GatherSources { sources, .. } => {
            run_gather_sources(bound, order, sources as usize, items)
        }
        Kernel::TurnTransfer { .. } => run_turn_transfer(bound, order, items),
        Kernel::SunVisibility {
            clusters,
            self_margin,
        } => run_sun_visibility(bound, clusters as usize, self_margin, items),
        Kernel::Shade {
            local_lights,
            transfer,
            sun_visibility,
            window,
            ..
        } => run_shade(
            bound,
            order,
            (local_lights, transfer, sun_visibility),
            window,
            items,
            isa,
        ),
    }
}

fn run_skin_vertices(
    bound: &mut Bound<'_>,
    first: usize,
    items: usize,
) -> Result<(), BackendError> {
    let (influences, bones) = (bound.input("influences")?, bound.input("bones")?);
    let range = first..first + items;
    check_bones(bound.kernel, &influences[8 * range.start..], bones, items)?;
    skin_vertices(
        first,
        bound.floats("rest_points")?,
        bound.floats("rest_normals")?,
        influences,
        floats(bones),
        &mut bound.output_floats("out_points")?[4 * range.start..4 * range.end],
        &mut bound.output_floats("out_normals")?[4 * range.start..4 * range.end],
    );
    Ok(())
}

fn run_skin_spheres(bound: &mut Bound<'_>, items: usize) -> Result<(), BackendError> {
    let (influences, bones) = (bound.input("influences")?, bound.input("bones")?);
    check_bones(bound.kernel, influences, bones, items)?;
    skin_spheres(
        bound.floats("rest_spheres")?,
        influences,
        floats(bones),
        &mut bound.output_floats("out_spheres")?[..4 * items],
    );
    Ok(())
}

fn run_bound_clusters(bound: &mut Bound<'_>, items: usize) -> Result<(), BackendError> {
    let (spheres, clusters) = (bound.input("spheres")?, bound.input("clusters")?);
    check_clusters(bound.kernel, clusters, spheres.len() / 4, items)?;
    bound_clusters(
        floats(spheres),
        clusters,
        &mut bound.output_floats("out_bounds")?[..4 * items],
    );
    Ok(())
}

fn run_accumulate_log(
    bound: &mut Bound<'_>,
    params: &AccumulateParams,
    order: usize,
    items: usize,
    isa: Isa,
) -> Result<(), BackendError> {
    let clusters = params.clusters as usize;
    let ClusterInputs {
        spheres,
        records,
        bounds,
    } = cluster_inputs(bound, clusters)?;
    params.list_capacity()?;
    let n = num_coeffs(order);
    crate::accumulate::accumulate_log(
        isa,
        params,
        order,
        [bound.floats("points")?, bound.floats("normals")?],
        bound.input("vertex_info")?,
        spheres,
        records,
        bounds,
        &mut bound.output_floats("out_log")?[..n * items],
        &mut bound.output("out_stats")?[..2 * items],
    );
    Ok(())
}

/// A field kernel's decoded records, its samples and its rotations.
type FieldInputs<'a> = (Vec<Field<'a>>, &'a [f32], &'a [f32]);

/// The field kernels' records, samples and rotations, checked.
fn field_inputs<'a>(
    bound: &Bound<'a>,
    order: usize,
    count: usize,
) -> Result<FieldInputs<'a>, BackendError> {
    let (samples, rotations) = (bound.floats("samples")?, bound.floats("rotations")?);
    let fields = check_records(
        bound.kernel,
        order,
        count,
        bound.input("records")?,
        samples,
        rotations,
    )?;
    Ok((fields, samples, rotations))
}

fn run_multiply_fields(
    bound: &mut Bound<'_>,
    order: usize,
    blockers: usize,
    items: usize,
    isa: Isa,
) -> Result<(), BackendError> {
    let n = num_coeffs(order);
    let (fields, samples, rotations) = field_inputs(bound, order, blockers)?;
    crate::fields::multiply_fields(
        isa,
        order,
        [bound.floats("points")?, bound.floats("normals")?],
        bound.input("vertex_info")?,
        &bound.floats("visibility")?[..n * items],
        &fields,
        samples,
        rotations,
        &mut bound.output_floats("out_visibility")?[..n * items],
        &mut bound.output("out_stats")?[..2 * items],
    );
    Ok(())
}

fn run_gather_sources(
    bound: &mut Bound<'_>,
    order: usize,
    sources: usize,
    items: usize,
) -> Result<(), BackendError> {
    let n = num_coeffs(order);
    let (fields, samples, rotations) = field_inputs(bound, order, sources)?;
    gather_sources(
        order,
        [bound.floats("points")?, bound.floats("normals")?],
        bound.input("vertex_info")?,
        &fields,
        samples,
        rotations,
        &mut bound.output_floats("out_vertex_light")?[..3 * n * items],
    );
    Ok(())
}

fn run_turn_transfer(
    bound: &mut Bound<'_>,
    order: usize,
    items: usize,
) -> Result<(), BackendError> {
    let n = num_coeffs(order);
    let rotations = bound.floats("rotations")?;
    let slots = &bound.input("transfer_rotation")?[..items];
    if let Some(bad) = slots
        .iter()
        .find(|&&r| r != u32::MAX && r as usize + block_offset(order) > rotations.len())
    {
        return Err(invalid(
            bound.kernel,
            format!("transfer rotation {bad} beyond the rotations"),
        ));
    }
    turn_transfer(
        order,
        &bound.floats("transfer")?[..n * items],
        slots,
        rotations,
        &mut bound.output_floats("out_world_transfer")?[..n * items],
    );
    Ok(())
}

fn run_shade(
    bound: &mut Bound<'_>,
    order: usize,
    (local_lights, transfer, sun_visibility): (bool, bool, bool),
    window: BandWindow,
    items: usize,
    isa: Isa,
) -> Result<(), BackendError> {
    let n = num_coeffs(order);
    let local = if local_lights {
        Some((bound.floats("vertex_light")?, bound.floats("emission")?))
    } else {
        None
    };
    let baked = if transfer {
        Some((bound.input("vertex_info")?, bound.floats("world_transfer")?))
    } else {
        None
    };
    let inputs = crate::shade::ShadeInputs {
        order,
        visibility: &bound.floats("visibility")?[..n * items],
        normals: bound.floats("normals")?,
        albedo: bound.floats("albedo")?,
        light: &bound.floats("light")?[..3 * n],
        window: window.per_coefficient(),
        local,
        baked,
        sun: crate::shade::Sun::new(&sun_record(bound)?, order),
        sun_visibility: if sun_visibility {
            Some(&bound.floats("sun_visibility")?[..items])
        } else {
            None
        },
    };
    crate::shade::shade(
        isa,
        &inputs,
        &mut bound.output_floats("out_radiance")?[..4 * items],
        &mut bound.output("out_clamped")?[..items],
    );
    Ok(())
}

/// The posed spheres, the first clusters' records and their bounds.
struct ClusterInputs<'a> {
    spheres: &'a [f32],
    records: &'a [u32],
    bounds: &'a [f32],
}

/// The [`ClusterInputs`] of `clusters` clusters, checked: as many records and bounds bound,
/// and every cluster's spheres within the spheres.
fn cluster_inputs<'a>(
    bound: &Bound<'a>,
    clusters: usize,
) -> Result<ClusterInputs<'a>, BackendError> {
    let (spheres, records, bounds) = (
        bound.input("spheres")?,
        bound.input("clusters")?,
        bound.input("bounds")?,
    );
    if records.len() < 4 * clusters || bounds.len() < 4 * clusters {
        return Err(invalid(
            bound.kernel,
            format!("fewer than {clusters} clusters bound"),
        ));
    }
    check_clusters(bound.kernel, records, spheres.len() / 4, clusters)?;
    Ok(ClusterInputs {
        spheres: floats(spheres),
        records: &records[..4 * clusters],
        bounds: floats(&bounds[..4 * clusters]),
    })
}

/// The dispatch's [`SunLight`].
fn sun_record(bound: &Bound<'_>) -> Result<SunLight, BackendError> {
    Ok(bytemuck::cast_slice::<u32, SunLight>(&bound.input("sun")?[..SUN_LIGHT_WORDS])[0])
}

fn run_sun_visibility(
    bound: &mut Bound<'_>,
    clusters: usize,
    self_margin: f32,
    items: usize,
) -> Result<(), BackendError> {
    let ClusterInputs {
        spheres,
        records,
        bounds,
    } = cluster_inputs(bound, clusters)?;
    let inputs = crate::sun::SunInputs {
        points: bound.floats("points")?,
        normals: bound.floats("normals")?,
        vertex_info: bound.input("vertex_info")?,
        spheres,
        clusters: records,
        bounds,
        sun: sun_record(bound)?,
        self_margin,
    };
    crate::sun::sun_visibility(
        &inputs,
        &mut bound.output_floats("out_sun_visibility")?[..items],
    );
    Ok(())
}

fn check_clusters(
    kernel: &Kernel,
    clusters: &[u32],
    spheres: usize,
    count: usize,
) -> Result<(), BackendError> {
    for c in clusters[..4 * count].chunks_exact(4) {
        if c[0] as usize + c[1] as usize > spheres {
            return Err(invalid(
                kernel,
                format!(
                    "cluster spheres {}..{} beyond the {spheres} spheres",
                    c[0],
                    c[0] + c[1]
                ),
            ));
        }
    }
    Ok(())
}

/// `m * (x, y, z, w)` for a column-major 4x4 matrix, as a shader writes it.
#[inline]
pub(crate) fn transform(m: &[f32; 16], v: [f32; 4]) -> [f32; 4] {
    std::array::from_fn(|r| m[r] * v[0] + m[4 + r] * v[1] + m[8 + r] * v[2] + m[12 + r] * v[3])
}

fn blend(
    influence: &[u32],
    bones: &[f32],
    v: [f32; 4],
    mut each: impl FnMut(f32, &[f32], [f32; 4]),
) {
    for k in 0..4 {
        let w = f32::from_bits(influence[4 + k]);
        if w != 0.0 {
            let m: &[f32; 16] = bones[16 * influence[k] as usize..][..16]
                .try_into()
                .expect("16 floats");
            each(w, m, transform(m, v));
        }
    }
}

/// Skins vertices `first..` into `points` and `normals` (which start at vertex `first`).
fn skin_vertices(
    first: usize,
    rest_points: &[f32],
    rest_normals: &[f32],
    influences: &[u32],
    bones: &[f32],
    points: &mut [f32],
    normals: &mut [f32],
) {
    // Runs of vertices per task: one vertex per task spent more in splitting than in work.
    const RUN: usize = 1024;
    points
        .par_chunks_mut(4 * RUN)
        .zip(normals.par_chunks_mut(4 * RUN))
        .enumerate()
        .for_each(|(run, (points, normals))| {
            let start = first + run * RUN;
            for (k, (p, n)) in points
                .chunks_exact_mut(4)
                .zip(normals.chunks_exact_mut(4))
                .enumerate()
            {
                skin_vertex(
                    start + k,
                    rest_points,
                    rest_normals,
                    influences,
                    bones,
                    p,
                    n,
                );
            }
        });
}

/// One vertex of [`skin_vertices`].
#[inline(always)]
fn skin_vertex(
    i: usize,
    rest_points: &[f32],
    rest_normals: &[f32],
    influences: &[u32],
    bones: &[f32],
    p: &mut [f32],
    n: &mut [f32],
) {
    let influence = &influences[8 * i..][..8];
    let rp = &rest_points[4 * i..][..4];
    let rn = &rest_normals[4 * i..][..4];
    let (mut sp, mut sn) = ([0.0f32; 3], [0.0f32; 3]);
    blend(influence, bones, [rp[0], rp[1], rp[2], 1.0], |w, _, t| {
        (0..3).for_each(|c| sp[c] += w * t[c]);
    });
    blend(influence, bones, [rn[0], rn[1], rn[2], 0.0], |w, _, t| {
        (0..3).for_each(|c| sn[c] += w * t[c]);
    });
    let length = (sn[0] * sn[0] + sn[1] * sn[1] + sn[2] * sn[2]).sqrt();
    let sn = if length > 0.0 {
        sn.map(|c| c / length)
    } else {
        [rn[0], rn[1], rn[2]]
    };
    p.copy_from_slice(&[sp[0], sp[1], sp[2], 0.0]);
    n.copy_from_slice(&[sn[0], sn[1], sn[2], 0.0]);
}

fn column_scale(m: &[f32]) -> f32 {
    let length = |c: usize| (m[c] * m[c] + m[c + 1] * m[c + 1] + m[c + 2] * m[c + 2]).sqrt();
    (length(0) + length(4) + length(8)) / 3.0
}

fn skin_spheres(rest: &[f32], influences: &[u32], bones: &[f32], out: &mut [f32]) {
    out.par_chunks_mut(4).enumerate().for_each(|(i, s)| {
        let r = &rest[4 * i..][..4];
        let (mut center, mut scale) = ([0.0f32; 3], 0.0f32);
        blend(
            &influences[8 * i..][..8],
            bones,
            [r[0], r[1], r[2], 1.0],
            |w, m, t| {
                (0..3).for_each(|c| center[c] += w * t[c]);
                scale += w * column_scale(m);
            },
        );
        s.copy_from_slice(&[center[0], center[1], center[2], r[3] * scale]);
    });
}

fn bound_clusters(spheres: &[f32], clusters: &[u32], out: &mut [f32]) {
    out.par_chunks_mut(4).enumerate().for_each(|(k, b)| {
        let (first, count) = (clusters[4 * k] as usize, clusters[4 * k + 1] as usize);
        let members = &spheres[4 * first..4 * (first + count)];
        let mut center = [0.0f32; 3];
        for s in members.chunks_exact(4) {
            (0..3).for_each(|c| center[c] += s[c]);
        }
        let center = center.map(|c| c / count.max(1) as f32);
        let mut radius = 0.0f32;
        for s in members.chunks_exact(4) {
            let d = [s[0] - center[0], s[1] - center[1], s[2] - center[2]];
            radius = radius.max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() + s[3]);
        }
        b.copy_from_slice(&[center[0], center[1], center[2], radius]);
    });
}

/// Decodes and checks `count` field records against their sample and rotation buffers.
fn check_records<'a>(
    kernel: &Kernel,
    order: usize,
    count: usize,
    records: &'a [u32],
    samples: &[f32],
    rotations: &[f32],
) -> Result<Vec<Field<'a>>, BackendError> {
    if records.len() < FIELD_RECORD_WORDS * count {
        return Err(invalid(kernel, format!("fewer than {count} field records")));
    }
    if !samples.len().is_multiple_of(4) {
        return Err(invalid(
            kernel,
            "the samples are not a whole number of four-word reads".into(),
        ));
    }
    let records: &[FieldRecord] = bytemuck::cast_slice(&records[..FIELD_RECORD_WORDS * count]);
    let decoded: Vec<Field> = records.iter().map(|r| Field::new(r, order)).collect();
    for f in &decoded {
        if f.layout.shells < 2
            || f.layout.face < 1
            || !f.record.ocv_offset.is_multiple_of(4)
            || f.record.ocv_offset as usize + f.layout.values() > samples.len()
            || f.record.rotation_offset as usize + block_offset(order) > rotations.len()
        {
            return Err(invalid(
                kernel,
                "a field record points outside its buffers".into(),
            ));
        }
    }
    Ok(decoded)
}

/// A field record of `multiply_fields` and `gather_sources` with its shell layout in
/// field-bake's terms (for `shell_lookup`).
pub(crate) struct Field<'a> {
    pub(crate) record: &'a FieldRecord,
    layout: ShellLayout,
}

impl<'a> Field<'a> {
    fn new(record: &'a FieldRecord, order: usize) -> Self {
        Field {
            record,
            layout: ShellLayout {
                order,
                center: record.field_center.map(|x| x as f64),
                first: record.first_radius as f64,
                last: record.last_radius as f64,
                shells: record.shells as usize,
                face: record.face as usize,
                stride: sample_stride(order),
            },
        }
    }

    /// The outermost shell's radius in the world.
    pub(crate) fn outer(&self) -> f32 {
        self.record.last_radius * self.record.world_scale
    }

    /// Distance from `p` to the bound's center, and whether the bound is below the horizon.
    pub(crate) fn reach(&self, p: &[f32], normal: &[f32]) -> (f32, bool) {
        let c = self.record.bound_center;
        let d = [c[0] - p[0], c[1] - p[1], c[2] - p[2]];
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let below =
            d[0] * normal[0] + d[1] * normal[1] + d[2] * normal[2] < -self.record.bound_radius;
        (dist, below)
    }

    /// The field at world point `p` in the object's frame (not turned), into `local[..n]`.
    pub(crate) fn local_value(&self, p: &[f32], samples: &[f32], local: &mut [f32]) {
        let m = &self.record.world_to_object;
        let q: [f32; 3] = std::array::from_fn(|k| {
            m[4 * k] * p[0] + m[4 * k + 1] * p[1] + m[4 * k + 2] * p[2] + m[4 * k + 3]
        });
        shell_lookup(
            &self.layout,
            &samples[self.record.ocv_offset as usize..][..self.layout.values()],
            q,
            local,
        );
    }

    /// The field's band rotations (object to world), packed as `apply_packed` reads them.
    pub(crate) fn rotation<'r>(&self, rotations: &'r [f32]) -> &'r [f32] {
        &rotations[self.record.rotation_offset as usize..]
    }

    /// The field at world point `p`, turned into the world frame, into `world[..n]`.
    pub(crate) fn world_value(
        &self,
        order: usize,
        p: &[f32],
        samples: &[f32],
        rotations: &[f32],
        world: &mut [f32],
    ) {
        let n = num_coeffs(order);
        let mut local = [0.0f32; 64];
        self.local_value(p, samples, &mut local);
        apply_packed(
            order,
            self.rotation(rotations),
            &local[..n],
            &mut world[..n],
        );
    }
}

fn gather_sources(
    order: usize,
    [points, normals]: [&[f32]; 2],
    info: &[u32],
    records: &[Field<'_>],
    fields: &[f32],
    rotations: &[f32],
    out: &mut [f32],
) {
    let n = num_coeffs(order);
    out.par_chunks_mut(3 * n)
        .enumerate()
        .for_each(|(i, light)| {
            light.fill(0.0);
            let (object, flags) = (info[2 * i], info[2 * i + 1]);
            if flags & FLAG_EMISSIVE != 0 {
                return;
            }
            let p = &points[4 * i..][..3];
            let normal = &normals[4 * i..][..3];
            let mut world = [0.0f32; 64];
            for r in records {
                let (dist, below) = r.reach(p, normal);
                if r.record.object == object || below {
                    continue;
                }
                r.world_value(order, p, fields, rotations, &mut world);
                let outer = r.outer();
                let falloff = if dist > outer {
                    (outer / dist).powi(2)
                } else {
                    1.0
                };
                for c in 0..3 {
                    let scale = falloff * r.record.radiance[c];
                    for (o, w) in light[c * n..(c + 1) * n].iter_mut().zip(&world[..n]) {
                        *o += scale * w;
                    }
                }
            }
        });
}

fn turn_transfer(
    order: usize,
    transfer: &[f32],
    slots: &[u32],
    rotations: &[f32],
    out: &mut [f32],
) {
    let n = num_coeffs(order);
    out.par_chunks_mut(n)
        .enumerate()
        .for_each(|(i, world)| match slots[i] {
            u32::MAX => world.fill(0.0),
            slot => apply_packed(
                order,
                &rotations[slot as usize..],
                &transfer[n * i..][..n],
                world,
            ),
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Field records are checked against the contract's sample layout: whole four-word
    /// reads, each field's samples from a multiple of four words, within the binding.
    #[test]
    fn field_records_are_checked_against_the_sample_layout() {
        let order = 3;
        let kernel = Kernel::MultiplyFields {
            order: order as u32,
            blockers: 1,
        };
        let record = |ocv_offset: u32| {
            let mut r: FieldRecord = bytemuck::Zeroable::zeroed();
            (r.shells, r.face, r.ocv_offset) = (2, 1, ocv_offset);
            r
        };
        // Two shells of six one-texel faces, 12 words a texel at order 3.
        let values = 2 * 6 * sample_stride(order);
        assert_eq!(values, 144);
        let rotations = vec![0.0; block_offset(order)];
        let check = |ocv_offset: u32, samples: usize| {
            let words: Vec<u32> = bytemuck::cast_slice(&[record(ocv_offset)]).to_vec();
            check_records(&kernel, order, 1, &words, &vec![0.0; samples], &rotations)
                .map(|fields| fields.len())
                .map_err(|e| e.to_string())
        };
        assert_eq!(check(4, values + 4), Ok(1));
        assert_eq!(check(0, values), Ok(1));
        for (offset, samples, why) in [
            (2, values + 4, "a field record points outside its buffers"),
            (8, values + 4, "a field record points outside its buffers"),
            (0, values + 2, "not a whole number of four-word reads"),
        ] {
            let e = check(offset, samples).unwrap_err();
            assert!(e.contains(why), "offset {offset}, {samples} samples: {e}");
        }
    }
}
