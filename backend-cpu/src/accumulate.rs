//! The `accumulate_log` kernel: per receiver, every sphere's log visibility through the
//! overlap list (semantics: `kernel_contract::kernels`), in two builds of one algorithm:
//!
//! - the scalar path, receiver by receiver and sphere by sphere with [`sh_exp::spheres`]'s
//!   functions: the reference;
//! - the lanes path ([`sh_exp::lanes`]): 8 neighbouring receivers at once, one per lane. The
//!   group walks the cluster records once: each cluster's cull test for the 8 receivers, then
//!   each sphere of a live cluster culled, turned into 8 caps and offered to the 8 overlap
//!   lists, every step a vector operation; at the end the listed caps' logs are added slot by
//!   slot. It takes the scalar path's decisions bit for bit (which sphere is culled, what each
//!   list keeps; a test checks the pair counts) and sums in another order, so the log agrees
//!   to f32 rounding.
//!
//! The lanes path is written once over [`LaneMath`] and compiled per instruction set by
//! `#[target_feature]` wrappers; the backend picks one when it is made
//! ([`crate::CpuBackend::with_isa`], by default [`Isa::active`]; `PRT_CPU_ISA=scalar` forces
//! the reference). On AVX2 every lane operation is one instruction on an AVX register
//! ([`Avx2`]): the same body on [`Lanes`] loops compiled to 128-bit halves with shuffles and
//! spills (1M-receiver plane, order 4: 132 against 67 ms per frame).

use kernel_contract::kernels::{AccumulateParams, FLAG_RECEIVER, FLAG_SELF_SHADOW};
use rayon::prelude::*;
#[cfg(target_arch = "x86_64")]
use sh_core::avx2::Avx2;
use sh_core::lanes::{Isa, LaneMath, Lanes};
use sh_core::num_coeffs;
use sh_exp::lanes::{sphere_caps, LogSums, ReceiverLists, ALL_SLOTS_NEAR};
use sh_exp::overlap::CapList;
use sh_exp::spheres::{add_listed_caps, offer_sphere};
use sh_exp::tables::{HasTables, SphereLogTable};

/// Whether a sphere (or bound) `(c, r)` seen from `p` with normal `n` is culled: too small
/// (`r < d sin(min_angle)`) or wholly below the tangent plane.
#[inline(always)]
fn culled(offset: [f32; 3], dist: f32, r: f32, n: &[f32], params: &AccumulateParams) -> bool {
    r < dist * params.min_sin
        || (params.horizon && offset[0] * n[0] + offset[1] * n[1] + offset[2] * n[2] < -r)
}

