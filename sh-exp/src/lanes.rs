//! The per-receiver step of SHEXP for `N` receivers at once (issue 19): what
//! [`crate::spheres`] does for one receiver, with lane `l` of every vector standing for
//! receiver `l`. One sphere seen from `N` neighbouring receivers is `N` caps ([`CapLanes`]);
//! the kernel walks the blockers once for the group, and every step is a vector operation over
//! the group.
//!
//! - [`ReceiverLists`] holds the `N` receivers' overlap lists ([`CapList`]) slot by slot: slot
//!   `j` of every list is one vector, so offering a sphere tests it against slot `j` of all
//!   `N` lists per instruction, merges included ([`absorb`](crate::overlap::absorb) with its
//!   branches as lane masks), and a lane stops at the first slot that absorbs its cap, as
//!   the scalar loop does. A cluster's spheres visit only the slots that may be near its
//!   bound ([`NearSlots`]). The lanes compute the scalar operations in their order, so every
//!   list, settled on lanes too, comes out bit for bit as [`CapList`]'s (tests hold them to
//!   that).
//! - [`LogSums`] adds the caps' logs: the half-angle by [`Lanes::atan2_first_quadrant`], the
//!   table's interpolation per lane, the basis by the generated code through a [`LaneBasis`](sh_core::lanes::LaneBasis)
//!   (AVX registers in the CPU backend's AVX2 kernel), and one running sum per receiver and
//!   coefficient, so no horizontal sum is needed. Sums in another order than the scalar
//!   path's: the log agrees to f32 rounding, not bit for bit.
//!
//! Why receivers in lanes and not caps: a receiver of the 1M-vertex plane sees 8 caps, most
//! receivers of a character fewer than 16, and lanes over one receiver's caps ran half empty
//! and paid a horizontal sum per coefficient and receiver (23 ns per pair there). Neighbouring
//! receivers see the same blockers, so their lanes are nearly all busy.
//!
//! The callers compile these per instruction set ([`sh_core::lanes::Isa`]) by inlining them
//! into `#[target_feature]` functions; everything here is `#[inline(always)]` for that.

use sh_core::lanes::{LaneMath, Lanes};
use sh_core::zonal::ZONAL_TO_FULL;

use crate::logexp::SQRT_4PI;
use crate::methods::ExpMethod;
use crate::overlap::{Cap, CapList, BOUND_MARGIN, MERGE_SLOTS, MERGE_TEST_MARGIN};
use crate::tables::{OlTable, SphereLogTable, OL_ENTRIES, OL_MAX_NORM, THETA_INTERVALS};

/// `N` caps: lane `l` is one blocker seen from receiver `l`, in registers `V`
/// ([`LaneMath::V`]) or in memory ([`Lanes`]).
#[derive(Clone, Copy, Debug)]
pub struct CapLanes<V> {
    /// Unit axes.
    pub axis: [V; 3],
    /// `cos` of the half-angles.
    pub cos: V,
    /// `sin` of the half-angles.
    pub sin: V,
}

/// [`Cap::of_sphere`] in every lane, operation for operation: the caps of spheres of `radius`
/// whose centers are `offset` (at length `dist`) from the receivers.
#[inline(always)]
pub fn sphere_caps<const N: usize, M: LaneMath<N>>(
    m: M,
    offset: [M::V; 3],
    dist: M::V,
    radius: M::V,
) -> CapLanes<M::V> {
    let one = m.splat(1.0);
    let inv = one / dist;
    let sin = m.min(radius * inv, one);
    let cos = m.sqrt(m.max((one - sin) * (one + sin), m.splat(0.0)));
    CapLanes {
        axis: [offset[0] * inv, offset[1] * inv, offset[2] * inv],
        cos,
        sin,
    }
}

/// `caps` in memory.
#[inline(always)]
fn stored<const N: usize, M: LaneMath<N>>(m: M, caps: &CapLanes<M::V>) -> CapLanes<Lanes<N>> {
    CapLanes {
        axis: caps.axis.map(|a| m.store(a)),
        cos: m.store(caps.cos),
        sin: m.store(caps.sin),
    }
}

impl<const N: usize> CapLanes<Lanes<N>> {
    /// To registers.
    #[inline(always)]
    pub fn load<M: LaneMath<N>>(&self, m: M) -> CapLanes<M::V> {
        CapLanes {
            axis: self.axis.map(|a| m.load(a)),
            cos: m.load(self.cos),
            sin: m.load(self.sin),
        }
    }

    /// Lane `l`'s cap.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> Cap<f32> {
        Cap {
            axis: [self.axis[0].0[l], self.axis[1].0[l], self.axis[2].0[l]],
            cos: self.cos.0[l],
            sin: self.sin.0[l],
        }
    }

    /// Sets lane `l` to `cap`.
    #[inline(always)]
    pub fn set_lane(&mut self, l: usize, cap: Cap<f32>) {
        for (a, v) in self.axis.iter_mut().zip(cap.axis) {
            a.0[l] = v;
        }
        self.cos.0[l] = cap.cos;
        self.sin.0[l] = cap.sin;
    }
}

/// The cosine of the angle between the axes of `a` and `b`, per lane, as
/// [`absorb`](crate::overlap::absorb) computes it (the dot product clamped to `[-1, 1]`).
#[inline(always)]
fn cos_separation<const N: usize, M: LaneMath<N>>(
    m: M,
    a: &CapLanes<M::V>,
    b: &CapLanes<M::V>,
) -> M::V {
    let dot = a.axis[0] * b.axis[0] + a.axis[1] * b.axis[1] + a.axis[2] * b.axis[2];
    m.clamp(dot, -1.0, 1.0)
}

/// [`absorb`](crate::overlap::absorb) of lane `l` of `cap` into lane `l` of `held` (one
/// listed cap), for every bit `l` of `lanes`: the lanes that absorbed, whose `held` is
/// updated (the others keep theirs). Every test and every value in `absorb`'s operations,
/// in its order, with its branches as masks (a NaN takes the branch it takes there), so each
/// lane comes out bit for bit as the scalar function's. On the crowd a third of the offered
/// caps merge into a listed one; lane by lane through the scalar function those merges took
/// a fifth to a quarter of the accumulate kernel's time (measured against this function).
#[inline(always)]
fn absorb_lanes<const N: usize, M: LaneMath<N>>(
    m: M,
    held: &mut CapLanes<M::V>,
    cap: &CapLanes<M::V>,
    code: f32,
    lanes: u64,
) -> u64 {
    let (zero, one) = (m.splat(0.0), m.splat(1.0));
    let cos_sep = cos_separation(m, held, cap);
    let cos_cos = held.cos * cap.cos;
    let sin_sin = held.sin * cap.sin;
    let inside = lanes & m.le(cos_cos + sin_sin, cos_sep);
    let replaced = inside & m.lt(held.sin, cap.sin);
    let cos_sum = cos_cos - sin_sin;
    // Not `lt` reversed: a NaN goes on to the merge, as in the scalar function.
    let overlapping = lanes & !inside & !m.le(cos_sep, cos_sum);
    let mut merged = 0;
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(code <= 0.0) && overlapping != 0 {
        let sin_sum = held.sin * cap.cos + held.cos * cap.sin;
        let sin_sep = m.sqrt(m.max((one - cos_sep) * (one + cos_sep), zero));
        let cos_twice = cos_sep * cos_sum - sin_sep * sin_sum;
        let sin_twice = sin_sep * cos_sum + cos_sep * sin_sum;
        let held_larger = m.lt(cap.sin, held.sin);
        let larger_sin = m.select(held_larger, held.sin, cap.sin);
        let larger_cos = m.select(held_larger, held.cos, cap.cos);
        // `merge_clearly_too_large`.
        let a = (one + m.splat(code)) * larger_sin * larger_sin;
        let q = one + larger_cos;
        let room = q - a;
        let clearly_too_large = m.lt(a, q)
            & m.lt(
                (cos_twice + one + m.splat(MERGE_TEST_MARGIN)) * q * q,
                m.splat(2.0) * room * room,
            );
        let candidates = overlapping & !m.le(sin_twice, zero) & !clearly_too_large;
        if candidates != 0 {
            let half = m.splat(0.5);
            let cos_t = m.sqrt(m.max(half * (one + cos_twice), zero));
            let sin_t = m.sqrt(m.max(half * (one - cos_twice), zero));
            let grown = sin_t * sin_t / (one + cos_t);
            let allowed = (one + m.splat(code)) * larger_sin * larger_sin / (one + larger_cos);
            merged = candidates & !m.lt(allowed, grown);
            if merged != 0 {
                let sin_along = sin_t * held.cos - cos_t * held.sin;
                let cos_along = cos_t * held.cos + sin_t * held.sin;
                let sin_rest = sin_sep * cos_along - cos_sep * sin_along;
                // (No closure: one is compiled without the kernel's target features.)
                let axis = [
                    sin_rest * held.axis[0] + sin_along * cap.axis[0],
                    sin_rest * held.axis[1] + sin_along * cap.axis[1],
                    sin_rest * held.axis[2] + sin_along * cap.axis[2],
                ];
                let norm = m.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
                let turned = merged & m.lt(m.splat(1e-12), norm);
                for (h, a) in held.axis.iter_mut().zip(axis) {
                    *h = m.select(turned, a / norm, *h);
                }
                held.cos = m.select(merged, cos_t, held.cos);
                held.sin = m.select(merged, sin_t, held.sin);
            }
        }
    }
    if replaced != 0 {
        for (h, c) in held.axis.iter_mut().zip(cap.axis) {
            *h = m.select(replaced, c, *h);
        }
        held.cos = m.select(replaced, cap.cos, held.cos);
        held.sin = m.select(replaced, cap.sin, held.sin);
    }
    inside | merged
}

