//! The `accumulate_log` kernel: per receiver, every sphere's log visibility through the
//! overlap list (semantics: `kernel_contract::kernels`), in two builds of one algorithm:
//!
//! - the scalar path, sphere by sphere with [`sh_exp::spheres`]'s functions: the reference;
//! - the lanes path ([`sh_exp::lanes`]): the cull tests of `N` cluster bounds at once, then
//!   the cull tests and caps of `N` spheres of the live clusters at once (across clusters:
//!   a bone's cluster often holds one or two), the overlap list tested `N` listed caps at a
//!   time, the logs added `N` caps at a time. It takes the scalar path's decisions bit for
//!   bit (which sphere is culled, what the list keeps) and sums in another order, so the log
//!   agrees to f32 rounding.
//!
//! The lanes path is compiled per instruction set by `#[target_feature]` wrappers; the
//! backend picks one when it is made ([`crate::CpuBackend::with_isa`], by default
//! [`Isa::active`]; `PRT_CPU_ISA=scalar` forces the reference). Lanes of 8 (AVX2): most
//! receivers list fewer than 16 caps, so 16 lanes would run half empty.

use kernel_contract::kernels::{AccumulateParams, FLAG_RECEIVER, FLAG_SELF_SHADOW};
use rayon::prelude::*;
#[cfg(target_arch = "x86_64")]
use sh_core::avx2::Avx2;
use sh_core::lanes::{Isa, LaneBasis, Lanes, Portable};
use sh_core::num_coeffs;
use sh_exp::lanes::{LaneCapList, LogBatch};
use sh_exp::overlap::{Cap, CapList};
use sh_exp::spheres::{add_listed_caps, offer_sphere};
use sh_exp::tables::{HasTables, SphereLogTable};

/// Whether a sphere (or bound) `(c, r)` seen from `p` with normal `n` is culled: too small
/// (`r < d sin(min_angle)`) or wholly below the tangent plane.
#[inline(always)]
fn culled(offset: [f32; 3], dist: f32, r: f32, n: &[f32], params: &AccumulateParams) -> bool {
    r < dist * params.min_sin
        || (params.horizon && offset[0] * n[0] + offset[1] * n[1] + offset[2] * n[2] < -r)
}

/// [`culled`] for `N` spheres (or bounds) at once, as bits, in its order of operations.
#[inline(always)]
fn culled_lanes<const N: usize>(
    offset: [Lanes<N>; 3],
    dist: Lanes<N>,
    r: Lanes<N>,
    n: &[f32],
    params: &AccumulateParams,
) -> u64 {
    let splat = Lanes::<N>::splat;
    let mut culled = r.lt(dist * splat(params.min_sin)).bits();
    if params.horizon {
        let height = offset[0] * splat(n[0]) + offset[1] * splat(n[1]) + offset[2] * splat(n[2]);
        culled |= height.lt(-r).bits();
    }
    culled
}

/// One dispatch's inputs.
struct Inputs<'a> {
    params: &'a AccumulateParams,
    points: &'a [f32],
    normals: &'a [f32],
    info: &'a [u32],
    spheres: &'a [f32],
    clusters: &'a [u32],
    bounds: &'a [f32],
    table: &'a SphereLogTable<f32>,
    overlap: f32,
}

/// A receiver: its point, normal, object and flags.
struct Receiver<'a> {
    p: &'a [f32],
    normal: &'a [f32],
    object: u32,
    flags: u32,
}

impl<'a> Receiver<'a> {
    #[inline(always)]
    fn new(inputs: &Inputs<'a>, i: usize) -> Self {
        Self {
            p: &inputs.points[4 * i..][..3],
            normal: &inputs.normals[4 * i..][..3],
            object: inputs.info[2 * i],
            flags: inputs.info[2 * i + 1],
        }
    }

    /// The spheres `(first, count, own)` of cluster record `c` with bound `bound`, or `None`
    /// when the whole cluster is culled. (Not a closure over the cluster loop: a closure is
    /// compiled without its caller's target features.)
    #[inline(always)]
    fn live_cluster(
        &self,
        params: &AccumulateParams,
        c: &[u32],
        bound: &[f32],
    ) -> Option<(usize, usize, bool)> {
        let (first, count, owner) = (c[0] as usize, c[1] as usize, c[2]);
        let own = owner == self.object;
        if own && self.flags & FLAG_SELF_SHADOW == 0 {
            return None;
        }
        let p = self.p;
        let offset = [bound[0] - p[0], bound[1] - p[1], bound[2] - p[2]];
        let dist = (offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]).sqrt();
        if dist > bound[3] && culled(offset, dist, bound[3], self.normal, params) {
            return None;
        }
        Some((first, count, own))
    }
}

