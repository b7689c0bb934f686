//! The per-receiver step of SHEXP in SIMD lanes (issue 19): what [`crate::spheres`] does for
//! one receiver, with the work spread over lanes of caps instead of done one cap at a time.
//!
//! - [`LaneCapList`] is [`CapList`] stored as structure of arrays. Offering a cap tests it
//!   against `N` listed caps per instruction for the two cheap outcomes (apart, or one inside
//!   the other); only the listed caps a test does not rule out go through the scalar
//!   [`absorb`], in list order. The lanes compute the scalar tests operation for operation,
//!   so the list comes out bit for bit as [`CapList`]'s (a test holds them to that).
//! - [`LogBatch`] adds the logs of caps `N` at a time: the half-angle by
//!   [`Lanes::atan2_first_quadrant`], the table's own lookup per lane, the basis by
//!   the generated code through a [`LaneBasis`] (AVX registers in the CPU backend's AVX2
//!   kernel), and the sums kept per lane until the
//!   receiver is done. Sums in another order than the scalar path's: the log agrees to f32
//!   rounding, not bit for bit.
//!
//! The callers compile these per instruction set ([`sh_core::lanes::Isa`]) by inlining them
//! into `#[target_feature]` functions; everything here is `#[inline(always)]` for that.

use sh_core::lanes::{LaneBasis, Lanes};
use sh_core::zonal::ZONAL_TO_FULL;

use crate::overlap::{absorb, Cap, CapList, MERGE_SLOTS};
use crate::tables::SphereLogTable;

/// [`CapList`] as structure of arrays (see the module docs).
pub struct LaneCapList {
    axis: [[f32; MERGE_SLOTS]; 3],
    cos: [f32; MERGE_SLOTS],
    sin: [f32; MERGE_SLOTS],
    len: usize,
    absorbed: bool,
}

impl Default for LaneCapList {
    fn default() -> Self {
        Self {
            axis: [[0.0; MERGE_SLOTS]; 3],
            cos: [0.0; MERGE_SLOTS],
            sin: [0.0; MERGE_SLOTS],
            len: 0,
            absorbed: false,
        }
    }
}

impl LaneCapList {
    fn get(&self, j: usize) -> Cap<f32> {
        Cap {
            axis: [self.axis[0][j], self.axis[1][j], self.axis[2][j]],
            cos: self.cos[j],
            sin: self.sin[j],
        }
    }

    fn set(&mut self, j: usize, cap: Cap<f32>) {
        for (k, a) in cap.axis.iter().enumerate() {
            self.axis[k][j] = *a;
        }
        self.cos[j] = cap.cos;
        self.sin[j] = cap.sin;
    }

    /// As [`CapList::offer`]: `false` when the list is full and the caller adds the cap.
    #[inline(always)]
    pub fn offer<const N: usize>(&mut self, cap: Cap<f32>, code: f32) -> bool {
        const { assert!(MERGE_SLOTS.is_multiple_of(N)) };
        #[inline(always)]
        fn load<const N: usize>(row: &[f32; MERGE_SLOTS], at: usize) -> Lanes<N> {
            let mut v = Lanes([0.0; N]);
            v.0.copy_from_slice(&row[at..at + N]);
            v
        }
        let splat = Lanes::<N>::splat;
        let mut at = 0;
        while at < self.len {
            // The scalar tests of `absorb`, in its order of operations.
            let dot = load(&self.axis[0], at) * splat(cap.axis[0])
                + load(&self.axis[1], at) * splat(cap.axis[1])
                + load(&self.axis[2], at) * splat(cap.axis[2]);
            let cos_sep = dot.max(splat(-1.0)).min(splat(1.0));
            let cos_cos = load(&self.cos, at) * splat(cap.cos);
            let sin_sin = load(&self.sin, at) * splat(cap.sin);
            let inside = cos_sep.ge(cos_cos + sin_sin);
            // Not `gt`: a NaN must fall through to `absorb` as it does in the scalar loop.
            let near = !cos_sep.le(cos_cos - sin_sin);
            let candidates = if code > 0.0 { inside.or(near) } else { inside };
            let live = self.len - at;
            let mut bits = candidates.bits();
            if live < N {
                bits &= (1 << live) - 1;
            }
            while bits != 0 {
                let j = at + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let mut held = [self.get(j)];
                if absorb(&mut held, cap, code) {
                    self.set(j, held[0]);
                    self.absorbed = true;
                    return true;
                }
            }
            at += N;
        }
        if self.len == MERGE_SLOTS {
            return false;
        }
        self.set(self.len, cap);
        self.len += 1;
        true
    }

