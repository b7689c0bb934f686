//! The `multiply_fields` kernel (PSF): per receiver, the visibility times every nearby rigid
//! blocker's occlusion field, looked up at the receiver in the blocker's frame, turned into
//! the world and multiplied in (semantics: `kernel_contract::kernels`), in two builds:
//!
//! - the scalar path, receiver by receiver: the reference;
//! - the lanes path: 8 neighbouring receivers at once. The cull test and the field's shell
//!   lookup (logarithms, a cube-face texel, f64 weights) stay per lane; the band rotation
//!   (one per blocker, the same for every lane) and the SH product, which were most of the
//!   kernel's time, run on lanes through the generated product. Every lane computes the
//!   scalar operations in the scalar order, so the visibility is the same bit for bit (the
//!   conformance test `tests/tests/cpu_bits.rs` holds whole PSF frames to that).

use kernel_contract::kernels::FLAG_RECEIVER;
use rayon::prelude::*;
use sh_core::lanes::{Isa, LaneMath};
use sh_core::rotation::block_offset;
use sh_core::{num_coeffs, product};

use crate::kernels::Field;

/// One dispatch's inputs.
struct Inputs<'a> {
    order: usize,
    points: &'a [f32],
    normals: &'a [f32],
    info: &'a [u32],
    visibility: &'a [f32],
    records: &'a [Field<'a>],
    samples: &'a [f32],
    rotations: &'a [f32],
}

/// Lanes of the vectorised path.
const LANES: usize = 8;
/// Receivers per parallel task.
const RUN: usize = 64;

