//! The pipelines' kernels in f32 (semantics: `runtime::kernels`).

use field_bake::oof::{shell_lookup, ShellLayout};
use rayon::prelude::*;
use runtime::kernels::{
    AccumulateParams, Kernel, FIELD_RECORD_WORDS, FLAG_BAKED_TRANSFER, FLAG_EMISSIVE,
    FLAG_RECEIVER, FLAG_SELF_SHADOW,
};
use runtime::BackendError;
use sh_core::rotation::{apply_packed, block_offset};
use sh_core::zonal::{clamped_cosine, rotate_zonal_to};
use sh_core::{num_coeffs, product};
use sh_exp::methods::{exp, ExpMethod};
use sh_exp::spheres::add_sphere_log;
use sh_exp::tables::HasTables;

/// Words per item of each binding (0: indexed by the data, checked by the kernel).
pub fn words_per_item(kernel: &Kernel) -> Vec<usize> {
    match *kernel {
        Kernel::SkinVertices => vec![4, 4, 8, 0, 4, 4],
        Kernel::SkinSpheres => vec![4, 8, 0, 4],
        Kernel::BoundClusters => vec![0, 4, 4],
        Kernel::AccumulateLog(p) => {
            let n = (p.order * p.order) as usize;
            vec![4, 4, 2, 0, 0, 0, n, 2]
        }
        Kernel::Exp { order, .. } => vec![(order * order) as usize; 2],
        Kernel::MultiplyFields { order, .. } => {
            let n = (order * order) as usize;
            vec![4, 4, 2, n, 0, 0, 0, n, 2]
        }
        Kernel::GatherSources { order, .. } => {
            let n = (order * order) as usize;
            vec![4, 4, 2, 0, 0, 0, 3 * n]
        }
        Kernel::TurnTransfer { order } => {
            let n = (order * order) as usize;
            vec![n, 1, 0, n]
        }
        Kernel::Shade {
            order,
            local_lights,
            transfer,
        } => {
            let n = (order * order) as usize;
            let mut words = vec![n, 4, 4, 0];
            if local_lights {
                words.extend([3 * n, 4]);
            }
            if transfer {
                words.extend([2, n]);
            }
            words.push(4);
            words
        }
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

fn check_order(kernel: &Kernel, order: u32) -> Result<usize, BackendError> {
    if (2..=sh_core::MAX_ORDER as u32).contains(&order) {
        Ok(order as usize)
    } else {
        Err(invalid(kernel, format!("order {order} is not in 2..=8")))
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
    match *kernel {
        Kernel::AccumulateLog(AccumulateParams { order, .. }) | Kernel::Exp { order, .. } => {
            f32::tables(check_order(kernel, order)?);
        }
        Kernel::Shade { order, .. }
        | Kernel::MultiplyFields { order, .. }
        | Kernel::GatherSources { order, .. }
        | Kernel::TurnTransfer { order } => {
            check_order(kernel, order)?;
        }
        Kernel::SkinVertices | Kernel::SkinSpheres | Kernel::BoundClusters => {}
    }
    Ok(())
}

/// Runs `kernel` on `items` items; `ins` and `outs` follow the kernel's binding order.
pub fn run(
    kernel: &Kernel,
    ins: &[&[u32]],
    outs: &mut [&mut [u32]],
    items: usize,
) -> Result<(), BackendError> {
    match *kernel {
        Kernel::SkinVertices => {
            check_bones(kernel, ins[2], ins[3], items)?;
            let (points, normals) = outs.split_at_mut(1);
            skin_vertices(
                floats(ins[0]),
                floats(ins[1]),
                ins[2],
                floats(ins[3]),
                &mut floats_mut(points[0])[..4 * items],
                &mut floats_mut(normals[0])[..4 * items],
            );
        }
        Kernel::SkinSpheres => {
            check_bones(kernel, ins[1], ins[2], items)?;
            skin_spheres(
                floats(ins[0]),
                ins[1],
                floats(ins[2]),
                &mut floats_mut(outs[0])[..4 * items],
            );
        }
        Kernel::BoundClusters => {
            check_clusters(kernel, ins[1], ins[0].len() / 4, items)?;
            bound_clusters(
                floats(ins[0]),
                ins[1],
                &mut floats_mut(outs[0])[..4 * items],
            );
        }
        Kernel::AccumulateLog(params) => {
            let order = check_order(kernel, params.order)?;
            let clusters = params.clusters as usize;
            if ins[4].len() < 4 * clusters || ins[5].len() < 4 * clusters {
                return Err(invalid(
                    kernel,
                    format!("fewer than {clusters} clusters bound"),
                ));
            }
            check_clusters(kernel, ins[4], ins[3].len() / 4, clusters)?;
            let n = num_coeffs(order);
            let (log, stats) = outs.split_at_mut(1);
            accumulate_log(
                &params,
                order,
                [floats(ins[0]), floats(ins[1])],
                ins[2],
                floats(ins[3]),
                &ins[4][..4 * clusters],
                floats(&ins[5][..4 * clusters]),
                &mut floats_mut(log[0])[..n * items],
                &mut stats[0][..2 * items],
            );
        }
        Kernel::Exp { order, method } => {
            let order = check_order(kernel, order)?;
            let n = num_coeffs(order);
            exp_all(
                order,
                method,
                &floats(ins[0])[..n * items],
                &mut floats_mut(outs[0])[..n * items],
            );
        }
        Kernel::MultiplyFields { order, blockers } => {
            let order = check_order(kernel, order)?;
            let n = num_coeffs(order);
            let records = check_records(kernel, order, blockers as usize, ins[4], ins[5], ins[6])?;
            let (visibility, stats) = outs.split_at_mut(1);
            multiply_fields(
                order,
                [floats(ins[0]), floats(ins[1])],
                ins[2],
                &floats(ins[3])[..n * items],
                &records,
                floats(ins[5]),
                floats(ins[6]),
                &mut floats_mut(visibility[0])[..n * items],
                &mut stats[0][..2 * items],
            );
        }
        Kernel::GatherSources { order, sources } => {
            let order = check_order(kernel, order)?;
            let n = num_coeffs(order);
            let records = check_records(kernel, order, sources as usize, ins[3], ins[4], ins[5])?;
            gather_sources(
                order,
                [floats(ins[0]), floats(ins[1])],
                ins[2],
                &records,
                floats(ins[4]),
                floats(ins[5]),
                &mut floats_mut(outs[0])[..3 * n * items],
            );
        }
        Kernel::TurnTransfer { order } => {
            let order = check_order(kernel, order)?;
            let n = num_coeffs(order);
            let rotations = floats(ins[2]);
            if let Some(bad) = ins[1][..items]
                .iter()
                .find(|&&r| r != u32::MAX && r as usize + block_offset(order) > rotations.len())
            {
                return Err(invalid(
                    kernel,
                    format!("transfer rotation {bad} beyond the rotations"),
                ));
            }
            turn_transfer(
                order,
                &floats(ins[0])[..n * items],
                &ins[1][..items],
                rotations,
                &mut floats_mut(outs[0])[..n * items],
            );
        }
        Kernel::Shade {
            order,
            local_lights,
            transfer,
        } => {
            let order = check_order(kernel, order)?;
            let n = num_coeffs(order);
            if ins[3].len() < 3 * n {
                return Err(invalid(
                    kernel,
                    format!("light holds {} words, {} needed", ins[3].len(), 3 * n),
                ));
            }
            let local = local_lights.then(|| (floats(ins[4]), floats(ins[5])));
            let at = if local_lights { 6 } else { 4 };
            let baked = transfer.then(|| (ins[at], floats(ins[at + 1])));
            shade(
                order,
                &floats(ins[0])[..n * items],
                floats(ins[1]),
                floats(ins[2]),
                floats(&ins[3][..3 * n]),
                local,
                baked,
                &mut floats_mut(outs[0])[..4 * items],
            );
        }
    }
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
fn transform(m: &[f32], v: [f32; 4]) -> [f32; 4] {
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
            let m = &bones[16 * influence[k] as usize..][..16];
            each(w, m, transform(m, v));
        }
    }
}

fn skin_vertices(
    rest_points: &[f32],
    rest_normals: &[f32],
    influences: &[u32],
    bones: &[f32],
    points: &mut [f32],
    normals: &mut [f32],
) {
    points
        .par_chunks_mut(4)
        .zip(normals.par_chunks_mut(4))
        .enumerate()
        .for_each(|(i, (p, n))| {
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
        });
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

/// Whether a sphere (or bound) `(c, r)` seen from `p` with normal `n` is culled: too small
/// (`r < d sin(min_angle)`) or wholly below the tangent plane.
#[inline]
fn culled(offset: [f32; 3], dist: f32, r: f32, n: &[f32], params: &AccumulateParams) -> bool {
    r < dist * params.min_sin
        || (params.horizon && offset[0] * n[0] + offset[1] * n[1] + offset[2] * n[2] < -r)
}

#[allow(clippy::too_many_arguments)]
fn accumulate_log(
    params: &AccumulateParams,
    order: usize,
    [points, normals]: [&[f32]; 2],
    info: &[u32],
    spheres: &[f32],
    clusters: &[u32],
    bounds: &[f32],
    log: &mut [f32],
    stats: &mut [u32],
) {
    let n = num_coeffs(order);
    let table = &f32::tables(order).spheres;
    log.par_chunks_mut(n)
        .zip(stats.par_chunks_mut(2))
        .enumerate()
        .for_each(|(i, (out, stat))| {
            out.fill(0.0);
            stat.fill(0);
            let (object, flags) = (info[2 * i], info[2 * i + 1]);
            if flags & FLAG_RECEIVER == 0 {
                return;
            }
            let p = &points[4 * i..][..3];
            let normal = &normals[4 * i..][..3];
            let (mut accumulated, mut skipped) = (0u32, 0u32);
            for (c, bound) in clusters.chunks_exact(4).zip(bounds.chunks_exact(4)) {
                let (first, count, owner) = (c[0] as usize, c[1], c[2]);
                let own = owner == object;
                if own && flags & FLAG_SELF_SHADOW == 0 {
                    skipped += count;
                    continue;
                }
                let offset = [bound[0] - p[0], bound[1] - p[1], bound[2] - p[2]];
                let dist =
                    (offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]).sqrt();
                if dist > bound[3] && culled(offset, dist, bound[3], normal, params) {
                    skipped += count;
                    continue;
                }
                for s in spheres[4 * first..4 * (first + count as usize)].chunks_exact(4) {
                    let offset = [s[0] - p[0], s[1] - p[1], s[2] - p[2]];
                    let dist =
                        (offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2])
                            .sqrt();
                    let r = s[3];
                    if culled(offset, dist, r, normal, params)
                        || (own && dist < (1.0 + params.self_margin) * r)
                    {
                        skipped += 1;
                        continue;
                    }
                    add_sphere_log(order, table, offset, dist, r, out);
                    accumulated += 1;
                }
            }
            stat.copy_from_slice(&[accumulated, skipped]);
        });
}

/// Decodes and checks `count` field records against their sample and rotation buffers.
fn check_records(
    kernel: &Kernel,
    order: usize,
    count: usize,
    records: &[u32],
    samples: &[u32],
    rotations: &[u32],
) -> Result<Vec<FieldRecord>, BackendError> {
    if records.len() < FIELD_RECORD_WORDS * count {
        return Err(invalid(kernel, format!("fewer than {count} field records")));
    }
    let n = num_coeffs(order);
    let decoded: Vec<FieldRecord> = records[..FIELD_RECORD_WORDS * count]
        .chunks_exact(FIELD_RECORD_WORDS)
        .map(|r| FieldRecord::read(r, order))
        .collect();
    for r in &decoded {
        if r.layout.shells < 2
            || r.layout.face < 1
            || r.ocv_offset + r.texels(n) > samples.len()
            || r.rotation_offset + block_offset(order) > rotations.len()
        {
            return Err(invalid(
                kernel,
                "a field record points outside its buffers".into(),
            ));
        }
    }
    Ok(decoded)
}

/// A field record of `multiply_fields` and `gather_sources`, decoded.
struct FieldRecord {
    world_to_object: [f32; 12],
    bound: [f32; 4],
    layout: ShellLayout,
    scale: f32,
    ocv_offset: usize,
    rotation_offset: usize,
    object: u32,
    radiance: [f32; 3],
}

impl FieldRecord {
    fn read(words: &[u32], order: usize) -> Self {
        let f = |k: usize| f32::from_bits(words[k]);
        FieldRecord {
            world_to_object: std::array::from_fn(f),
            bound: [f(12), f(13), f(14), f(15)],
            layout: ShellLayout {
                order,
                center: [f(16) as f64, f(17) as f64, f(18) as f64],
                first: f(19) as f64,
                last: f(20) as f64,
                shells: words[22] as usize,
                face: words[23] as usize,
            },
            scale: f(21),
            ocv_offset: words[24] as usize,
            rotation_offset: words[25] as usize,
            object: words[26],
            radiance: [f(27), f(28), f(29)],
        }
    }

    fn texels(&self, n: usize) -> usize {
        self.layout.shells * 6 * self.layout.face * self.layout.face * n
    }

    /// Distance from `p` to the bound's center, and whether the bound is below the horizon.
    fn reach(&self, p: &[f32], normal: &[f32]) -> (f32, bool) {
        let d = [
            self.bound[0] - p[0],
            self.bound[1] - p[1],
            self.bound[2] - p[2],
        ];
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let below = d[0] * normal[0] + d[1] * normal[1] + d[2] * normal[2] < -self.bound[3];
        (dist, below)
    }

    /// The field at world point `p`, turned into the world frame, into `world[..n]`.
    fn world_value(
        &self,
        order: usize,
        p: &[f32],
        samples: &[f32],
        rotations: &[f32],
        world: &mut [f32],
    ) {
        let n = num_coeffs(order);
        let m = &self.world_to_object;
        let q: [f32; 3] = std::array::from_fn(|k| {
            m[4 * k] * p[0] + m[4 * k + 1] * p[1] + m[4 * k + 2] * p[2] + m[4 * k + 3]
        });
        let mut local = [0.0f32; 64];
        shell_lookup(
            &self.layout,
            &samples[self.ocv_offset..self.ocv_offset + self.texels(n)],
            q,
            &mut local,
        );
        apply_packed(
            order,
            &rotations[self.rotation_offset..],
            &local[..n],
            &mut world[..n],
        );
    }
}

#[allow(clippy::too_many_arguments)]
fn multiply_fields(
    order: usize,
    [points, normals]: [&[f32]; 2],
    info: &[u32],
    visibility: &[f32],
    records: &[FieldRecord],
    fields: &[f32],
    rotations: &[f32],
    out: &mut [f32],
    stats: &mut [u32],
) {
    let n = num_coeffs(order);
    out.par_chunks_mut(n)
        .zip(stats.par_chunks_mut(2))
        .enumerate()
        .for_each(|(i, (v, stat))| {
            v.copy_from_slice(&visibility[n * i..][..n]);
            stat.fill(0);
            let (object, flags) = (info[2 * i], info[2 * i + 1]);
            if flags & FLAG_RECEIVER == 0 {
                return;
            }
            let p = &points[4 * i..][..3];
            let normal = &normals[4 * i..][..3];
            let (mut world, mut product_out) = ([0.0f32; 64], [0.0f32; 64]);
            for r in records {
                if r.object == object {
                    continue;
                }
                let (dist, below) = r.reach(p, normal);
                if dist > r.layout.last as f32 * r.scale || below {
                    stat[1] += 1;
                    continue;
                }
                r.world_value(order, p, fields, rotations, &mut world);
                product(order, v, &world[..n], &mut product_out[..n]);
                v.copy_from_slice(&product_out[..n]);
                stat[0] += 1;
            }
        });
}

fn gather_sources(
    order: usize,
    [points, normals]: [&[f32]; 2],
    info: &[u32],
    records: &[FieldRecord],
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
                if r.object == object || below {
                    continue;
                }
                r.world_value(order, p, fields, rotations, &mut world);
                let outer = r.layout.last as f32 * r.scale;
                let falloff = if dist > outer {
                    (outer / dist).powi(2)
                } else {
                    1.0
                };
                for c in 0..3 {
                    let scale = falloff * r.radiance[c];
                    for (o, w) in light[c * n..(c + 1) * n].iter_mut().zip(&world[..n]) {
                        *o += scale * w;
                    }
                }
            }
        });
}

