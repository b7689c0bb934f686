//! The `accumulate_log` kernel: per receiver, every sphere's log visibility through the
//! overlap list (semantics: `kernel_contract::kernels`), in two builds of one algorithm:
//!
//! - the scalar path, receiver by receiver and sphere by sphere with [`sh_exp::spheres`]'s
//!   functions: the reference;
//! - the lanes path ([`sh_exp::lanes`]): `N` neighbouring receivers at once, one per lane
//!   (8, or 16 with AVX-512). The group walks the cluster records once: each cluster's cull
//!   test for the `N` receivers, then each sphere of a live cluster culled, turned into `N`
//!   caps and offered to the `N` overlap lists, every step a vector operation; at the end
//!   the listed caps' logs are added slot by slot. It takes the scalar path's decisions bit for bit (which sphere is culled, what each
//!   list keeps; a test checks the pair counts) and sums in another order, so the log agrees
//!   to f32 rounding.
//!
//! The lanes path is written once over [`LaneMath`] and compiled per instruction set by
//! `#[target_feature]` wrappers (`lanes_builds!`); the backend picks one when it is made
//! ([`crate::CpuBackend::with_isa`], by default [`Isa::active`]; `PRT_CPU_ISA=scalar` forces
//! the reference). On AVX2 every lane operation is one instruction on an AVX register
//! ([`sh_core::avx2::Avx2`]): the same body on [`Lanes`] loops compiled to 128-bit halves
//! with shuffles and spills (1M-receiver plane, order 4: 132 against 67 ms per frame). With
//! AVX-512 ([`Isa::Avx512`]) the group is 16 receivers in 512-bit registers
//! ([`sh_core::avx512::Avx512`]): the group's scalar bookkeeping (its lane masks, the lists'
//! slot loop, the branches on "any lane", the pair counters) is paid once per 16, which
//! took the kernel from 0.88-0.94x of AVX2's median time (8 lanes in EVEX encodings) to
//! 0.72-0.88x on the 1M plane and from 0.86-0.92x to 0.73-0.79x on the crowd, on cores
//! that run a 512-bit operation in two halves ([`Isa::Avx512`] has the runs).

use kernel_contract::kernels::{AccumulateParams, FLAG_RECEIVER, FLAG_SELF_SHADOW};
use rayon::prelude::*;
use sh_core::lanes::{Isa, LaneMath};
use sh_core::num_coeffs;
use sh_exp::lanes::{sphere_caps, LogSums, NearSlots, ReceiverLists, ALL_SLOTS_NEAR};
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

/// The radius of cluster record `c`'s proxy sphere (bound `bound`): its scale times its
/// first sphere's radius, at most the bound's.
#[inline(always)]
fn proxy_radius(inputs: &Inputs<'_>, c: &[u32], bound: &[f32]) -> f32 {
    (f32::from_bits(c[3]) * inputs.spheres[4 * c[0] as usize + 3]).min(bound[3])
}

/// A sphere seen from a receiver: the offset to its center, that offset's length, its radius.
type SphereAt = ([f32; 3], f32, f32);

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
    owner_runs: &'a [OwnerRun],
}

/// Consecutive cluster records `first..end` (at least two) of one owner, and a sphere that
/// holds all their bounds: the lanes path tests the overlap lists against it once per group
/// ([`ReceiverLists::slots_near`]), and the owner's proxies and clusters test only the slots
/// it leaves. On the crowd a robot's clusters are a run of four to six, and a proxy (one cap)
/// was tested against every listed slot: those tests were a quarter of the kernel's profile,
/// and are a tenth with the owner's test (itself 7%). Slot tests counted (contact tests and
/// bound tests): the crowd's frame 0 (HYB order 4) 61.7 M without the owner's test, 38.4 M
/// with it; the default scene's first 3 frames 119.6 k and 121.3 k (its lists are short).
/// The crowd's accumulate stage, one thread, 955 against 907 ms per frame (means of 5
/// alternated runs, 4 faster).
#[derive(Clone, Copy, Debug)]
struct OwnerRun {
    first: usize,
    end: usize,
    bound: [f32; 4],
}