    /// Queues the log of every cap of the settled list (see [`CapList::settle`]) in `batch`.
    #[inline(always)]
    pub fn add_settled<const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneBasis<N>>(
        &self,
        code: f32,
        table: &SphereLogTable<f32>,
        batch: &mut LogBatch<N, ORDER, COEFFS, M>,
    ) {
        if !self.absorbed {
            // Settling would change nothing (see `CapList`).
            for j in 0..self.len {
                batch.push(table, self.get(j));
            }
            return;
        }
        for cap in self.settled(code).caps() {
            batch.push(table, *cap);
        }
    }

    /// The list as a [`CapList`], settled (see [`CapList::settle`]).
    pub fn settled(&self, code: f32) -> CapList<f32> {
        let mut list = CapList::default();
        for j in 0..self.len {
            list.push(self.get(j));
        }
        list.absorbed = self.absorbed;
        list.settle(code);
        list
    }
}

/// Caps waiting for their logs, and the per-lane sums of the logs added so far (see the
/// module docs). `ORDER` in `2..=8` and `COEFFS = ORDER * ORDER` (stable Rust cannot size an
/// array by `ORDER * ORDER`; [`LogBatch::new`] checks it).
pub struct LogBatch<const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneBasis<N>> {
    math: M,
    axis: [[f32; N]; 3],
    cos: [f32; N],
    sin: [f32; N],
    len: usize,
    sums: [Lanes<N>; COEFFS],
}