/// Which slots of the lists a cluster's spheres are tested against
/// ([`ReceiverLists::slots_near`]; [`ALL_SLOTS_NEAR`]: all of them).
#[derive(Clone, Copy, Debug)]
pub struct NearSlots {
    /// Bit `l` of `lanes[j]`: receiver `l` tests its slot `j`.
    lanes: [u64; MERGE_SLOTS],
    /// Bit `j`: some lane may test slot `j` (its bit in `lanes[j]` is set and the slot is
    /// filled there, now or by an append while the cluster is offered). The offer visits
    /// only these slots: on the crowd five of the thirty slots an offer passes are near, and
    /// a loop over all thirty cost a tenth of the kernel's time.
    slots: u64,
}

impl NearSlots {
    /// Adds to `self` the slots that caps offered through `derived` (made from `self` by
    /// [`ReceiverLists::slots_near_within`]) were appended to, so that the caps offered
    /// through `self` afterwards test them.
    #[inline(always)]
    pub fn add_appended(&mut self, derived: &NearSlots) {
        // `derived`'s slots are `self`'s less those it dropped, plus its appends.
        self.slots |= derived.slots;
    }
}

/// Every slot near in every lane: [`ReceiverLists::offer`]'s test of all slots.
pub const ALL_SLOTS_NEAR: NearSlots = NearSlots {
    lanes: [u64::MAX; MERGE_SLOTS],
    slots: u64::MAX,
};

/// The overlap lists of `N` receivers, slot-major (see the module docs).
pub struct ReceiverLists<const N: usize> {
    slots: [CapLanes<Lanes<N>>; MERGE_SLOTS],
    /// Bit `l` of `filled[j]`: receiver `l` lists a cap in slot `j`.
    filled: [u64; MERGE_SLOTS],
    len: [usize; N],
    /// The longest list's length: slots past it are empty in every lane.
    longest: usize,
    /// Bit `l` of `modified[j]`: receiver `l`'s slot `j` absorbed a cap since its list was
    /// last tested pair by pair (by the offers, or the last pass of settling). Two listed
    /// caps neither of which changed since a test found them apart are apart still, so
    /// settling tests only the pairs with a modified cap: the same decisions as
    /// [`CapList::settle`]'s every pair (on the crowd, testing every pair was 29% of the
    /// accumulate kernel's profile). Zero in every slot a lane does not fill; a list with no
    /// modified slot absorbed no cap, and settling it changes nothing.
    modified: [u64; MERGE_SLOTS],
    /// Caps a list holds at most ([`CapList::with_capacity`]).
    capacity: usize,
}

impl<const N: usize> Default for ReceiverLists<N> {
    fn default() -> Self {
        let empty = CapLanes {
            axis: [Lanes::splat(0.0); 3],
            cos: Lanes::splat(1.0),
            sin: Lanes::splat(0.0),
        };
        Self {
            slots: [empty; MERGE_SLOTS],
            filled: [0; MERGE_SLOTS],
            len: [0; N],
            longest: 0,
            modified: [0; MERGE_SLOTS],
            capacity: MERGE_SLOTS,
        }
    }
}

impl<const N: usize> ReceiverLists<N> {
    /// Empty lists that hold at most `slots` caps each, as [`CapList::with_capacity`].
    ///
    /// # Panics
    /// If `slots` is outside `1..=MERGE_SLOTS`.
    pub fn with_capacity(slots: usize) -> Self {
        Self {
            capacity: crate::overlap::checked_capacity(slots),
            ..Self::default()
        }
    }

    /// The longest list's length.
    #[inline(always)]
    pub fn longest(&self) -> usize {
        self.longest
    }

    /// Empties every list (the slots' old values stay, unread, for the next group).
    #[inline(always)]
    pub fn clear(&mut self) {
        self.filled[..self.longest].fill(0);
        self.modified[..self.longest].fill(0);
        self.len = [0; N];
        self.longest = 0;
    }

    /// Offers lane `l` of `caps` to receiver `l`'s list for every bit `l` of `lanes`, as
    /// [`CapList::offer`] (`code` from [`crate::overlap::Overlap::code`], at least 0). Returns
    /// the lanes whose list was full: their caller adds those caps' logs itself.
    #[inline(always)]
    pub fn offer<M: LaneMath<N>>(
        &mut self,
        m: M,
        caps: &CapLanes<M::V>,
        lanes: u64,
        code: f32,
    ) -> u64 {
        let mut all = ALL_SLOTS_NEAR;
        self.offer_near(m, caps, lanes, code, &mut all)
    }