/// The reference: sphere by sphere.
fn receiver_scalar(inputs: &Inputs<'_>, order: usize, i: usize, out: &mut [f32]) -> [u32; 2] {
    let receiver = Receiver::new(inputs, i);
    let mut counts = [0u32; 2];
    if receiver.flags & FLAG_RECEIVER == 0 {
        return counts;
    }
    let (p, normal, params) = (receiver.p, receiver.normal, inputs.params);
    let mut caps = CapList::default();
    for (c, bound) in inputs
        .clusters
        .chunks_exact(4)
        .zip(inputs.bounds.chunks_exact(4))
    {
        let Some((first, count, own)) = receiver.live_cluster(params, c, bound) else {
            counts[1] += c[1];
            continue;
        };
        for s in inputs.spheres[4 * first..4 * (first + count)].chunks_exact(4) {
            let offset = [s[0] - p[0], s[1] - p[1], s[2] - p[2]];
            let dist =
                (offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]).sqrt();
            let r = s[3];
            if culled(offset, dist, r, normal, params)
                || (own && dist < (1.0 + params.self_margin) * r)
            {
                counts[1] += 1;
                continue;
            }
            offer_sphere(
                order,
                inputs.table,
                offset,
                dist,
                r,
                inputs.overlap,
                &mut caps,
                out,
            );
            counts[0] += 1;
        }
    }
    add_listed_caps(order, inputs.table, &mut caps, inputs.overlap, out);
    counts
}

/// Spheres of live clusters waiting to be tested `N` at a time.
struct Pending<const N: usize> {
    spheres: [u32; N],
    /// Bit `l`: sphere `l` belongs to the receiver's own object.
    own: u64,
    len: usize,
}

/// A receiver's state on the lanes path.
struct LaneState<'a, const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneBasis<N>> {
    inputs: &'a Inputs<'a>,
    receiver: Receiver<'a>,
    list: LaneCapList,
    batch: LogBatch<N, ORDER, COEFFS, M>,
    counts: [u32; 2],
}

impl<const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneBasis<N>>
    LaneState<'_, N, ORDER, COEFFS, M>
{
    /// Tests the pending spheres in lanes and offers the caps of those kept, in order.
    #[inline(always)]
    fn run(&mut self, pending: &Pending<N>, out: &mut [f32]) {
        let (p, normal) = (self.receiver.p, self.receiver.normal);
        let (params, spheres) = (self.inputs.params, self.inputs.spheres);
        let (code, table) = (self.inputs.overlap, self.inputs.table);
        let splat = Lanes::<N>::splat;
        // Structure of arrays; lanes past the pending spheres repeat the first (unused).
        let mut soa = [[0.0f32; N]; 4];
        for l in 0..N {
            let s = 4 * pending.spheres[if l < pending.len { l } else { 0 }] as usize;
            let sphere = &spheres[s..s + 4];
            for (row, v) in soa.iter_mut().zip(sphere) {
                row[l] = *v;
            }
        }
        let [cx, cy, cz, r] = soa.map(Lanes);
        let offset = [cx - splat(p[0]), cy - splat(p[1]), cz - splat(p[2])];
        let dist = (offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]).sqrt();
        // `culled`, then the self margin, in their scalar order of operations.
        let mut skip = culled_lanes(offset, dist, r, normal, params);
        if pending.own != 0 {
            skip |= pending.own & dist.lt(splat(1.0 + params.self_margin) * r).bits();
        }
        // `Cap::of_sphere`, lane by lane the same operations.
        let inv = splat(1.0) / dist;
        let sin = (r * inv).min(splat(1.0));
        let cos = ((splat(1.0) - sin) * (splat(1.0) + sin))
            .max(splat(0.0))
            .sqrt();
        let axis = [offset[0] * inv, offset[1] * inv, offset[2] * inv];
        for l in 0..pending.len {
            if skip >> l & 1 != 0 {
                self.counts[1] += 1;
                continue;
            }
            self.counts[0] += 1;
            let (radius, d) = (r.0[l], dist.0[l]);
            if radius <= 0.0 {
                continue;
            }
            if d < radius {
                out[0] += table.inside_dc;
                continue;
            }
            let cap = Cap {
                axis: [axis[0].0[l], axis[1].0[l], axis[2].0[l]],
                cos: cos.0[l],
                sin: sin.0[l],
            };
            if code < 0.0 || !self.list.offer::<N>(cap, code) {
                self.batch.push(table, cap);
            }
        }
    }
}