impl<const N: usize, const ORDER: usize, const COEFFS: usize, M: LaneBasis<N>>
    LogBatch<N, ORDER, COEFFS, M>
{
    /// An empty batch whose bases `math` evaluates.
    #[inline(always)]
    pub fn new(math: M) -> Self {
        assert!(COEFFS == ORDER * ORDER && (2..=8).contains(&ORDER));
        Self {
            math,
            axis: [[0.0; N]; 3],
            cos: [1.0; N],
            sin: [0.0; N],
            len: 0,
            sums: [Lanes::splat(0.0); COEFFS],
        }
    }

    /// Queues the log of `cap`; a full batch of `N` is added at once.
    #[inline(always)]
    pub fn push(&mut self, table: &SphereLogTable<f32>, cap: Cap<f32>) {
        let k = self.len;
        for (a, v) in self.axis.iter_mut().zip(cap.axis) {
            a[k] = v;
        }
        self.cos[k] = cap.cos;
        self.sin[k] = cap.sin;
        self.len += 1;
        if self.len == N {
            self.flush(table);
        }
    }

    /// Adds the queued caps' logs into the sums.
    #[inline(always)]
    fn flush(&mut self, table: &SphereLogTable<f32>) {
        if self.len == 0 {
            return;
        }
        // Lanes past the queued caps hold a valid, weightless cap (their zonal values are
        // zeroed below), so no NaN enters a sum.
        for k in self.len..N {
            self.axis[0][k] = 0.0;
            self.axis[1][k] = 0.0;
            self.axis[2][k] = 1.0;
            self.cos[k] = 1.0;
            self.sin[k] = 0.0;
        }
        let theta = Lanes::<N>::atan2_first_quadrant(Lanes(self.sin), Lanes(self.cos));
        // The table's own lookup per lane (a gather: the rows differ per cap).
        let mut zonal = [Lanes::<N>::splat(0.0); 8];
        let mut row = [0.0f32; 8];
        for lane in 0..self.len {
            table.lookup(theta.0[lane], &mut row[..ORDER]);
            for l in 0..ORDER {
                zonal[l].0[lane] = row[l];
            }
        }
        let mut basis = [Lanes::<N>::splat(0.0); COEFFS];
        let [ax, ay, az] = self.axis.map(Lanes);
        self.math.eval(ax, ay, az, &mut basis);
        for l in 0..ORDER {
            let weight = zonal[l] * Lanes::splat(ZONAL_TO_FULL[l] as f32);
            let band = l * l..(l + 1) * (l + 1);
            for (sum, b) in self.sums[band.clone()].iter_mut().zip(&basis[band]) {
                *sum += weight * *b;
            }
        }
        self.len = 0;
    }

    /// Adds every queued log and the per-lane sums into `out[..ORDER * ORDER]`.
    #[inline(always)]
    pub fn finish(&mut self, table: &SphereLogTable<f32>, out: &mut [f32]) {
        self.flush(table);
        for (o, s) in out[..COEFFS].iter_mut().zip(&self.sums) {
            *o += s.sum();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::HasTables;
    use sh_core::lanes::Portable;
    use sh_core::sampling::SplitMix64;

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

    #[test]
    fn the_lane_list_takes_the_scalar_lists_decisions_bit_for_bit() {
        let mut rng = SplitMix64::new(19);
        for case in 0..400 {
            let code = [0.0f32, 0.1, 0.5][case % 3];
            let spread = [0.05, 0.3, 2.0][case % 5 % 3];
            let count = 1 + case % 48;
            let (mut scalar, mut lanes8, mut lanes16) = (
                CapList::default(),
                LaneCapList::default(),
                LaneCapList::default(),
            );
            for _ in 0..count {
                let cap = random_cap(&mut rng, spread);
                let taken = scalar.offer(cap, code);
                assert_eq!(lanes8.offer::<8>(cap, code), taken, "case {case}");
                assert_eq!(lanes16.offer::<16>(cap, code), taken, "case {case}");
            }
            scalar.settle(code);
            assert_eq!(lanes8.settled(code).caps(), scalar.caps(), "case {case}");
            assert_eq!(lanes16.settled(code).caps(), scalar.caps(), "case {case}");
        }
    }

    fn batch_log<const N: usize, const ORDER: usize, const COEFFS: usize>(
        math: impl LaneBasis<N>,
        caps: &[Cap<f32>],
    ) -> Vec<f32> {
        let table = &f32::tables(ORDER).spheres;
        let mut batch = LogBatch::<N, ORDER, COEFFS, _>::new(math);
        for &cap in caps {
            batch.push(table, cap);
        }
        let mut out = vec![0.0; ORDER * ORDER];
        batch.finish(table, &mut out);
        out
    }

    #[test]
    fn batched_logs_match_the_scalar_sum_to_rounding() {
        #[cfg(target_arch = "x86_64")]
        let avx2 = sh_core::avx2::Avx2::detect()
            .expect("this CPU has no AVX2: the AVX2 log batch cannot be compared");
        let mut rng = SplitMix64::new(20);
        for count in [1, 3, 8, 9, 17, 40] {
            let caps: Vec<Cap<f32>> = (0..count).map(|_| random_cap(&mut rng, 2.0)).collect();
            let scalar = |order: usize| {
                let table = &f32::tables(order).spheres;
                let mut out = vec![0.0f32; order * order];
                for c in &caps {
                    crate::spheres::add_cap_log(order, table, c.axis, c.half_angle(), &mut out);
                }
                out
            };
            let check = |order: usize, got: Vec<f32>| {
                let want = scalar(order);
                let size = want.iter().map(|v| v.abs()).fold(1.0f32, f32::max);
                for (g, w) in got.iter().zip(&want) {
                    assert!(
                        (g - w).abs() <= 1e-5 * size,
                        "order {order}, {count} caps: {g} vs {w}"
                    );
                }
            };
            check(2, batch_log::<8, 2, 4>(Portable, &caps));
            check(4, batch_log::<8, 4, 16>(Portable, &caps));
            check(4, batch_log::<16, 4, 16>(Portable, &caps));
            check(6, batch_log::<8, 6, 36>(Portable, &caps));
            check(8, batch_log::<16, 8, 64>(Portable, &caps));
            #[cfg(target_arch = "x86_64")]
            {
                check(2, batch_log::<8, 2, 4>(avx2, &caps));
                check(4, batch_log::<8, 4, 16>(avx2, &caps));
                check(6, batch_log::<8, 6, 36>(avx2, &caps));
                check(8, batch_log::<8, 8, 64>(avx2, &caps));
            }
        }
    }
}