    /// [`ReceiverLists::offer`] that tests lane `l` only against the slots that `near`
    /// ([`ReceiverLists::slots_near`]) leaves it: the others must be apart from the cap, so
    /// skipping them changes no decision. The slots the cap is appended to join `near`
    /// (pass the same `near` for every sphere of the cluster).
    #[inline(always)]
    pub fn offer_near<M: LaneMath<N>>(
        &mut self,
        m: M,
        caps: &CapLanes<M::V>,
        lanes: u64,
        code: f32,
        near: &mut NearSlots,
    ) -> u64 {
        const { assert!(N <= 64 && MERGE_SLOTS < 64) };
        let mut offering = lanes;
        // First every candidate slot's contact test, without a branch between slots: the
        // lanes where the listed cap and the offered one are apart (`cos_sep < cos_sum`,
        // so `absorb` finds neither containment nor overlap there) need no ordered test.
        // On the crowd a receiver's full list meets mostly caps apart from its own.
        let mut touching = [0u64; MERGE_SLOTS];
        let mut slots = 0u64;
        let mut candidates = near.slots & !(u64::MAX << self.longest);
        while candidates != 0 {
            let j = candidates.trailing_zeros() as usize;
            candidates &= candidates - 1;
            let held = self.slots[j].load(m);
            let cos_sep = cos_separation(m, &held, caps);
            let cos_sum = held.cos * caps.cos - held.sin * caps.sin;
            touching[j] = offering & self.filled[j] & near.lanes[j] & !m.lt(cos_sep, cos_sum);
            slots |= u64::from(touching[j] != 0) << j;
        }
        while slots != 0 {
            let j = slots.trailing_zeros() as usize;
            slots &= slots - 1;
            let live = offering & touching[j];
            if live == 0 {
                continue;
            }
            let absorbed = self.absorb_into(m, j, caps, live, code);
            self.modified[j] |= absorbed;
            offering &= !absorbed;
            if offering == 0 {
                return 0;
            }
        }
        // Appends: one blend where every offering list has the same length (neighbouring
        // receivers usually do), else lane by lane.
        let j = self.len[offering.trailing_zeros() as usize];
        let same = self.filled[j.min(self.capacity - 1)] & offering == 0
            && (j == 0 || self.filled[j - 1] & offering == offering);
        if same {
            // (A full list fails `same`: its slot `capacity - 1` is filled.)
            near.slots |= 1 << j;
            if offering == u64::MAX >> (64 - N) {
                // Every lane: plain stores. (A blend with the slot's old value becomes a
                // masked store, which the next offer's load of the slot waits for.)
                self.slots[j] = stored(m, caps);
                self.filled[j] = offering;
                self.len = [j + 1; N];
                self.longest = self.longest.max(j + 1);
                return 0;
            }
            let held = self.slots[j].load(m);
            // (No closure here or below: a closure is compiled without the kernel's target
            // features, and intrinsics in it become calls.)
            let merged = CapLanes {
                axis: [
                    m.select(offering, caps.axis[0], held.axis[0]),
                    m.select(offering, caps.axis[1], held.axis[1]),
                    m.select(offering, caps.axis[2], held.axis[2]),
                ],
                cos: m.select(offering, caps.cos, held.cos),
                sin: m.select(offering, caps.sin, held.sin),
            };
            self.slots[j] = stored(m, &merged);
            self.filled[j] |= offering;
            for (l, len) in self.len.iter_mut().enumerate() {
                *len += (offering >> l & 1) as usize;
            }
            self.longest = self.longest.max(j + 1);
            return 0;
        }
        let caps = stored(m, caps);
        let mut full = 0;
        while offering != 0 {
            let l = offering.trailing_zeros() as usize;
            offering &= offering - 1;
            let j = self.len[l];
            if j == self.capacity {
                full |= 1 << l;
                continue;
            }
            self.slots[j].set_lane(l, caps.lane(l));
            self.filled[j] |= 1 << l;
            near.slots |= 1 << j;
            self.len[l] = j + 1;
            self.longest = self.longest.max(j + 1);
        }
        full
    }

    /// Per slot, the lanes whose listed cap may touch a cap inside `bound` (the cap of a
    /// cluster's bounding sphere, lane `l` seen from receiver `l`; `inside` the lanes whose
    /// receiver is within it, where every slot counts): a slot whose cap is apart from
    /// `bound` by more than [`BOUND_MARGIN`] in the cosine of the gap is apart from every
    /// cap within `bound`, with room to spare for f32 rounding, so `absorb` would pass it
    /// by. Slots empty in a lane count as near there (caps appended later, from the same
    /// cluster, are tested).
    #[inline(always)]
    pub fn slots_near<M: LaneMath<N>>(
        &self,
        m: M,
        bound: &CapLanes<M::V>,
        inside: u64,
    ) -> NearSlots {
        self.slots_near_within(m, bound, inside, &ALL_SLOTS_NEAR)
    }

    /// [`ReceiverLists::slots_near`] of a `bound` inside the bound `within` was computed
    /// for (a cluster's bound inside its owner's): only the slots `within` leaves are
    /// tested, and a lane keeps a slot only where `within` does. Since `within` was made,
    /// every cap offered through it or through a set derived from it was inside its bound,
    /// so a listed cap it found apart absorbed none of them and is apart still. The slots
    /// the caps of `bound` are appended to must go back into `within` afterwards
    /// ([`NearSlots::add_appended`]) when more caps inside it follow.
    #[inline(always)]
    pub fn slots_near_within<M: LaneMath<N>>(
        &self,
        m: M,
        bound: &CapLanes<M::V>,
        inside: u64,
        within: &NearSlots,
    ) -> NearSlots {
        let mut near = *within;
        let mut candidates = within.slots & !(u64::MAX << self.longest);
        while candidates != 0 {
            let j = candidates.trailing_zeros() as usize;
            candidates &= candidates - 1;
            let held = self.slots[j].load(m);
            let cos_sep = cos_separation(m, &held, bound);
            let cos_sum = held.cos * bound.cos - held.sin * bound.sin;
            let apart = m.lt(cos_sep + m.splat(BOUND_MARGIN), cos_sum);
            // A lane's empty slot may be filled by a cap of the cluster: near (the offer
            // that fills it adds the slot to `near.slots`).
            near.lanes[j] = within.lanes[j] & (!apart | inside | !self.filled[j]);
            if near.lanes[j] & self.filled[j] == 0 {
                near.slots &= !(1 << j);
            }
        }
        near
    }

    /// Receiver `l`'s list as a [`CapList`] (unsettled).
    pub fn list(&self, l: usize) -> CapList<f32> {
        let mut list = CapList::with_capacity(self.capacity);
        for slot in &self.slots[..self.len[l]] {
            list.push(slot.lane(l));
        }
        list.absorbed = self.absorbed() >> l & 1 != 0;
        list
    }

    /// `absorb` of lane `l` of `caps` into slot `j` of list `l`, for every bit `l` of
    /// `live` ([`absorb_lanes`]): the lanes that absorbed.
    #[inline(always)]
    fn absorb_into<M: LaneMath<N>>(
        &mut self,
        m: M,
        j: usize,
        caps: &CapLanes<M::V>,
        live: u64,
        code: f32,
    ) -> u64 {
        let mut held = self.slots[j].load(m);
        let absorbed = absorb_lanes(m, &mut held, caps, code, live);
        if absorbed != 0 {
            self.slots[j] = stored(m, &held);
        }
        absorbed
    }

    /// Settles every list that absorbed a cap, as [`CapList::settle`] does, on lanes: pass
    /// after pass, each listed cap (the same slot in every list at once) is offered to the
    /// caps kept before it in its list, through the lanes' tests, where one of the two was
    /// modified since they were last tested (`modified`); a list whose length fell goes on
    /// to another pass. Every list comes out bit for bit as [`CapList::settle`]'s.
    #[inline(always)]
    pub fn settle<M: LaneMath<N>>(&mut self, m: M, code: f32) {
        let mut lanes = self.absorbed();
        while lanes != 0 {
            // `kept[j]`: the lanes whose settled prefix reaches past slot `j`; by position in
            // that prefix, the lanes whose kept cap there was modified before this pass
            // (`modified_before`) or in it (`modified_now`).
            let mut kept = [0u64; MERGE_SLOTS];
            let mut modified_before = [0u64; MERGE_SLOTS];
            let mut modified_now = [0u64; MERGE_SLOTS];
            let mut kept_len = [0usize; N];
            let mut fell = 0u64;
            for read in 0..self.longest {
                let active = lanes & self.filled[read];
                if active == 0 {
                    continue;
                }
                // A modified cap is tested against every kept one, an unchanged one only
                // against the modified (the caps kept before it are a subset of those listed
                // before it when it was last tested, and those pairs were found apart).
                let read_modified = self.modified[read] & active;
                // (The slot is read before any write: every write goes to a slot at most
                // `read`, and a lane writes slot `read` only with what it read there.)
                let cap = self.slots[read];
                let registers = cap.load(m);
                let mut offering = active;
                for j in 0..read {
                    let live =
                        offering & kept[j] & (read_modified | modified_before[j] | modified_now[j]);
                    if live == 0 {
                        continue;
                    }
                    let absorbed = self.absorb_into(m, j, &registers, live, code);
                    modified_now[j] |= absorbed;
                    offering &= !absorbed;
                    if offering == 0 {
                        break;
                    }
                }
                fell |= active & !offering;
                while offering != 0 {
                    let l = offering.trailing_zeros() as usize;
                    offering &= offering - 1;
                    let to = kept_len[l];
                    if to != read {
                        self.slots[to].set_lane(l, cap.lane(l));
                    }
                    kept[to] |= 1 << l;
                    modified_before[to] |= read_modified & 1 << l;
                    kept_len[l] = to + 1;
                }
            }
            for l in (0..N).filter(|&l| lanes >> l & 1 != 0) {
                for filled in &mut self.filled[kept_len[l]..self.len[l]] {
                    *filled &= !(1 << l);
                }
                self.len[l] = kept_len[l];
            }
            // Every pair of a list has now been tested with its caps as they are, but those
            // a cap absorbed into in this pass (a list that kept its length absorbed none).
            for (modified, now) in self.modified[..self.longest].iter_mut().zip(modified_now) {
                *modified = *modified & !lanes | now & lanes;
            }
            lanes = fell;
        }
    }