fn exp_all(order: usize, method: ExpMethod, log: &[f32], out: &mut [f32]) {
    let n = num_coeffs(order);
    out.par_chunks_mut(n)
        .zip(log.par_chunks(n))
        .for_each(|(v, f)| exp(order, f, method, v));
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

#[allow(clippy::too_many_arguments)]
fn shade(
    order: usize,
    visibility: &[f32],
    normals: &[f32],
    albedo: &[f32],
    light: &[f32],
    local: Option<(&[f32], &[f32])>,
    baked: Option<(&[u32], &[f32])>,
    out: &mut [f32],
) {
    let n = num_coeffs(order);
    let lobe: Vec<f32> = clamped_cosine(order).iter().map(|&c| c as f32).collect();
    let inv_pi = std::f32::consts::FRAC_1_PI;
    out.par_chunks_mut(4).enumerate().for_each(|(i, rgb)| {
        let normal = &normals[4 * i..][..3];
        let (mut cosine, mut weighted) = ([0.0f32; 64], [0.0f32; 64]);
        match baked {
            Some((info, transfer)) if info[2 * i + 1] & FLAG_BAKED_TRANSFER != 0 => {
                cosine[..n].copy_from_slice(&transfer[n * i..][..n]);
            }
            _ => rotate_zonal_to(order, &lobe, [normal[0], normal[1], normal[2]], &mut cosine),
        }
        product(
            order,
            &visibility[n * i..][..n],
            &cosine[..n],
            &mut weighted[..n],
        );
        let a = &albedo[4 * i..][..3];
        let dot = |l: &[f32]| -> f32 { l.iter().zip(&weighted[..n]).map(|(x, y)| x * y).sum() };
        for c in 0..3 {
            let mut incident = dot(&light[c * n..][..n]);
            if let Some((vertex_light, _)) = local {
                incident += dot(&vertex_light[(3 * i + c) * n..][..n]);
            }
            rgb[c] = a[c] * inv_pi * incident;
        }
        if let Some((_, emission)) = local {
            let e = &emission[4 * i..][..3];
            if e.iter().any(|x| *x > 0.0) {
                rgb[..3].copy_from_slice(e);
            }
        }
        rgb[3] = 0.0;
    });
}

/// Clip-space positions of `positions` (`w` ignored) under the column-major `m`.
pub fn to_clip(m: &[f32; 16], positions: &[[f32; 4]]) -> Vec<[f32; 4]> {
    positions
        .iter()
        .map(|p| transform(m, [p[0], p[1], p[2], 1.0]))
        .collect()
}