/// The runs of two or more consecutive cluster records with one owner whose bounds are
/// finite, each with a sphere holding their bounds (in f64 and rounded outward: it must hold
/// every f32 bound; the margin of [`ReceiverLists::slots_near`] covers the caps' rounding).
fn owner_runs(clusters: &[u32], bounds: &[f32]) -> Vec<OwnerRun> {
    let records: Vec<(u32, [f64; 4])> = clusters
        .chunks_exact(4)
        .zip(bounds.chunks_exact(4))
        .map(|(c, b)| (c[2], [0, 1, 2, 3].map(|k| f64::from(b[k]))))
        .collect();
    let mut runs = Vec::new();
    let mut first = 0;
    while first < records.len() {
        let owner = records[first].0;
        let end = first
            + records[first..]
                .iter()
                .take_while(|(o, _)| *o == owner)
                .count();
        let members = &records[first..end];
        let finite = members
            .iter()
            .all(|(_, b)| b.iter().all(|v| v.is_finite()) && b[3] >= 0.0);
        if end - first > 1 && finite {
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for (_, b) in members {
                for k in 0..3 {
                    lo[k] = lo[k].min(b[k] - b[3]);
                    hi[k] = hi[k].max(b[k] + b[3]);
                }
            }
            let center = [0, 1, 2].map(|k| (0.5 * (lo[k] + hi[k])) as f32);
            let radius = members
                .iter()
                .map(|(_, b)| {
                    let d = [0, 1, 2].map(|k| b[k] - f64::from(center[k]));
                    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() + b[3]
                })
                .fold(0.0, f64::max);
            let radius = ((radius * (1.0 + 1e-6)) as f32).next_up();
            runs.push(OwnerRun {
                first,
                end,
                bound: [center[0], center[1], center[2], radius],
            });
        }
        first = end;
    }
    runs
}

/// The owner run a group is walking and, once a cap of it was offered, the slots near its
/// bound.
#[derive(Default)]
struct OwnerNear {
    run: Option<OwnerRun>,
    near: Option<NearSlots>,
}

impl OwnerNear {
    /// The slots near the run's bound (tested once, when first asked for), `None` outside
    /// a run. Every cap offered while it is held must be inside the run's bound and offered
    /// through it or a set derived from it whose appends come back
    /// ([`NearSlots::add_appended`]). (Not a closure: a closure is compiled without the
    /// kernel's target features.)
    #[inline(always)]
    fn near<const N: usize, M: LaneMath<N>>(
        &mut self,
        m: M,
        group: &Group<N, M>,
        lists: &ReceiverLists<N>,
    ) -> Option<&mut NearSlots> {
        let run = self.run?;
        if self.near.is_none() {
            let (offset, dist) = group.offsets(&run.bound);
            let r = m.splat(run.bound[3]);
            let cap = sphere_caps(m, offset, dist, r);
            self.near = Some(lists.slots_near(m, &cap, !m.lt(r, dist)));
        }
        self.near.as_mut()
    }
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