    /// The lanes whose list absorbed a cap since it was last settled.
    #[inline(always)]
    fn absorbed(&self) -> u64 {
        self.modified[..self.longest]
            .iter()
            .fold(0, |any, &m| any | m)
    }

    /// Adds the log of every listed cap into `sums` (settle first).
    #[inline(always)]
    pub fn add_logs<const ORDER: usize, const COEFFS: usize, M: LaneMath<N>>(
        &self,
        sums: &mut LogSums<'_, N, ORDER, COEFFS, M>,
    ) {
        for (slot, &filled) in self.slots[..self.longest].iter().zip(&self.filled) {
            if filled != 0 {
                let caps = slot.load(sums.math);
                sums.add(&caps, filled);
            }
        }
    }
}

/// Caps whose logs [`LogSums`] computes together: one cap's log is a chain of dependent
/// steps (half-angle, table row, gather, basis, sums) longer than the CPU's out-of-order
/// window reaches, so one cap at a time waited on its own latency (about 200 cycles per 8
/// receivers and sphere on the 1M-receiver plane at order 4); four chains side by side fill
/// the wait (that plane, one thread, sum mode: order 4 1.45x, order 5 1.2x, order 6 1.05x
/// faster than one at a time).
pub const LOG_BATCH: usize = 4;

/// The log sums of `N` receivers (see the module docs). `ORDER` in `2..=8` and
/// `COEFFS = ORDER * ORDER` (stable Rust cannot size an array by `ORDER * ORDER`;
/// [`LogSums::new`] checks it). Caps are added in batches of [`LOG_BATCH`] (queued until
/// a batch is full or the sums are read), each receiver's sum in the order the caps came.
pub struct LogSums<'a, const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneMath<N>> {
    math: M,
    table: &'a SphereLogTable<f32>,
    sums: [M::V; COEFFS],
    queue: [CapLanes<M::V>; LOG_BATCH],
    queue_lanes: [u64; LOG_BATCH],
    queued: usize,
}

impl<'a, const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneMath<N>>
    LogSums<'a, N, ORDER, COEFFS, M>
{
    /// Zero sums of logs from `table` (of order `ORDER`), whose lanes `math` computes.
    #[inline(always)]
    pub fn new(math: M, table: &'a SphereLogTable<f32>) -> Self {
        assert!(COEFFS == ORDER * ORDER && (2..=8).contains(&ORDER));
        assert_eq!(table.order, ORDER, "a sphere table of another order");
        let (zero, one) = (math.splat(0.0), math.splat(1.0));
        let empty = CapLanes {
            axis: [zero, zero, one],
            cos: one,
            sin: zero,
        };
        Self {
            math,
            table,
            sums: [zero; COEFFS],
            queue: [empty; LOG_BATCH],
            queue_lanes: [0; LOG_BATCH],
            queued: 0,
        }
    }

    /// Adds `value` to the DC of the receivers of `lanes` (the log of total occlusion).
    #[inline(always)]
    pub fn add_dc(&mut self, value: f32, lanes: u64) {
        // In order with the caps queued before it.
        self.flush();
        let m = self.math;
        self.sums[0] += m.select(lanes, m.splat(value), m.splat(0.0));
    }

    /// Adds to receiver `l` the log of lane `l` of `caps`, for every bit `l` of `lanes`.
    #[inline(always)]
    pub fn add(&mut self, caps: &CapLanes<M::V>, lanes: u64) {
        self.queue[self.queued] = *caps;
        self.queue_lanes[self.queued] = lanes;
        self.queued += 1;
        if self.queued == LOG_BATCH {
            self.flush();
        }
    }

    /// Adds the queued caps' logs, a batch's steps side by side (see [`LOG_BATCH`]); slots
    /// past the queued caps add nothing (their lanes are masked to a weightless cap, and
    /// `x + 0` is `x` for every sum, which starts at `+0` and so is never `-0`).
    #[inline(always)]
    fn flush(&mut self) {
        if self.queued == 0 {
            return;
        }
        for lanes in &mut self.queue_lanes[self.queued..] {
            *lanes = 0;
        }
        self.queued = 0;
        let m = self.math;
        let (zero, one) = (m.splat(0.0), m.splat(1.0));
        let every = u64::MAX >> (64 - N);
        let intervals = THETA_INTERVALS as f32;
        let mut axes = [[zero; 3]; LOG_BATCH];
        let (mut below, mut t) = ([zero; LOG_BATCH], [zero; LOG_BATCH]);
        for k in 0..LOG_BATCH {
            let (caps, lanes) = (&self.queue[k], self.queue_lanes[k]);
            // Neighbouring receivers mostly see the same spheres: every lane added, none to
            // mask. Lanes not added hold a valid, weightless cap, so no NaN enters a sum.
            let (axis, sin, cos) = if lanes == every {
                (caps.axis, caps.sin, caps.cos)
            } else {
                (
                    [
                        m.select(lanes, caps.axis[0], zero),
                        m.select(lanes, caps.axis[1], zero),
                        m.select(lanes, caps.axis[2], one),
                    ],
                    m.select(lanes, caps.sin, zero),
                    m.select(lanes, caps.cos, one),
                )
            };
            axes[k] = axis;
            let theta = m.atan2_first_quadrant(sin, cos);
            // `SphereLogTable::lookup` in every lane: the rows below and above, interpolated.
            let x = m.min(
                m.max(
                    theta * m.splat(intervals / std::f32::consts::FRAC_PI_2),
                    zero,
                ),
                m.splat(intervals),
            );
            below[k] = m.min(m.trunc(x), m.splat(intervals - 1.0));
            t[k] = x - below[k];
        }
        let (mut lo, mut hi) = ([[zero; ORDER]; LOG_BATCH], [[zero; ORDER]; LOG_BATCH]);
        for k in 0..LOG_BATCH {
            m.gather_row_pairs(&self.table.values, below[k], &mut lo[k], &mut hi[k]);
        }
        for k in 0..LOG_BATCH {
            let lanes = self.queue_lanes[k];
            let mut basis = [Lanes::<N>::splat(0.0); COEFFS];
            let [ax, ay, az] = axes[k].map(|a| m.store(a));
            m.eval(ax, ay, az, &mut basis);
            for band in 0..ORDER {
                let zonal = lo[k][band] + t[k] * (hi[k][band] - lo[k][band]);
                let mut weight = zonal * m.splat(ZONAL_TO_FULL[band] as f32);
                if lanes != every {
                    weight = m.select(lanes, weight, zero);
                }
                let range = band * band..(band + 1) * (band + 1);
                for (sum, b) in self.sums[range.clone()].iter_mut().zip(&basis[range]) {
                    *sum += weight * m.load(*b);
                }
            }
        }
    }

    /// The sums in memory: lane `l` of coefficient `i` is receiver `l`'s log coefficient `i`.
    #[inline(always)]
    pub fn lanes(&mut self) -> [Lanes<N>; COEFFS] {
        self.flush();
        self.sums.map(|s| self.math.store(s))
    }

    /// The sums in registers, as [`LogSums::lanes`] (for [`LaneMath::store_rows`]).
    #[inline(always)]
    pub fn registers(&mut self) -> &[M::V; COEFFS] {
        self.flush();
        &self.sums
    }
}