/// [`culled`] in `N` lanes at once, as bits, in its order of operations.
#[inline(always)]
fn culled_lanes<const N: usize, M: LaneMath<N>>(
    m: M,
    offset: [M::V; 3],
    dist: M::V,
    r: M::V,
    n: [M::V; 3],
    params: &AccumulateParams,
) -> u64 {
    let mut culled = m.lt(r, dist * m.splat(params.min_sin));
    if params.horizon {
        let height = offset[0] * n[0] + offset[1] * n[1] + offset[2] * n[2];
        culled |= m.lt(height, -r);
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

/// `N` receivers' points, normals, objects and flags as lanes.
struct Group<const N: usize, M: LaneMath<N>> {
    m: M,
    p: [M::V; 3],
    normal: [M::V; 3],
    object: [u32; N],
    /// Lanes that are receivers (a group past the last receiver has fewer).
    receivers: u64,
    self_shadow: u64,
}

impl<const N: usize, M: LaneMath<N>> Group<N, M> {
    /// Receivers `first..first + count` (`count <= N`); lanes past them repeat the last
    /// (unused).
    #[inline(always)]
    fn new(m: M, inputs: &Inputs<'_>, first: usize, count: usize) -> Self {
        let mut soa = [[0.0f32; N]; 6];
        let (mut object, mut receivers, mut self_shadow) = ([0; N], 0, 0);
        for l in 0..N {
            let i = first + l.min(count - 1);
            for k in 0..3 {
                soa[k][l] = inputs.points[4 * i + k];
                soa[3 + k][l] = inputs.normals[4 * i + k];
            }
            object[l] = inputs.info[2 * i];
            let flags = inputs.info[2 * i + 1];
            if l < count && flags & FLAG_RECEIVER != 0 {
                receivers |= 1 << l;
            }
            self_shadow |= u64::from(flags & FLAG_SELF_SHADOW != 0) << l;
        }
        let [px, py, pz, nx, ny, nz] = soa.map(|row| m.load(Lanes(row)));
        Self {
            m,
            p: [px, py, pz],
            normal: [nx, ny, nz],
            object,
            receivers,
            self_shadow,
        }
    }

    /// The offsets from each receiver to the point `c` and their lengths.
    #[inline(always)]
    fn offsets(&self, c: &[f32]) -> ([M::V; 3], M::V) {
        let m = self.m;
        let offset = [
            m.splat(c[0]) - self.p[0],
            m.splat(c[1]) - self.p[1],
            m.splat(c[2]) - self.p[2],
        ];
        let dist = m.sqrt(offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]);
        (offset, dist)
    }
}

/// Per-lane pair counts `[accumulated, culled]`.
struct Counts<const N: usize>([[u32; N]; 2]);

impl<const N: usize> Counts<N> {
    #[inline(always)]
    fn add(&mut self, which: usize, lanes: u64, amount: u32) {
        for (l, c) in self.0[which].iter_mut().enumerate() {
            *c += (lanes >> l & 1) as u32 * amount;
        }
    }
}

/// The lanes path (see the module docs) for receivers `first..first + count` (`count <= N`):
/// the blockers walked once for the group, each step over the group's lanes. `lists` is
/// scratch the caller keeps between groups.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn group_lanes<const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneMath<N>>(
    m: M,
    inputs: &Inputs<'_>,
    first: usize,
    count: usize,
    lists: &mut ReceiverLists<N>,
    out: &mut [f32],
    stats: &mut [u32],
) {
    let group = Group::<N, M>::new(m, inputs, first, count);
    let (params, table, code) = (inputs.params, inputs.table, inputs.overlap);
    let mut sums = LogSums::<N, ORDER, COEFFS, M>::new(m);
    let mut counts = Counts::<N>([[0; N]; 2]);
    lists.clear();
    for (c, bound) in inputs
        .clusters
        .chunks_exact(4)
        .zip(inputs.bounds.chunks_exact(4))
    {
        let (first_sphere, spheres, owner) = (c[0] as usize, c[1], c[2]);
        let mut own = 0u64;
        for (l, &object) in group.object.iter().enumerate() {
            own |= u64::from(object == owner) << l;
        }
        // `Receiver::live_cluster` in every lane, in its order of operations.
        let mut live = group.receivers & !(own & !group.self_shadow);
        if live == 0 {
            counts.add(1, group.receivers, spheres);
            continue;
        }
        let (bound_offset, bound_dist) = group.offsets(bound);
        let bound_r = m.splat(bound[3]);
        let outside_bound = m.lt(bound_r, bound_dist);
        live &= !(culled_lanes(m, bound_offset, bound_dist, bound_r, group.normal, params)
            & outside_bound);
        counts.add(1, group.receivers & !live, spheres);
        if live == 0 {
            continue;
        }
        // A cluster of several spheres tests the listed caps against its bound first, and
        // its spheres skip the slots apart from it (an overlap list's tests grow with the
        // square of the caps a receiver sees: the crowd's receivers see hundreds).
        let near = if code >= 0.0 && spheres > 1 && lists.longest() > 0 {
            let bound_cap = sphere_caps(m, bound_offset, bound_dist, bound_r);
            lists.slots_near(m, &bound_cap, !outside_bound)
        } else {
            ALL_SLOTS_NEAR
        };
        let range = first_sphere..first_sphere + spheres as usize;
        for s in inputs.spheres[4 * range.start..4 * range.end].chunks_exact(4) {
            let (offset, dist) = group.offsets(s);
            let r = m.splat(s[3]);
            // `culled`, then the self margin, in their scalar order of operations.
            let mut skip = culled_lanes(m, offset, dist, r, group.normal, params);
            if own & live != 0 {
                skip |= own & m.lt(dist, m.splat(1.0 + params.self_margin) * r);
            }
            let kept = live & !skip;
            counts.add(1, live & skip, 1);
            counts.add(0, kept, 1);
            if kept == 0 || s[3] <= 0.0 {
                continue;
            }
            let inside = kept & m.lt(dist, r);
            if inside != 0 {
                sums.add_dc(table.inside_dc, inside);
            }
            let capped = kept & !inside;
            if capped == 0 {
                continue;
            }
            let caps = sphere_caps(m, offset, dist, r);
            let direct = if code < 0.0 {
                capped
            } else {
                lists.offer_near(m, &caps, capped, code, &near)
            };
            if direct != 0 {
                sums.add(table, &caps, direct);
            }
        }
    }
    if code >= 0.0 {
        lists.settle(m, code);
        lists.add_logs(table, &mut sums);
    }
    let sums = sums.lanes();
    for (l, (o, s)) in out
        .chunks_exact_mut(COEFFS)
        .zip(stats.chunks_exact_mut(2))
        .enumerate()
    {
        for (o, sum) in o.iter_mut().zip(&sums) {
            *o = sum.0[l];
        }
        s.copy_from_slice(&[counts.0[0][l], counts.0[1][l]]);
    }
}