/// The kernel over every receiver, on `isa` (one this CPU has).
#[allow(clippy::too_many_arguments)]
pub(crate) fn multiply_fields(
    isa: Isa,
    order: usize,
    [points, normals]: [&[f32]; 2],
    info: &[u32],
    visibility: &[f32],
    records: &[Field<'_>],
    samples: &[f32],
    rotations: &[f32],
    out: &mut [f32],
    stats: &mut [u32],
) {
    isa.assert_available();
    let n = num_coeffs(order);
    let inputs = Inputs {
        order,
        points,
        normals,
        info,
        visibility,
        records,
        samples,
        rotations,
    };
    out.par_chunks_mut(n * RUN)
        .zip(stats.par_chunks_mut(2 * RUN))
        .enumerate()
        .for_each(|(run, (out, stats))| {
            for (g, (out, stats)) in out
                .chunks_mut(n * LANES)
                .zip(stats.chunks_mut(2 * LANES))
                .enumerate()
            {
                let first = run * RUN + g * LANES;
                let full = stats.len() == 2 * LANES;
                match isa {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: `isa.assert_available()` passed, and `isa` has lanes.
                    isa if isa.has_lanes() && full && (2..=6).contains(&order) => unsafe {
                        group_on(isa, &inputs, first, out, stats)
                    },
                    _ => {
                        for (k, (v, stat)) in out
                            .chunks_exact_mut(n)
                            .zip(stats.chunks_exact_mut(2))
                            .enumerate()
                        {
                            receiver_scalar(&inputs, first + k, v, stat);
                        }
                    }
                }
            }
        });
}

/// The reference: receiver `i`'s visibility times each field, one by one.
fn receiver_scalar(inputs: &Inputs<'_>, i: usize, v: &mut [f32], stat: &mut [u32]) {
    let (order, n) = (inputs.order, num_coeffs(inputs.order));
    v.copy_from_slice(&inputs.visibility[n * i..][..n]);
    stat.fill(0);
    let (object, flags) = (inputs.info[2 * i], inputs.info[2 * i + 1]);
    if flags & FLAG_RECEIVER == 0 {
        return;
    }
    let p = &inputs.points[4 * i..][..3];
    let normal = &inputs.normals[4 * i..][..3];
    let (mut world, mut product_out) = ([0.0f32; 64], [0.0f32; 64]);
    for r in inputs.records {
        if r.record.object == object {
            continue;
        }
        let (dist, below) = r.reach(p, normal);
        if dist > r.outer() || below {
            stat[1] += 1;
            continue;
        }
        r.world_value(order, p, inputs.samples, inputs.rotations, &mut world);
        product(order, v, &world[..n], &mut product_out[..n]);
        v.copy_from_slice(&product_out[..n]);
        stat[0] += 1;
    }
}

/// [`group_lanes`] at the order of `inputs` (2..=6).
#[inline(always)]
fn group_lanes_of<M: LaneMath<LANES>>(
    m: M,
    inputs: &Inputs<'_>,
    first: usize,
    out: &mut [f32],
    stats: &mut [u32],
) {
    match inputs.order {
        2 => group_lanes::<2, 4, _>(m, inputs, first, out, stats),
        3 => group_lanes::<3, 9, _>(m, inputs, first, out, stats),
        4 => group_lanes::<4, 16, _>(m, inputs, first, out, stats),
        5 => group_lanes::<5, 25, _>(m, inputs, first, out, stats),
        6 => group_lanes::<6, 36, _>(m, inputs, first, out, stats),
        _ => unreachable!("the lanes path runs orders 2..=6"),
    }
}

lanes_builds! {
    /// [`group_lanes_of`] on the instruction set `isa`.
    unsafe fn group_on(inputs: &Inputs<'_>, first: usize, out: &mut [f32], stats: &mut [u32]) => group_lanes_of
}

/// Receivers `first..first + 8` (see the module docs).
#[inline(always)]
fn group_lanes<const ORDER: usize, const COEFFS: usize, M: LaneMath<LANES>>(
    m: M,
    inputs: &Inputs<'_>,
    first: usize,
    out: &mut [f32],
    stats: &mut [u32],
) {
    let mut registers = [m.splat(0.0); COEFFS];
    m.load_rows(&inputs.visibility[COEFFS * first..], COEFFS, &mut registers);
    let mut v = registers.map(|r| m.store(r));
    let mut counts = [[0u32; 2]; LANES];
    let (mut objects, mut receivers) = ([0u32; LANES], 0u64);
    for (l, object) in objects.iter_mut().enumerate() {
        let i = first + l;
        *object = inputs.info[2 * i];
        receivers |= u64::from(inputs.info[2 * i + 1] & FLAG_RECEIVER != 0) << l;
    }
    // Per lane its field value in the object's frame, as rows of 64 for `load_rows`.
    let mut local = [[0.0f32; 64]; LANES];
    for r in inputs.records {
        let mut live = 0u64;
        for (l, (local, count)) in local.iter_mut().zip(&mut counts).enumerate() {
            if receivers >> l & 1 == 0 || r.record.object == objects[l] {
                continue;
            }
            let i = first + l;
            let p = &inputs.points[4 * i..][..3];
            let (dist, below) = r.reach(p, &inputs.normals[4 * i..][..3]);
            if dist > r.outer() || below {
                count[1] += 1;
                continue;
            }
            r.local_value(p, inputs.samples, local);
            count[0] += 1;
            live |= 1 << l;
        }
        if live == 0 {
            continue;
        }
        let mut f = [m.splat(0.0); COEFFS];
        m.load_rows(local.as_flattened(), 64, &mut f);
        let world = rotate::<ORDER, COEFFS, M>(m, r.rotation(inputs.rotations), &f);
        let mut turned = v;
        m.product(&v, &world.map(|w| m.store(w)), &mut turned);
        for (v, t) in v.iter_mut().zip(&turned) {
            *v = m.store(m.select(live, m.load(*t), m.load(*v)));
        }
    }
    m.store_rows(&v.map(|x| m.load(x)), out);
    for (s, c) in stats.chunks_exact_mut(2).zip(&counts) {
        s.copy_from_slice(c);
    }
}

/// `sh_core::rotation::apply_packed` on lanes: one rotation (`blocks`, packed band matrices)
/// applied to every lane of `f`, in the scalar code's order of operations.
#[inline(always)]
fn rotate<const ORDER: usize, const COEFFS: usize, M: LaneMath<LANES>>(
    m: M,
    blocks: &[f32],
    f: &[M::V; COEFFS],
) -> [M::V; COEFFS] {
    let blocks = &blocks[..block_offset(ORDER)];
    let mut out = [m.splat(0.0); COEFFS];
    out[0] = f[0];
    for l in 1..ORDER {
        let size = 2 * l + 1;
        let start = l * l;
        let block = &blocks[block_offset(l)..block_offset(l) + size * size];
        for (r, row) in block.chunks_exact(size).enumerate() {
            let mut acc = m.splat(0.0);
            for c in 0..size {
                acc += m.splat(row[c]) * f[start + c];
            }
            out[start + r] = acc;
        }
    }
    out
}