/// `exp` of `N` receivers' logs at once, lane `l` of `f` receiver `l`'s, by `method` (PS, OL
/// or HYB, at an order with generated products: `COEFFS` 4..=36), each lane as
/// [`crate::methods::exp_with`] computes it: the same operations, so the same scaling steps
/// per lane, to f32 rounding (the DC's `exp` is the scalar one per lane). Lanes that need
/// fewer squarings than the group's most keep their value through the extra rounds.
#[inline(always)]
pub fn exp_lanes<const N: usize, const COEFFS: usize, M: LaneMath<N>>(
    m: M,
    f: &[Lanes<N>; COEFFS],
    method: ExpMethod,
    table: &OlTable<f32>,
    out: &mut [Lanes<N>; COEFFS],
) {
    let dc = Lanes::<N>::from_fn(|l| (f[0].0[l] * (1.0 / SQRT_4PI) as f32).exp());
    let mut sum = m.splat(0.0);
    for v in &f[1..] {
        let v = m.load(*v);
        sum += v * v;
    }
    let norm = m.sqrt(sum);
    let mut hat = *f;
    hat[0] = Lanes::splat(0.0);
    let (threshold, series_terms) = match method {
        ExpMethod::Ol => (None, None),
        ExpMethod::Hyb { threshold } => (Some(threshold), None),
        ExpMethod::Ps { terms } => (Some(1.0), Some(terms)),
        ExpMethod::Accurate => panic!("the accurate exp has no lanes path"),
    };
    // `scaled`'s halvings, lane by lane: `steps[l]` of them where lane `l` needs them.
    let (mut norm, mut steps) = (norm, [0u32; N]);
    if let Some(threshold) = threshold {
        let limit = m.splat(threshold as f32);
        let mut scale = m.splat(1.0);
        for _ in 0..64 {
            let more = m.lt(limit, norm);
            if more == 0 {
                break;
            }
            norm = m.select(more, norm * m.splat(0.5), norm);
            scale = m.select(more, scale * m.splat(0.5), scale);
            for (l, s) in steps.iter_mut().enumerate() {
                *s += (more >> l & 1) as u32;
            }
        }
        // (A scale of 1 leaves a lane exactly as the scalar path, which skips it.)
        for h in &mut hat[1..] {
            *h = m.store(m.load(*h) * scale);
        }
    }
    match series_terms {
        None => ol_lanes(m, table, &hat, norm, out),
        Some(terms) => series_lanes(m, &hat, terms, out),
    }
    let rounds = steps.iter().copied().max().unwrap_or(0);
    let mut squared = [Lanes::splat(0.0); COEFFS];
    for round in 0..rounds {
        m.square(out, &mut squared);
        let active = steps
            .iter()
            .enumerate()
            .fold(0u64, |bits, (l, &s)| bits | u64::from(s > round) << l);
        for (o, s) in out.iter_mut().zip(&squared) {
            *o = m.store(m.select(active, m.load(*s), m.load(*o)));
        }
    }
    let dc = m.load(dc);
    for o in out.iter_mut() {
        *o = m.store(m.load(*o) * dc);
    }
}

/// `ol` of [`crate::methods`] in lanes (the table's lookup per lane by gathers).
#[inline(always)]
fn ol_lanes<const N: usize, const COEFFS: usize, M: LaneMath<N>>(
    m: M,
    table: &OlTable<f32>,
    hat: &[Lanes<N>; COEFFS],
    norm: M::V,
    out: &mut [Lanes<N>; COEFFS],
) {
    let last = (OL_ENTRIES - 1) as f32;
    let x = m.min(
        m.max(
            norm * m.splat(((OL_ENTRIES - 1) as f64 / OL_MAX_NORM) as f32),
            m.splat(0.0),
        ),
        m.splat(last),
    );
    let below = m.min(m.trunc(x), m.splat(last - 1.0));
    let t = x - below;
    let (a, b) = (
        lerp_rows(m, &table.a, below, t),
        lerp_rows(m, &table.b, below, t),
    );
    for (o, h) in out.iter_mut().zip(hat) {
        *o = m.store(b * m.load(*h));
    }
    out[0] = m.store(a * m.splat(SQRT_4PI as f32));
}

/// Per lane, `values[k] + t (values[k + 1] - values[k])` for `k` lane of `below`. (A
/// function, not a closure: a closure is compiled without the kernel's target features.)
#[inline(always)]
fn lerp_rows<const N: usize, M: LaneMath<N>>(m: M, values: &[f32], below: M::V, t: M::V) -> M::V {
    let (mut lo, mut hi) = ([m.splat(0.0)], [m.splat(0.0)]);
    m.gather_rows(values, below, &mut lo);
    m.gather_rows(values, below + m.splat(1.0), &mut hi);
    lo[0] + t * (hi[0] - lo[0])
}