/// The lanes path (see the module docs): the spheres of the live clusters, `N` at a time
/// across clusters (a bone's cluster often holds one or two).
#[inline(always)]
fn receiver_lanes<const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneBasis<N>>(
    math: M,
    inputs: &Inputs<'_>,
    i: usize,
    out: &mut [f32],
) -> [u32; 2] {
    let receiver = Receiver::new(inputs, i);
    if receiver.flags & FLAG_RECEIVER == 0 {
        return [0, 0];
    }
    let mut state = LaneState::<N, ORDER, COEFFS, M> {
        inputs,
        receiver,
        list: LaneCapList::default(),
        batch: LogBatch::new(math),
        counts: [0, 0],
    };
    let mut pending = Pending::<N> {
        spheres: [0; N],
        own: 0,
        len: 0,
    };
    let splat = Lanes::<N>::splat;
    let (p, normal, params) = (state.receiver.p, state.receiver.normal, inputs.params);
    let self_shadow = state.receiver.flags & FLAG_SELF_SHADOW != 0;
    for (records, bounds) in inputs
        .clusters
        .chunks(4 * N)
        .zip(inputs.bounds.chunks(4 * N))
    {
        // `Receiver::live_cluster` for `N` clusters at once, in its order of operations.
        let live = records.len() / 4;
        let mut soa = [[0.0f32; N]; 4];
        for l in 0..N {
            let at = 4 * if l < live { l } else { 0 };
            for (row, v) in soa.iter_mut().zip(&bounds[at..at + 4]) {
                row[l] = *v;
            }
        }
        let [bx, by, bz, br] = soa.map(Lanes);
        let offset = [bx - splat(p[0]), by - splat(p[1]), bz - splat(p[2])];
        let dist = (offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]).sqrt();
        let culled = culled_lanes(offset, dist, br, normal, params) & dist.gt(br).bits();
        for (l, c) in records.chunks_exact(4).enumerate() {
            let (first, count) = (c[0] as usize, c[1] as usize);
            let own = c[2] == state.receiver.object;
            if (own && !self_shadow) || culled >> l & 1 != 0 {
                state.counts[1] += c[1];
                continue;
            }
            for s in first..first + count {
                pending.spheres[pending.len] = s as u32;
                pending.own |= u64::from(own) << pending.len;
                pending.len += 1;
                if pending.len == N {
                    state.run(&pending, out);
                    (pending.len, pending.own) = (0, 0);
                }
            }
        }
    }
    if pending.len > 0 {
        state.run(&pending, out);
    }
    let code = inputs.overlap;
    if code >= 0.0 {
        state.list.add_settled(code, inputs.table, &mut state.batch);
    }
    state.batch.finish(inputs.table, out);
    state.counts
}

/// The lanes path of order `order`, lanes of `N` (orders `2..=8`).
#[inline(always)]
fn receiver_lanes_of<const N: usize, M: LaneBasis<N>>(
    math: M,
    inputs: &Inputs<'_>,
    order: usize,
    i: usize,
    out: &mut [f32],
) -> [u32; 2] {
    match order {
        2 => receiver_lanes::<N, 2, 4, M>(math, inputs, i, out),
        3 => receiver_lanes::<N, 3, 9, M>(math, inputs, i, out),
        4 => receiver_lanes::<N, 4, 16, M>(math, inputs, i, out),
        5 => receiver_lanes::<N, 5, 25, M>(math, inputs, i, out),
        6 => receiver_lanes::<N, 6, 36, M>(math, inputs, i, out),
        7 => receiver_lanes::<N, 7, 49, M>(math, inputs, i, out),
        8 => receiver_lanes::<N, 8, 64, M>(math, inputs, i, out),
        _ => receiver_scalar(inputs, order, i, out),
    }
}

/// A run of receivers from `first` on the lanes path (`lanes` evaluating its bases) or, with
/// `None`, the scalar one.
#[inline(always)]
fn receivers<M: LaneBasis<8>>(
    lanes: Option<M>,
    inputs: &Inputs<'_>,
    order: usize,
    first: usize,
    out: &mut [f32],
    stats: &mut [u32],
) {
    let n = num_coeffs(order);
    for (k, (o, s)) in out
        .chunks_exact_mut(n)
        .zip(stats.chunks_exact_mut(2))
        .enumerate()
    {
        let counts = match lanes {
            Some(math) => receiver_lanes_of::<8, M>(math, inputs, order, first + k, o),
            None => receiver_scalar(inputs, order, first + k, o),
        };
        s.copy_from_slice(&counts);
    }
}

/// [`receivers`] on the lanes path, compiled for AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn receivers_avx2(
    inputs: &Inputs<'_>,
    order: usize,
    first: usize,
    out: &mut [f32],
    stats: &mut [u32],
) {
    // SAFETY: this function is compiled for AVX2 and FMA and only called where they exist.
    let avx2 = unsafe { Avx2::new_unchecked() };
    receivers(Some(avx2), inputs, order, first, out, stats)
}

/// Receivers per parallel task (one call into the instruction-set wrapper per run).
const RUN: usize = 64;

/// The kernel over every receiver, on `isa` (one this CPU has).
#[allow(clippy::too_many_arguments)]
pub(crate) fn accumulate_log(
    isa: Isa,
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
    assert!(
        isa.available(),
        "{} is not available on this CPU",
        isa.name()
    );
    let n = num_coeffs(order);
    let inputs = Inputs {
        params,
        points,
        normals,
        info,
        spheres,
        clusters,
        bounds,
        table: &f32::tables(order).spheres,
        overlap: params.overlap.code() as f32,
    };
    log.par_chunks_mut(n * RUN)
        .zip(stats.par_chunks_mut(2 * RUN))
        .enumerate()
        .for_each(|(run, (out, stat))| {
            out.fill(0.0);
            let first = run * RUN;
            match isa {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `isa.available()` was asserted: this CPU has AVX2 and FMA.
                Isa::Avx2 => unsafe { receivers_avx2(&inputs, order, first, out, stat) },
                _ => receivers::<Portable>(None, &inputs, order, first, out, stat),
            }
        });
}