/// The lanes path of order `order` for a group of at most `N` receivers (orders `2..=8`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn group_lanes_of<const N: usize, M: LaneMath<N>>(
    math: M,
    inputs: &Inputs<'_>,
    order: usize,
    first: usize,
    count: usize,
    lists: &mut ReceiverLists<N>,
    out: &mut [f32],
    stats: &mut [u32],
) {
    let args = (inputs, first, count, lists, &mut *out, &mut *stats);
    match order {
        2 => group_lanes::<N, 2, 4, M>(math, args.0, args.1, args.2, args.3, args.4, args.5),
        3 => group_lanes::<N, 3, 9, M>(math, args.0, args.1, args.2, args.3, args.4, args.5),
        4 => group_lanes::<N, 4, 16, M>(math, args.0, args.1, args.2, args.3, args.4, args.5),
        5 => group_lanes::<N, 5, 25, M>(math, args.0, args.1, args.2, args.3, args.4, args.5),
        6 => group_lanes::<N, 6, 36, M>(math, args.0, args.1, args.2, args.3, args.4, args.5),
        7 => group_lanes::<N, 7, 49, M>(math, args.0, args.1, args.2, args.3, args.4, args.5),
        8 => group_lanes::<N, 8, 64, M>(math, args.0, args.1, args.2, args.3, args.4, args.5),
        _ => receivers_scalar(inputs, order, first, out, stats),
    }
}

/// A run of receivers from `first` on the lanes path, groups of 8 (`math` computing the
/// lanes).
#[inline(always)]
fn receivers_lanes<M: LaneMath<8>>(
    math: M,
    inputs: &Inputs<'_>,
    order: usize,
    first: usize,
    out: &mut [f32],
    stats: &mut [u32],
) {
    let n = num_coeffs(order);
    let mut lists = ReceiverLists::<8>::default();
    for (g, (o, s)) in out
        .chunks_mut(8 * n)
        .zip(stats.chunks_mut(2 * 8))
        .enumerate()
    {
        let count = s.len() / 2;
        group_lanes_of(math, inputs, order, first + 8 * g, count, &mut lists, o, s);
    }
}

/// A run of receivers from `first` on the scalar path.
fn receivers_scalar(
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
        o.fill(0.0);
        s.copy_from_slice(&receiver_scalar(inputs, order, first + k, o));
    }
}