    /// The spheres `(first, count, own)` of cluster record `c` with bound `bound` and, where
    /// the receiver sees the cluster by its proxy sphere (level of detail), that sphere
    /// `(offset, dist, radius)`; `None` when the whole cluster is culled. (Not a closure
    /// over the cluster loop: a closure is compiled without its caller's target features.)
    #[inline(always)]
    fn live_cluster(
        &self,
        inputs: &Inputs<'_>,
        c: &[u32],
        bound: &[f32],
    ) -> Option<((usize, usize, bool), Option<SphereAt>)> {
        let (first, count, owner) = (c[0] as usize, c[1] as usize, c[2]);
        let own = owner == self.object;
        if own && self.flags & FLAG_SELF_SHADOW == 0 {
            return None;
        }
        let p = self.p;
        let offset = [bound[0] - p[0], bound[1] - p[1], bound[2] - p[2]];
        let dist = (offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]).sqrt();
        if dist > bound[3] && culled(offset, dist, bound[3], self.normal, inputs.params) {
            return None;
        }
        let proxied =
            count > 1 && f32::from_bits(c[3]) > 0.0 && bound[3] < dist * inputs.params.lod_sin;
        let proxy = proxied.then(|| (offset, dist, proxy_radius(inputs, c, bound)));
        Some(((first, count, own), proxy))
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
    let mut caps = CapList::with_capacity(params.list_slots as usize);
    let mut offer = |offset, dist, r| {
        let (table, code) = (inputs.table, inputs.overlap);
        offer_sphere(order, table, offset, dist, r, code, &mut caps, &mut *out);
    };
    for (c, bound) in inputs
        .clusters
        .chunks_exact(4)
        .zip(inputs.bounds.chunks_exact(4))
    {
        let Some(((first, count, own), proxy)) = receiver.live_cluster(inputs, c, bound) else {
            counts[1] += c[1];
            continue;
        };
        if let Some((offset, dist, r)) = proxy {
            if culled(offset, dist, r, normal, params) {
                counts[1] += c[1];
            } else {
                offer(offset, dist, r);
                counts[0] += 1;
                counts[1] += c[1] - 1;
            }
            continue;
        }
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
            offer(offset, dist, r);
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
    /// The object of every lane, where they are all one (a group inside one mesh): one
    /// compare per cluster instead of one per lane (5% of the 1M plane's sum-mode kernel,
    /// measured against deriving the mask per cluster).
    uniform_object: Option<u32>,
    /// Lanes that are receivers (a group past the last receiver has fewer).
    receivers: u64,
    self_shadow: u64,
}

impl<const N: usize, M: LaneMath<N>> Group<N, M> {
    /// Receivers `first..first + count` (`count <= N`); lanes past them repeat the last
    /// (unused).
    #[inline(always)]
    fn new(m: M, inputs: &Inputs<'_>, first: usize, count: usize) -> Self {
        let (mut object, mut receivers, mut self_shadow) = ([0; N], 0, 0);
        for (l, object) in object.iter_mut().enumerate() {
            let i = first + l.min(count - 1);
            *object = inputs.info[2 * i];
            let flags = inputs.info[2 * i + 1];
            if l < count && flags & FLAG_RECEIVER != 0 {
                receivers |= 1 << l;
            }
            self_shadow |= u64::from(flags & FLAG_SELF_SHADOW != 0) << l;
        }
        let (mut p, mut normal) = ([m.splat(0.0); 3], [m.splat(0.0); 3]);
        load_records(m, inputs.points, first, count, &mut p);
        load_records(m, inputs.normals, first, count, &mut normal);
        let uniform_object = object.iter().all(|&o| o == object[0]).then_some(object[0]);
        Self {
            m,
            p,
            normal,
            object,
            uniform_object,
            receivers,
            self_shadow,
        }
    }