/// `series` of [`crate::methods`] in lanes.
#[inline(always)]
fn series_lanes<const N: usize, const COEFFS: usize, M: LaneMath<N>>(
    m: M,
    hat: &[Lanes<N>; COEFFS],
    terms: usize,
    out: &mut [Lanes<N>; COEFFS],
) {
    let one = SQRT_4PI as f32;
    *out = [Lanes::splat(0.0); COEFFS];
    out[0] = Lanes::splat(one);
    let mut tmp = [Lanes::splat(0.0); COEFFS];
    for k in (1..=terms).rev() {
        m.product(hat, out, &mut tmp);
        let inv = m.splat((1.0 / k as f64) as f32);
        for (o, t) in out.iter_mut().zip(&tmp) {
            *o = m.store(m.load(*t) * inv);
        }
        out[0] = m.store(m.load(out[0]) + m.splat(one));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::overlap::absorb;
    use crate::tables::HasTables;
    use sh_core::lanes::Portable;
    use sh_core::sampling::SplitMix64;

    /// The 16-lane AVX-512 token where [`Isa::lanes_to_test`](sh_core::lanes::Isa) has that
    /// set (which fails on a CPU without it unless the run allows that loudly).
    #[cfg(target_arch = "x86_64")]
    fn avx512() -> Option<sh_core::avx512::Avx512> {
        use sh_core::lanes::Isa;
        Isa::lanes_to_test()
            .contains(&Isa::Avx512)
            .then(|| sh_core::avx512::Avx512::detect().expect("lanes_to_test found AVX-512"))
    }

    fn random_cap(rng: &mut SplitMix64, spread: f64) -> Cap<f32> {
        let d = rng.direction();
        let axis = [spread * d[0], spread * d[1], 1.0];
        let norm = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        let t = rng.range(0.5, 20.0).to_radians();
        Cap {
            axis: axis.map(|a| (a / norm) as f32),
            cos: t.cos() as f32,
            sin: t.sin() as f32,
        }
    }

    fn caps_of<const N: usize>(rng: &mut SplitMix64, spread: f64) -> CapLanes<Lanes<N>> {
        let mut caps = CapLanes {
            axis: [Lanes::splat(0.0); 3],
            cos: Lanes::splat(1.0),
            sin: Lanes::splat(0.0),
        };
        for l in 0..N {
            caps.set_lane(l, random_cap(rng, spread));
        }
        caps
    }

    /// `N` receivers offered `count` caps each (lane `l` offered only where `offered` says),
    /// against `N` scalar lists offered the same: every answer and list bit for bit, before
    /// and after settling.
    fn lists_match<const N: usize, M: LaneMath<N>>(m: M, rng: &mut SplitMix64, case: usize) {
        let code = [0.0f32, 0.1, 0.5][case % 3];
        let spread = [0.05, 0.3, 2.0][case % 5 % 3];
        let count = 1 + case % 48;
        // Full lists at every capacity a scene may ask for.
        let capacity = [MERGE_SLOTS, 16, 5, 1][case / 7 % 4];
        let mut scalar: Vec<CapList<f32>> =
            (0..N).map(|_| CapList::with_capacity(capacity)).collect();
        let mut lanes = ReceiverLists::<N>::with_capacity(capacity);
        // A used set first: clearing must forget it.
        lanes.offer(m, &caps_of::<N>(rng, spread).load(m), (1 << N) - 1, code);
        lanes.clear();
        for _ in 0..count {
            let caps = caps_of::<N>(rng, spread);
            // Every lane, or a random subset (lists of different lengths).
            let offered = if case.is_multiple_of(2) {
                (1u64 << N) - 1
            } else {
                rng.next_u64() & ((1u64 << N) - 1) | 1
            };
            let full = lanes.offer(m, &caps.load(m), offered, code);
            for (l, list) in scalar.iter_mut().enumerate() {
                if offered >> l & 1 != 0 {
                    let taken = list.offer(caps.lane(l), code);
                    assert_eq!(full >> l & 1 == 0, taken, "case {case}, lane {l}");
                } else {
                    assert_eq!(full >> l & 1, 0, "case {case}, lane {l} not offered");
                }
            }
        }
        for (l, list) in scalar.iter().enumerate() {
            assert_eq!(
                lanes.list(l).caps(),
                list.caps(),
                "case {case}, lane {l} offered"
            );
        }
        lanes.settle(m, code);
        for (l, list) in scalar.iter_mut().enumerate() {
            list.settle(code);
            assert_eq!(
                lanes.list(l).caps(),
                list.caps(),
                "case {case}, lane {l} settled"
            );
        }
    }

    /// Clusters of spheres within a bounding sphere, seen from `N` receivers at the origin
    /// (each lane its own scene): offered cluster by cluster with the slots apart from the
    /// cluster's bound skipped ([`ReceiverLists::slots_near`]), every list bit for bit the
    /// scalar list offered every cap.
    fn cluster_lists_match<const N: usize, M: LaneMath<N>>(
        m: M,
        rng: &mut SplitMix64,
        case: usize,
    ) {
        let code = [0.0f32, 0.1, 0.5][case % 3];
        let spread = [0.2, 0.6, 1.5][case % 5 % 3];
        let mut scalar: Vec<CapList<f32>> = (0..N).map(|_| CapList::default()).collect();
        let mut lanes = ReceiverLists::<N>::default();
        let lane_vec = |f: &mut dyn FnMut(usize) -> f32| Lanes::<N>::from_fn(f);
        for _ in 0..1 + case % 12 {
            // Per lane a bound (center, radius) and up to 6 spheres inside it.
            let bound: [[f64; 4]; N] =
                std::array::from_fn(|_| ball_above(rng, spread, (0.3, 6.0), (0.05, 1.0)));
            let center = |v: &[f64; 4]| [v[0] as f32, v[1] as f32, v[2] as f32];
            let offsets = |c: &[[f32; 3]; N]| {
                let offset = [0, 1, 2].map(|k| m.load(lane_vec(&mut |l| c[l][k])));
                let dist =
                    m.sqrt(offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]);
                (offset, dist)
            };
            let (offset, dist) = offsets(&bound.map(|b| center(&b)));
            let radius = m.load(lane_vec(&mut |l| bound[l][3] as f32));
            let bound_cap = sphere_caps(m, offset, dist, radius);
            let mut near = lanes.slots_near(m, &bound_cap, !m.lt(radius, dist) & ((1 << N) - 1));
            for _ in 0..1 + rng.next_u64() % 6 {
                let sphere = bound.map(|b| {
                    let fraction = rng.range(0.05, 0.9);
                    ball_inside(rng, b, fraction).map(|v| v as f32)
                });
                let (offset, dist) = offsets(&sphere.map(|s| [s[0], s[1], s[2]]));
                let radius = m.load(lane_vec(&mut |l| sphere[l][3]));
                // Receivers inside a sphere list nothing (as in the kernel).
                let outside = m.lt(radius, dist) & ((1 << N) - 1);
                let caps = sphere_caps(m, offset, dist, radius);
                let full = lanes.offer_near(m, &caps, outside, code, &mut near);
                let stored = stored(m, &caps);
                for (l, list) in scalar.iter_mut().enumerate() {
                    if outside >> l & 1 != 0 {
                        let taken = list.offer(stored.lane(l), code);
                        assert_eq!(full >> l & 1 == 0, taken, "case {case}, lane {l}");
                    }
                }
            }
        }
        lanes.settle(m, code);
        for (l, list) in scalar.iter_mut().enumerate() {
            list.settle(code);
            assert_eq!(lanes.list(l).caps(), list.caps(), "case {case}, lane {l}");
        }
    }

    /// A pair (listed, offered) of caps for [`absorb_lanes`]'s test, of kind `kind`: random,
    /// the same cap twice, one inside the other, merges within a few ulps of the growth limit
    /// (both sides), antipodal axes, zero half-angles, and NaN or infinite components.
    fn cap_pair(rng: &mut SplitMix64, kind: u64, code: f32) -> (Cap<f32>, Cap<f32>) {
        let cap = |axis: [f64; 3], t: f64| Cap {
            axis: axis.map(|a| a as f32),
            cos: t.cos() as f32,
            sin: t.sin() as f32,
        };
        // The offered axis at `sep` from the listed one (`e`), toward a random `f`.
        let frame = |rng: &mut SplitMix64, sep: f64| {
            let e = rng.direction();
            let d = rng.direction();
            let dot = e[0] * d[0] + e[1] * d[1] + e[2] * d[2];
            let f = [0, 1, 2].map(|k| d[k] - dot * e[k]);
            let n = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            (
                e,
                [0, 1, 2].map(|k| sep.cos() * e[k] + sep.sin() * f[k] / n),
            )
        };
        let a = rng.range(0.2, 60.0).to_radians();
        let b = rng.range(0.2, 60.0).to_radians();
        match kind % 8 {
            0 => {
                let (e, f) = {
                    let sep = rng.range(0.0, 1.2) * (a + b);
                    frame(rng, sep)
                };
                (cap(e, a), cap(f, b))
            }
            1 => {
                // The same half-angle, axes a few f32 ulps of the cosine apart: inside each
                // other to rounding, and whether the offered one replaces the listed one shows.
                let (e, f) = {
                    let sep = rng.range(0.0, 3e-4);
                    frame(rng, sep)
                };
                (cap(e, a), cap(f, a))
            }
            2 => {
                let (e, f) = {
                    let sep = rng.range(0.0, 1.0) * (a - b).abs();
                    frame(rng, sep)
                };
                (cap(e, a), cap(f, b))
            }
            3 | 4 => {
                // The separation where the bounding cap's solid angle is `1 + code` times the
                // larger cap's, then a few f32 ulps of the cosine to either side.
                let larger = a.max(b);
                let cos_t = 1.0 - (1.0 + code as f64) * (1.0 - larger.cos());
                let sep = 2.0 * cos_t.max(-1.0).acos() - a - b;
                let sep = sep.clamp((a - b).abs(), a + b);
                let nudge = (rng.next_u64() % 9) as f64 - 4.0;
                let (e, f) = frame(rng, sep + nudge * 1e-7);
                (cap(e, a), cap(f, b))
            }
            5 => {
                let (e, _) = frame(rng, 0.0);
                (cap(e, a), cap(e.map(|x| -x), b))
            }
            6 => {
                let (e, f) = {
                    let sep = rng.range(0.0, 0.5) * (a + b);
                    frame(rng, sep)
                };
                (cap(e, a), cap(f, 0.0))
            }
            _ => {
                let (e, f) = {
                    let sep = rng.range(0.0, 1.0) * (a + b);
                    frame(rng, sep)
                };
                let (mut held, mut offered) = (cap(e, a), cap(f, b));
                let special = [
                    f32::NAN,
                    f32::INFINITY,
                    f32::NEG_INFINITY,
                    -0.0,
                    0.0,
                    1.0,
                    -1.0,
                ];
                let value = special[rng.next_u64() as usize % special.len()];
                let target = if rng.next_u64().is_multiple_of(2) {
                    &mut held
                } else {
                    &mut offered
                };
                match rng.next_u64() % 5 {
                    k @ 0..=2 => target.axis[k as usize] = value,
                    3 => target.cos = value,
                    _ => target.sin = value,
                }
                (held, offered)
            }
        }
    }

    fn absorb_matches<const N: usize, M: LaneMath<N>>(m: M, rng: &mut SplitMix64, round: u64) {
        let code = [0.0f32, 0.1, 0.5, 1.0][round as usize % 4];
        let none = Cap {
            axis: [0.0; 3],
            cos: 1.0,
            sin: 0.0,
        };
        let (mut held, mut offered) = ([none; N], [none; N]);
        for l in 0..N {
            (held[l], offered[l]) = cap_pair(rng, round * N as u64 + l as u64, code);
        }
        let to_lanes = |caps: &[Cap<f32>; N]| CapLanes {
            axis: [0, 1, 2].map(|k| Lanes::<N>::from_fn(|l| caps[l].axis[k])),
            cos: Lanes::from_fn(|l| caps[l].cos),
            sin: Lanes::from_fn(|l| caps[l].sin),
        };
        let lanes = rng.next_u64() & (u64::MAX >> (64 - N));
        let mut registers = to_lanes(&held).load(m);
        let absorbed = absorb_lanes(m, &mut registers, &to_lanes(&offered).load(m), code, lanes);
        let after = stored(m, &registers);
        let bits = |c: Cap<f32>| [c.axis[0], c.axis[1], c.axis[2], c.cos, c.sin].map(f32::to_bits);
        for l in 0..N {
            let mut one = [held[l]];
            let taken = lanes >> l & 1 != 0 && absorb(&mut one, offered[l], code);
            let what = format!(
                "round {round}, lane {l}, code {code}: {:?} offered {:?}",
                held[l], offered[l]
            );
            assert_eq!(absorbed >> l & 1 != 0, taken, "{what}");
            assert_eq!(bits(after.lane(l)), bits(one[0]), "{what}");
        }
    }

    #[test]
    fn absorb_on_lanes_is_the_scalar_absorb_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        let avx2 = sh_core::avx2::Avx2::detect()
            .expect("this CPU has no AVX2: the AVX2 absorb cannot be compared");
        #[cfg(target_arch = "x86_64")]
        let wide = avx512();
        let mut rng = SplitMix64::new(41);
        for round in 0..40_000 {
            absorb_matches::<8, _>(Portable, &mut rng, round);
            #[cfg(target_arch = "x86_64")]
            {
                absorb_matches::<8, _>(avx2, &mut rng, round);
                if let Some(wide) = wide {
                    absorb_matches::<16, _>(wide, &mut rng, round);
                }
            }
        }
    }

    /// A ball (center, radius) at a distance in `dist` from the origin, above it within
    /// `spread` of the z axis, of a radius in `radius`.
    fn ball_above(
        rng: &mut SplitMix64,
        spread: f64,
        dist: (f64, f64),
        radius: (f64, f64),
    ) -> [f64; 4] {
        let d = rng.direction();
        let dist = rng.range(dist.0, dist.1);
        let axis = [spread * d[0], spread * d[1], 1.0];
        let norm = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        let [x, y, z] = axis.map(|a| dist * a / norm);
        [x, y, z, rng.range(radius.0, radius.1)]
    }

    /// A ball inside the ball `b` (center, radius), of `fraction` of its radius.
    fn ball_inside(rng: &mut SplitMix64, b: [f64; 4], fraction: f64) -> [f64; 4] {
        let r = b[3] * fraction;
        let d = rng.direction();
        let at = (b[3] - r) * rng.range(0.0, 1.0);
        [b[0] + at * d[0], b[1] + at * d[1], b[2] + at * d[2], r]
    }

    /// Two levels of bounds, as the kernel's owner runs: per owner a bound, its clusters'
    /// bounds inside it, their spheres inside those. Each cluster's caps go through the
    /// owner's slots ([`ReceiverLists::slots_near`]) directly (a proxy, or one sphere), or
    /// through the slots near its own bound within them
    /// ([`ReceiverLists::slots_near_within`]), whose appends go back to the owner's
    /// ([`NearSlots::add_appended`]); lanes drop out at random (culled), so the lists'
    /// lengths differ. The lists must be the scalar lists of every cap, bit for bit.
    fn owner_lists_match<const N: usize, M: LaneMath<N>>(m: M, rng: &mut SplitMix64, case: usize) {
        let code = [0.0f32, 0.1, 0.5][case % 3];
        let spread = [0.2, 0.6, 1.5][case % 5 % 3];
        let every = u64::MAX >> (64 - N);
        let mut scalar: Vec<CapList<f32>> = (0..N).map(|_| CapList::default()).collect();
        let mut lanes = ReceiverLists::<N>::default();
        let lane_vec = |f: &mut dyn FnMut(usize) -> f32| Lanes::<N>::from_fn(f);
        // A ball per lane as caps, and the lanes whose receiver is outside it.
        let caps_of_balls = |balls: &[[f64; 4]; N]| {
            let offset = [0, 1, 2].map(|k| m.load(lane_vec(&mut |l| balls[l][k] as f32)));
            let dist =
                m.sqrt(offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]);
            let radius = m.load(lane_vec(&mut |l| balls[l][3] as f32));
            (
                sphere_caps(m, offset, dist, radius),
                m.lt(radius, dist) & every,
            )
        };
        let mut offer = |lanes: &mut ReceiverLists<N>,
                         rng: &mut SplitMix64,
                         balls: &[[f64; 4]; N],
                         near: &mut NearSlots| {
            let (caps, outside) = caps_of_balls(balls);
            // Some lanes culled (about one in three), as the kernel's are.
            let offered = outside & (rng.next_u64() | rng.next_u64());
            if offered == 0 {
                return;
            }
            let full = lanes.offer_near(m, &caps, offered, code, near);
            let stored = stored(m, &caps);
            for (l, list) in scalar.iter_mut().enumerate() {
                if offered >> l & 1 != 0 {
                    let taken = list.offer(stored.lane(l), code);
                    assert_eq!(full >> l & 1 == 0, taken, "case {case}, lane {l}");
                }
            }
        };
        for _ in 0..1 + case % 7 {
            let owner: [[f64; 4]; N] =
                std::array::from_fn(|_| ball_above(rng, spread, (0.5, 6.0), (0.1, 1.2)));
            let (owner_cap, owner_outside) = caps_of_balls(&owner);
            let mut owner_near = lanes.slots_near(m, &owner_cap, !owner_outside & every);
            for _ in 0..1 + rng.next_u64() % 5 {
                let fraction = rng.range(0.1, 0.8);
                let cluster = owner.map(|b| ball_inside(rng, b, fraction));
                match rng.next_u64() % 3 {
                    // A proxy or a lone sphere: through the owner's slots.
                    0 => {
                        let fraction = rng.range(0.2, 1.0);
                        let ball = cluster.map(|b| ball_inside(rng, b, fraction));
                        offer(&mut lanes, rng, &ball, &mut owner_near);
                    }
                    _ => {
                        let (cap, outside) = caps_of_balls(&cluster);
                        let mut near =
                            lanes.slots_near_within(m, &cap, !outside & every, &owner_near);
                        for _ in 0..1 + rng.next_u64() % 6 {
                            let fraction = rng.range(0.05, 0.9);
                            let sphere = cluster.map(|b| ball_inside(rng, b, fraction));
                            offer(&mut lanes, rng, &sphere, &mut near);
                        }
                        owner_near.add_appended(&near);
                    }
                }
            }
        }
        lanes.settle(m, code);
        for (l, list) in scalar.iter_mut().enumerate() {
            list.settle(code);
            assert_eq!(lanes.list(l).caps(), list.caps(), "case {case}, lane {l}");
        }
    }

    /// The slots near an owner's bound, and those near each cluster's within them, skip
    /// only slots whose caps absorb nothing ([`owner_lists_match`]).
    #[test]
    fn skipping_the_slots_apart_from_an_owner_changes_no_list() {
        #[cfg(target_arch = "x86_64")]
        let avx2 = sh_core::avx2::Avx2::detect()
            .expect("this CPU has no AVX2: the AVX2 receiver lists cannot be compared");
        #[cfg(target_arch = "x86_64")]
        let wide = avx512();
        let mut rng = SplitMix64::new(29);
        for case in 0..400 {
            owner_lists_match::<8, _>(Portable, &mut rng, case);
            #[cfg(target_arch = "x86_64")]
            {
                owner_lists_match::<8, _>(avx2, &mut rng, case);
                if let Some(wide) = wide {
                    owner_lists_match::<16, _>(wide, &mut rng, case);
                }
            }
        }
    }

    #[test]
    fn skipping_the_slots_apart_from_a_cluster_changes_no_list() {
        #[cfg(target_arch = "x86_64")]
        let avx2 = sh_core::avx2::Avx2::detect()
            .expect("this CPU has no AVX2: the AVX2 receiver lists cannot be compared");
        #[cfg(target_arch = "x86_64")]
        let wide = avx512();
        let mut rng = SplitMix64::new(23);
        for case in 0..400 {
            cluster_lists_match::<8, _>(Portable, &mut rng, case);
            #[cfg(target_arch = "x86_64")]
            {
                cluster_lists_match::<8, _>(avx2, &mut rng, case);
                if let Some(wide) = wide {
                    cluster_lists_match::<16, _>(wide, &mut rng, case);
                }
            }
        }
    }

    #[test]
    fn the_receiver_lists_take_the_scalar_lists_decisions_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        let avx2 = sh_core::avx2::Avx2::detect()
            .expect("this CPU has no AVX2: the AVX2 receiver lists cannot be compared");
        #[cfg(target_arch = "x86_64")]
        let wide = avx512();
        let mut rng = SplitMix64::new(19);
        for case in 0..300 {
            lists_match::<8, _>(Portable, &mut rng, case);
            lists_match::<16, _>(Portable, &mut rng, case);
            #[cfg(target_arch = "x86_64")]
            {
                lists_match::<8, _>(avx2, &mut rng, case);
                if let Some(wide) = wide {
                    lists_match::<16, _>(wide, &mut rng, case);
                }
            }
        }
    }

    /// Receiver `l` gets `caps[l]` (lanes past a receiver's caps offered nothing).
    fn lane_logs<const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneMath<N>>(
        m: M,
        caps: &[Vec<Cap<f32>>],
    ) -> Vec<Vec<f32>> {
        let table = &f32::tables(ORDER).spheres;
        let mut sums = LogSums::<N, ORDER, COEFFS, M>::new(m, table);
        let longest = caps.iter().map(Vec::len).max().unwrap_or(0);
        for k in 0..longest {
            let mut lanes = CapLanes {
                axis: [Lanes::splat(f32::NAN); 3],
                cos: Lanes::splat(f32::NAN),
                sin: Lanes::splat(f32::NAN),
            };
            let mut bits = 0;
            for (l, list) in caps.iter().enumerate() {
                if let Some(cap) = list.get(k) {
                    lanes.set_lane(l, *cap);
                    bits |= 1 << l;
                }
            }
            sums.add(&lanes.load(m), bits);
        }
        sums.add_dc(table.inside_dc, 0b10);
        let sums = sums.lanes();
        (0..N)
            .map(|l| sums.iter().map(|s| s.0[l]).collect())
            .collect()
    }

    #[test]
    fn lane_logs_match_the_scalar_sum_to_rounding() {
        #[cfg(target_arch = "x86_64")]
        let avx2 = sh_core::avx2::Avx2::detect()
            .expect("this CPU has no AVX2: the AVX2 log sums cannot be compared");
        let mut rng = SplitMix64::new(20);
        for case in 0..6 {
            // Receivers with 0 .. 40 caps, NaN in every lane not offered.
            let caps: Vec<Vec<Cap<f32>>> = (0..16)
                .map(|l| {
                    let count = (l * 7 + case * 5) % 41;
                    (0..count).map(|_| random_cap(&mut rng, 2.0)).collect()
                })
                .collect();
            let scalar = |order: usize, l: usize| {
                let table = &f32::tables(order).spheres;
                let mut out = vec![0.0f32; order * order];
                for c in &caps[l] {
                    crate::spheres::add_cap_log(order, table, c.axis, c.half_angle(), &mut out);
                }
                if l == 1 {
                    out[0] += table.inside_dc;
                }
                out
            };
            let check = |order: usize, got: Vec<Vec<f32>>| {
                for (l, got) in got.iter().enumerate() {
                    let want = scalar(order, l);
                    let size = want.iter().map(|v| v.abs()).fold(1.0f32, f32::max);
                    for (g, w) in got.iter().zip(&want) {
                        assert!(
                            (g - w).abs() <= 1e-5 * size,
                            "order {order}, receiver {l}: {g} vs {w}"
                        );
                    }
                }
            };
            check(2, lane_logs::<8, 2, 4, _>(Portable, &caps[..8]));
            check(4, lane_logs::<8, 4, 16, _>(Portable, &caps[..8]));
            check(4, lane_logs::<16, 4, 16, _>(Portable, &caps));
            check(6, lane_logs::<8, 6, 36, _>(Portable, &caps[..8]));
            check(8, lane_logs::<16, 8, 64, _>(Portable, &caps));
            #[cfg(target_arch = "x86_64")]
            {
                check(2, lane_logs::<8, 2, 4, _>(avx2, &caps[..8]));
                check(4, lane_logs::<8, 4, 16, _>(avx2, &caps[..8]));
                check(6, lane_logs::<8, 6, 36, _>(avx2, &caps[..8]));
                check(8, lane_logs::<8, 8, 64, _>(avx2, &caps[..8]));
                if let Some(wide) = avx512() {
                    check(2, lane_logs::<16, 2, 4, _>(wide, &caps));
                    check(4, lane_logs::<16, 4, 16, _>(wide, &caps));
                    check(6, lane_logs::<16, 6, 36, _>(wide, &caps));
                    check(8, lane_logs::<16, 8, 64, _>(wide, &caps));
                }
            }
        }
    }

    /// Lane `l` of a group of random logs (tiny to huge norms, DCs of total occlusion)
    /// against the scalar `exp_with`, every method with a lanes path and order with generated
    /// products, on `m`.
    fn exp_matches<const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneMath<N>>(
        m: M,
        rng: &mut SplitMix64,
    ) {
        let table = &f32::tables(ORDER).ol;
        for method in [ExpMethod::Ol, ExpMethod::HYB, ExpMethod::PS] {
            let mut f = [Lanes::<N>::splat(0.0); COEFFS];
            for l in 0..N {
                let size = [0.0, 0.01, 0.3, 2.0, 9.0, 20.0][l % 6];
                for (i, c) in f.iter_mut().enumerate() {
                    c.0[l] = (size * rng.range(-1.0, 1.0)) as f32;
                    if i == 0 {
                        c.0[l] -= 4.0 * size as f32;
                    }
                }
            }
            let mut got = [Lanes::<N>::splat(f32::NAN); COEFFS];
            exp_lanes(m, &f, method, table, &mut got);
            for l in 0..N {
                let log: Vec<f32> = f.iter().map(|c| c.0[l]).collect();
                let mut want = vec![0.0f32; COEFFS];
                crate::methods::exp_with(ORDER, &log, method, table, &mut want);
                let size = want.iter().map(|v| v.abs()).fold(1e-6f32, f32::max);
                for (i, w) in want.iter().enumerate() {
                    let g = got[i].0[l];
                    assert!(
                        (g - w).abs() <= 2e-5 * size || g == *w,
                        "{method:?} order {ORDER} lane {l} coefficient {i}: {g} vs {w}"
                    );
                }
            }
        }
    }

    #[test]
    fn exp_in_lanes_matches_the_scalar_exp_to_rounding() {
        #[cfg(target_arch = "x86_64")]
        let avx2 = sh_core::avx2::Avx2::detect()
            .expect("this CPU has no AVX2: the AVX2 exp cannot be compared");
        #[cfg(target_arch = "x86_64")]
        let wide = avx512();
        let mut rng = SplitMix64::new(21);
        for _ in 0..20 {
            // (Portable at low orders only: `Lanes` loops over the generated order-6
            // square take LLVM minutes to compile at the tests' opt-level.)
            exp_matches::<8, 2, 4, _>(Portable, &mut rng);
            exp_matches::<16, 3, 9, _>(Portable, &mut rng);
            #[cfg(target_arch = "x86_64")]
            {
                exp_matches::<8, 2, 4, _>(avx2, &mut rng);
                exp_matches::<8, 3, 9, _>(avx2, &mut rng);
                exp_matches::<8, 4, 16, _>(avx2, &mut rng);
                exp_matches::<8, 5, 25, _>(avx2, &mut rng);
                exp_matches::<8, 6, 36, _>(avx2, &mut rng);
                if let Some(wide) = wide {
                    exp_matches::<16, 2, 4, _>(wide, &mut rng);
                    exp_matches::<16, 4, 16, _>(wide, &mut rng);
                    exp_matches::<16, 6, 36, _>(wide, &mut rng);
                }
            }
        }
    }
}