/// [`receivers_lanes`] compiled for AVX2 and FMA.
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
    receivers_lanes(avx2, inputs, order, first, out, stats)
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
            let first = run * RUN;
            match isa {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `isa.available()` was asserted: this CPU has AVX2 and FMA.
                Isa::Avx2 => unsafe { receivers_avx2(&inputs, order, first, out, stat) },
                _ => receivers_scalar(&inputs, order, first, out, stat),
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use sh_core::sampling::SplitMix64;
    use sh_exp::overlap::Overlap;

    /// A random scene: 61 receivers of 3 objects (some not receivers, some self-shadowing),
    /// clusters of 1..4 spheres owned by those objects (radius 0 and huge ones among them),
    /// and the cluster bounds.
    struct Case {
        points: Vec<f32>,
        normals: Vec<f32>,
        info: Vec<u32>,
        spheres: Vec<f32>,
        clusters: Vec<u32>,
        bounds: Vec<f32>,
    }

    fn case(rng: &mut SplitMix64, spread: f64) -> Case {
        let receivers = 61;
        let mut c = Case {
            points: vec![],
            normals: vec![],
            info: vec![],
            spheres: vec![],
            clusters: vec![],
            bounds: vec![],
        };
        for i in 0..receivers {
            // Neighbouring receivers, as a mesh's vertices are.
            let at = [0.05 * i as f64, rng.range(-0.1, 0.1), 0.0];
            c.points.extend(at.iter().map(|v| *v as f32).chain([1.0]));
            let n = rng.direction();
            let n = [0.3 * n[0], 0.3 * n[1], 1.0];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            c.normals
                .extend(n.iter().map(|v| (v / len) as f32).chain([0.0]));
            let flags = match rng.next_u64() % 5 {
                0 => 0,
                1 | 2 => FLAG_RECEIVER | FLAG_SELF_SHADOW,
                _ => FLAG_RECEIVER,
            };
            c.info.extend([(rng.next_u64() % 3) as u32, flags]);
        }
        let clusters = 1 + rng.next_u64() % 12;
        for _ in 0..clusters {
            let first = c.spheres.len() / 4;
            let count = 1 + rng.next_u64() % 4;
            let center = [
                rng.range(0.0, 3.0),
                spread * rng.range(-1.0, 1.0),
                rng.range(-0.3, 1.2),
            ];
            let mut bound = [center[0], center[1], center[2], 0.0];
            for _ in 0..count {
                let r = match rng.next_u64() % 9 {
                    0 => 0.0,
                    1 => 0.8,
                    _ => rng.range(0.02, 0.3),
                };
                let s = [
                    center[0] + spread * rng.range(-0.2, 0.2),
                    center[1] + spread * rng.range(-0.2, 0.2),
                    center[2] + spread * rng.range(-0.2, 0.2),
                ];
                let reach = ((s[0] - center[0]).powi(2)
                    + (s[1] - center[1]).powi(2)
                    + (s[2] - center[2]).powi(2))
                .sqrt()
                    + r;
                bound[3] = f64::max(bound[3], reach);
                c.spheres.extend([s[0], s[1], s[2], r].map(|v| v as f32));
            }
            c.clusters
                .extend([first as u32, count as u32, (rng.next_u64() % 3) as u32, 0]);
            c.bounds.extend(bound.map(|v| v as f32));
        }
        c
    }

    /// The lanes path against the scalar reference: the same pair counts, the log to f32
    /// rounding, at every order, every overlap mode, with and without the horizon.
    #[test]
    fn the_lanes_path_counts_as_the_scalar_path_and_sums_to_rounding() {
        if !Isa::Avx2.available() {
            panic!("this CPU has no AVX2: the lanes path cannot be compared");
        }
        let mut rng = SplitMix64::new(0xACC);
        for round in 0..60 {
            let order = 2 + round % 7;
            let c = case(&mut rng, [0.2, 1.0, 3.0][round % 3]);
            let overlap = [
                Overlap::Sum,
                Overlap::Contained,
                Overlap::DEFAULT,
                Overlap::Merge { tolerance: 0.5 },
            ][round % 4];
            let params = AccumulateParams {
                order: order as u32,
                clusters: (c.clusters.len() / 4) as u32,
                min_sin: [0.0, 0.05, 0.2][round % 3] as f32,
                self_margin: 0.1,
                horizon: round % 5 != 0,
                overlap,
            };
            let n = num_coeffs(order);
            let receivers = c.info.len() / 2;
            let run = |isa: Isa| {
                let (mut log, mut stats) = (vec![f32::NAN; n * receivers], vec![7; 2 * receivers]);
                accumulate_log(
                    isa,
                    &params,
                    order,
                    [&c.points, &c.normals],
                    &c.info,
                    &c.spheres,
                    &c.clusters,
                    &c.bounds,
                    &mut log,
                    &mut stats,
                );
                (log, stats)
            };
            let (want, want_stats) = run(Isa::Scalar);
            let (got, got_stats) = run(Isa::Avx2);
            assert_eq!(got_stats, want_stats, "round {round}: pair counts");
            for (i, (g, w)) in got.chunks(n).zip(want.chunks(n)).enumerate() {
                let size = w.iter().map(|v| v.abs()).fold(1.0f32, f32::max);
                for (a, b) in g.iter().zip(w) {
                    assert!(
                        (a - b).abs() <= 2e-5 * size,
                        "round {round}, receiver {i}: {a} against {b}"
                    );
                }
            }
        }
    }
}