    /// The lanes whose receiver belongs to object `owner`.
    #[inline(always)]
    fn owned_by(&self, owner: u32) -> u64 {
        match self.uniform_object {
            // (Lanes past the receivers repeat the last: every lane's object is the same.)
            Some(object) => {
                if object == owner {
                    u64::MAX >> (64 - N)
                } else {
                    0
                }
            }
            None => {
                let mut own = 0u64;
                for (l, &object) in self.object.iter().enumerate() {
                    own |= u64::from(object == owner) << l;
                }
                own
            }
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

/// Bit `l` of a byte to bit 0 of byte `l`, for every byte.
const SPREAD: [u64; 256] = {
    let mut table = [0u64; 256];
    let mut bits = 0;
    while bits < 256 {
        let mut l = 0;
        while l < 8 {
            table[bits] |= ((bits as u64 >> l) & 1) << (8 * l);
            l += 1;
        }
        bits += 1;
    }
    table
};

/// Lane `l` of `out[k]` is value `k` of record `first + l` of `values` (records of 4 floats),
/// lanes past `count` repeating the last record: a full group by transposes where the
/// instruction set has them.
#[inline(always)]
fn load_records<const N: usize, M: LaneMath<N>>(
    m: M,
    values: &[f32],
    first: usize,
    count: usize,
    out: &mut [M::V; 3],
) {
    if count == N {
        m.load_rows(&values[4 * first..], 4, out);
    } else {
        let mut padded = [[0.0f32; 4]; N];
        for (l, record) in padded.iter_mut().enumerate() {
            let i = first + l.min(count - 1);
            record.copy_from_slice(&values[4 * i..][..4]);
        }
        m.load_rows(padded.as_flattened(), 4, out);
    }
}

/// Per-lane pair counts `[accumulated, culled]` of up to 16 lanes. A sphere's lane mask is
/// added as byte counters, 8 lanes to a word (its bits spread to bytes by a table), flushed
/// into the `u32` totals before a byte can overflow: a per-lane loop per sphere and mask cost
/// a twentieth of the kernel's time on the 1M-receiver plane.
struct Counts<const N: usize> {
    totals: [[u32; N]; 2],
    /// `bytes[which][w]`: lanes `8 w..8 w + 8`.
    bytes: [[u64; 2]; 2],
    /// Spheres added to `bytes` since the last flush (each adds at most 1 to a byte).
    pending: u32,
}

impl<const N: usize> Counts<N> {
    #[inline(always)]
    fn new() -> Self {
        const { assert!(N <= 16, "a byte per lane in two u64") };
        Self {
            totals: [[0; N]; 2],
            bytes: [[0; 2]; 2],
            pending: 0,
        }
    }

    /// Adds `amount` to counter `which` of every lane in `lanes` (once per cluster).
    #[inline(always)]
    fn add(&mut self, which: usize, lanes: u64, amount: u32) {
        if lanes == 0 {
            return;
        }
        for (l, c) in self.totals[which].iter_mut().enumerate() {
            *c += (lanes >> l & 1) as u32 * amount;
        }
    }

    /// Adds one sphere: 1 to the accumulated count of the lanes in `kept`, to the culled
    /// count of those in `culled`.
    #[inline(always)]
    fn add_sphere(&mut self, kept: u64, culled: u64) {
        for (bytes, lanes) in self.bytes.iter_mut().zip([kept, culled]) {
            bytes[0] += SPREAD[(lanes & 0xFF) as usize];
            if N > 8 {
                bytes[1] += SPREAD[(lanes >> 8 & 0xFF) as usize];
            }
        }
        self.pending += 1;
        if self.pending == u8::MAX as u32 {
            self.flush();
        }
    }

    /// The byte counters into the totals.
    #[inline(always)]
    fn flush(&mut self) {
        for (totals, bytes) in self.totals.iter_mut().zip(&mut self.bytes) {
            for (l, t) in totals.iter_mut().enumerate() {
                *t += (bytes[l / 8] >> (8 * (l % 8)) & 0xFF) as u32;
            }
            *bytes = [0; 2];
        }
        self.pending = 0;
    }

    /// The totals, `[accumulated, culled]` per lane.
    #[inline(always)]
    fn totals(mut self) -> [[u32; N]; 2] {
        self.flush();
        self.totals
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
    let mut sums = LogSums::<N, ORDER, COEFFS, M>::new(m, table);
    let mut counts = Counts::<N>::new();
    lists.clear();
    let mut runs = inputs.owner_runs.iter().peekable();
    let mut owner_near = OwnerNear::default();
    for (k, (c, bound)) in inputs
        .clusters
        .chunks_exact(4)
        .zip(inputs.bounds.chunks_exact(4))
        .enumerate()
    {
        if owner_near.run.is_some_and(|run| run.end == k) {
            owner_near = OwnerNear::default();
        }
        if let Some(&&run) = runs.peek() {
            if run.first == k {
                owner_near.run = Some(run);
                runs.next();
            }
        }
        let (first_sphere, spheres, owner) = (c[0] as usize, c[1], c[2]);
        let own = group.owned_by(owner);
        // `Receiver::live_cluster` in every lane, in its order of operations.
        let mut live = group.receivers & !(own & !group.self_shadow);
        if live == 0 {
            counts.add(1, group.receivers, spheres);
            continue;
        }
        let range = first_sphere..first_sphere + spheres as usize;
        // A cluster of one sphere that is its own bound (a ball): the sphere's cull test
        // below is the bound's, so the bound's is not repeated (the same lanes come out,
        // culled there instead of here; the pair counts are the same).
        let own_bound = spheres == 1 && inputs.spheres[4 * range.start..][..4] == bound[..4];
        let mut near = ALL_SLOTS_NEAR;
        // Whether `near` was made from the owner's slots (its appends then go back there).
        let mut derived = false;
        if !own_bound {
            let (bound_offset, bound_dist) = group.offsets(bound);
            let bound_r = m.splat(bound[3]);
            let outside_bound = m.lt(bound_r, bound_dist);
            live &= !(culled_lanes(m, bound_offset, bound_dist, bound_r, group.normal, params)
                & outside_bound);
            counts.add(1, group.receivers & !live, spheres);
            if live == 0 {
                continue;
            }
            // `Receiver::live_cluster`'s proxy: the lanes that see the cluster by it, one cap
            // tested against every slot, or those near its owner's bound (a test of the
            // slots against the cluster's own bound would cost as much as the cap's).
            let scale = f32::from_bits(c[3]);
            if spheres > 1 && scale > 0.0 {
                let lod = live & m.lt(bound_r, bound_dist * m.splat(params.lod_sin));
                if lod != 0 {
                    let radius = proxy_radius(inputs, c, bound);
                    let r = m.splat(radius);
                    let culled = culled_lanes(m, bound_offset, bound_dist, r, group.normal, params);
                    let skip = lod & culled;
                    let kept = lod & !skip;
                    counts.add_sphere(kept, skip);
                    counts.add(1, lod, spheres - 1);
                    if kept != 0 && radius > 0.0 {
                        let caps = sphere_caps(m, bound_offset, bound_dist, r);
                        let direct = if code < 0.0 {
                            kept
                        } else {
                            match owner_near.near(m, &group, lists) {
                                Some(near) => lists.offer_near(m, &caps, kept, code, near),
                                None => lists.offer(m, &caps, kept, code),
                            }
                        };
                        if direct != 0 {
                            sums.add(&caps, direct);
                        }
                    }
                    live &= !lod;
                    if live == 0 {
                        continue;
                    }
                }
            }
            // A cluster of several spheres tests the listed caps against its bound first (those
            // its owner's bound leaves), and its spheres skip the slots apart from it (an
            // overlap list's tests grow with the square of the caps a receiver sees: the
            // crowd's receivers see hundreds).
            if code >= 0.0 && spheres > 1 && lists.longest() > 0 {
                let bound_cap = sphere_caps(m, bound_offset, bound_dist, bound_r);
                near = match owner_near.near(m, &group, lists) {
                    Some(within) => {
                        derived = true;
                        lists.slots_near_within(m, &bound_cap, !outside_bound, within)
                    }
                    None => lists.slots_near(m, &bound_cap, !outside_bound),
                };
            }
        }
        // One sphere: its owner's slots (it is inside the owner's bound).
        if spheres == 1 && code >= 0.0 && lists.longest() > 0 {
            if let Some(within) = owner_near.near(m, &group, lists) {
                near = *within;
                derived = true;
            }
        }
        for s in inputs.spheres[4 * range.start..4 * range.end].chunks_exact(4) {
            let (offset, dist) = group.offsets(s);
            let r = m.splat(s[3]);
            // `culled`, then the self margin, in their scalar order of operations.
            let mut skip = culled_lanes(m, offset, dist, r, group.normal, params);
            if own & live != 0 {
                skip |= own & m.lt(dist, m.splat(1.0 + params.self_margin) * r);
            }
            let kept = live & !skip;
            counts.add_sphere(kept, live & skip);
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
                lists.offer_near(m, &caps, capped, code, &mut near)
            };
            if direct != 0 {
                sums.add(&caps, direct);
            }
        }
        // The slots this cluster's spheres were appended to, for the run's next caps.
        if derived {
            if let Some(within) = owner_near.near.as_mut() {
                within.add_appended(&near);
            }
        }
    }
    if code >= 0.0 {
        lists.settle(m, code);
        lists.add_logs(&mut sums);
    }
    let counts = counts.totals();
    for (l, s) in stats.chunks_exact_mut(2).enumerate() {
        s.copy_from_slice(&[counts[0][l], counts[1][l]]);
    }
    let sums = sums.registers();
    if count == N {
        m.store_rows(sums, out);
    } else {
        let sums = sums.map(|s| m.store(s));
        for (l, o) in out.chunks_exact_mut(COEFFS).enumerate() {
            for (o, sum) in o.iter_mut().zip(&sums) {
                *o = sum.0[l];
            }
        }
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

/// A run of receivers from `first` on the lanes path, groups of `N` (`math` computing the
/// lanes).
#[inline(always)]
fn receivers_lanes<const N: usize, M: LaneMath<N>>(
    math: M,
    inputs: &Inputs<'_>,
    order: usize,
    first: usize,
    out: &mut [f32],
    stats: &mut [u32],
) {
    let n = num_coeffs(order);
    let mut lists = ReceiverLists::<N>::with_capacity(inputs.params.list_slots as usize);
    for (g, (o, s)) in out
        .chunks_mut(N * n)
        .zip(stats.chunks_mut(2 * N))
        .enumerate()
    {
        let count = s.len() / 2;
        prefetch_receivers(inputs, first + N * (g + PREFETCH_GROUPS), N);
        group_lanes_of(math, inputs, order, first + N * g, count, &mut lists, o, s);
    }
}

/// Groups ahead whose receiver records [`prefetch_receivers`] asks for.
const PREFETCH_GROUPS: usize = 2;

/// Asks the cache for the point, normal and info records of receivers `first..first +
/// count` (those past the last are left out). The loads of a group's records were a seventh
/// of the kernel's samples on the 1M-receiver plane (32 MB of points and normals streamed
/// once a frame), a twenty-fifth with the records asked for two groups ahead: the kernel
/// at 0.92-0.97x of its time without (Zen 5, alternated in one process).
#[inline(always)]
fn prefetch_receivers(inputs: &Inputs<'_>, first: usize, count: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let end = (first + count).min(inputs.info.len() / 2);
        if first >= end {
            return;
        }
        let lines = |bytes: &[u8]| {
            for line in bytes.chunks(64) {
                // SAFETY: a prefetch reads nothing architecturally and never faults; the
                // address is inside `bytes` anyway.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(line.as_ptr().cast()) };
            }
        };
        lines(bytemuck::cast_slice(&inputs.points[4 * first..4 * end]));
        lines(bytemuck::cast_slice(&inputs.normals[4 * first..4 * end]));
        lines(bytemuck::cast_slice(&inputs.info[2 * first..2 * end]));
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

lanes_builds! {
    /// [`receivers_lanes`] on the instruction set `isa`.
    unsafe fn receivers_on(
        inputs: &Inputs<'_>,
        order: usize,
        first: usize,
        out: &mut [f32],
        stats: &mut [u32],
    ) => receivers_lanes, avx512 lanes 16
}

/// Receivers per parallel task (one call into the instruction-set wrapper, and one set of
/// overlap lists made, per run): with runs of 64 the lists' making (10 kB at 16 lanes) was a
/// tenth of the kernel on the 1M-receiver plane, where each receiver sees 8 spheres; runs of
/// 256 took it 0.85-0.94x of the time (1024: 0.96-1.0x of 256's, with fewer runs for small
/// scenes to balance over the threads).
const RUN: usize = 256;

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
    isa.assert_available();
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
        owner_runs: &owner_runs(clusters, bounds),
    };
    log.par_chunks_mut(n * RUN)
        .zip(stats.par_chunks_mut(2 * RUN))
        .enumerate()
        .for_each(|(run, (out, stat))| {
            let first = run * RUN;
            match isa {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `isa.assert_available()` passed, and `isa` has lanes.
                isa if isa.has_lanes() => unsafe {
                    receivers_on(isa, &inputs, order, first, out, stat)
                },
                _ => receivers_scalar(&inputs, order, first, out, stat),
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use sh_core::sampling::SplitMix64;
    use sh_exp::overlap::Overlap;

    /// A random scene: 61 receivers of 3 objects, or all of object 0 where `one_object`
    /// (some not receivers, some self-shadowing),
    /// clusters of 1..4 spheres owned by those objects (radius 0 and huge ones among them;
    /// in runs by owner where `by_owner`, as a scene's clusters come), and the cluster
    /// bounds.
    struct Case {
        points: Vec<f32>,
        normals: Vec<f32>,
        info: Vec<u32>,
        spheres: Vec<f32>,
        clusters: Vec<u32>,
        bounds: Vec<f32>,
    }

    fn case(rng: &mut SplitMix64, spread: f64, one_object: bool, by_owner: bool) -> Case {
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
            let object = if one_object { 0 } else { rng.next_u64() % 3 };
            c.info.extend([object as u32, flags]);
        }
        let clusters = 1 + rng.next_u64() % 12;
        // Where `by_owner`, an owner's clusters lie together (a character's do).
        let homes: Vec<[f64; 3]> = (0..3)
            .map(|_| {
                [
                    rng.range(0.0, 3.0),
                    spread * rng.range(-1.0, 1.0),
                    rng.range(-0.3, 1.2),
                ]
            })
            .collect();
        for _ in 0..clusters {
            let first = c.spheres.len() / 4;
            let count = 1 + rng.next_u64() % 4;
            let owner = (rng.next_u64() % 3) as u32;
            let center = if by_owner {
                let home = homes[owner as usize];
                [
                    home[0] + rng.range(-0.3, 0.3),
                    home[1] + spread * rng.range(-0.3, 0.3),
                    home[2] + rng.range(-0.3, 0.3),
                ]
            } else {
                [
                    rng.range(0.0, 3.0),
                    spread * rng.range(-1.0, 1.0),
                    rng.range(-0.3, 1.2),
                ]
            };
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
            // A proxy scale on two clusters in three (used where the bound is far enough;
            // large enough for the bound's radius to cap some proxies).
            let scale = match rng.next_u64() % 3 {
                0 => 0.0,
                _ => rng.range(0.5, 4.0) as f32,
            };
            c.clusters
                .extend([first as u32, count as u32, owner, scale.to_bits()]);
            c.bounds.extend(bound.map(|v| v as f32));
        }
        if by_owner {
            let mut records: Vec<([u32; 4], [f32; 4])> = c
                .clusters
                .chunks_exact(4)
                .zip(c.bounds.chunks_exact(4))
                .map(|(r, b)| (r.try_into().unwrap(), b.try_into().unwrap()))
                .collect();
            records.sort_by_key(|(r, _)| r[2]);
            c.clusters = records.iter().flat_map(|(r, _)| *r).collect();
            c.bounds = records.iter().flat_map(|(_, b)| *b).collect();
        }
        c
    }

    /// The byte counters against plain per-lane sums, past many flushes, with cluster-sized
    /// additions between spheres, for groups of 8 and of 16.
    #[test]
    fn pair_counts_survive_byte_overflow() {
        fn check<const N: usize>() {
            let mut rng = SplitMix64::new(0xC0);
            let every = u64::MAX >> (64 - N);
            let mut counts = Counts::<N>::new();
            let mut want = [[0u32; N]; 2];
            for step in 0..3000 {
                // Every lane kept for the first 600 spheres: a byte fills as fast as it can.
                let kept = if step < 600 {
                    every
                } else {
                    rng.next_u64() & every
                };
                let culled = rng.next_u64() & every;
                counts.add_sphere(kept, culled);
                for (which, bits) in [kept, culled].into_iter().enumerate() {
                    for (l, w) in want[which].iter_mut().enumerate() {
                        *w += (bits >> l & 1) as u32;
                    }
                }
                if step % 97 == 0 {
                    let lanes = rng.next_u64() & every;
                    counts.add(1, lanes, 300);
                    for (l, w) in want[1].iter_mut().enumerate() {
                        *w += (lanes >> l & 1) as u32 * 300;
                    }
                }
            }
            assert_eq!(counts.totals(), want, "{N} lanes");
        }
        check::<8>();
        check::<16>();
    }

    /// The lanes path against the scalar reference: the same pair counts, the log to f32
    /// rounding, at every order, every overlap mode, with and without the horizon and the
    /// level of detail.
    #[test]
    fn the_lanes_path_counts_as_the_scalar_path_and_sums_to_rounding() {
        let lanes = Isa::lanes_to_test();
        let mut rng = SplitMix64::new(0xACC);
        // Rounds where the level of detail changed the scalar path's pair counts.
        let mut proxied = 0;
        for round in 0..60 {
            let order = 2 + round % 7;
            let c = case(
                &mut rng,
                [0.2, 1.0, 3.0][round % 3],
                round % 4 == 1,
                round % 5 < 3,
            );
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
                lod_sin: [0.0, 0.3, 0.8][round / 3 % 3],
                self_margin: 0.1,
                horizon: round % 5 != 0,
                overlap,
                // Full lists too (rounds of many caps meet 3 and 8).
                list_slots: [32, 3, 8][round / 4 % 3],
            };
            let n = num_coeffs(order);
            let receivers = c.info.len() / 2;
            let run_with = |isa: Isa, params: &AccumulateParams| {
                let (mut log, mut stats) = (vec![f32::NAN; n * receivers], vec![7; 2 * receivers]);
                accumulate_log(
                    isa,
                    params,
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
            let run = |isa: Isa| run_with(isa, &params);
            let (want, want_stats) = run(Isa::Scalar);
            if params.lod_sin > 0.0 {
                let every_sphere = AccumulateParams {
                    lod_sin: 0.0,
                    ..params
                };
                let (_, stats) = run_with(Isa::Scalar, &every_sphere);
                proxied += usize::from(stats != want_stats);
            }
            for &isa in &lanes {
                let (got, got_stats) = run(isa);
                let name = isa.name();
                assert_eq!(got_stats, want_stats, "{name}, round {round}: pair counts");
                for (i, (g, w)) in got.chunks(n).zip(want.chunks(n)).enumerate() {
                    let size = w.iter().map(|v| v.abs()).fold(1.0f32, f32::max);
                    for (a, b) in g.iter().zip(w) {
                        assert!(
                            (a - b).abs() <= 2e-5 * size,
                            "{name}, round {round}, receiver {i}: {a} against {b}"
                        );
                    }
                }
            }
        }
        assert!(
            proxied >= 10,
            "the level of detail changed {proxied} rounds' counts"
        );
    }
}
