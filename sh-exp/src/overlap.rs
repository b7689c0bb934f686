//! Overlapping caps at a receiver: drop the ones inside another, merge the near-coincident.
//!
//! SHEXP adds one log per sphere, which counts twice every direction two caps share. For a
//! binary visibility that would not matter (`0 * 0 = 0`), but a truncated log is smooth: where
//! hundreds of caps pile up, their logs pile up too, and so does the positive ringing lobe of
//! each on the far side. 400 crowded spheres then give a visibility DC of 121 (HYB, order 4)
//! where the largest possible is `sqrt(4 pi) = 3.545` and the truth is 3.07.
//!
//! Seen from the receiver each sphere is a cap (axis, half-angle). Before adding logs, the
//! caps go through a short list, in the order the spheres come:
//! - a cap inside a listed cap is dropped: exact, it changes nothing in the true visibility;
//! - a listed cap inside the new one is replaced by it (exact too);
//! - with [`Overlap::Merge`], when the smallest cap holding both has a solid angle at most
//!   `1 + tolerance` times the larger one's, the listed cap becomes that bounding cap (it
//!   overstates the blocked solid angle by at most `tolerance` of the larger cap).
//!
//! Then the list is settled (merged among itself until it stops shrinking, since a cap grown
//! by a merge may now hold earlier ones) and each listed cap adds its log. When the list is full ([`MERGE_SLOTS`]), further caps
//! are added directly, as [`Overlap::Sum`] would. The greedy order is the sphere order, so every
//! backend makes the same choices. `prt report exp` measures each mode against the exact union
//! of caps; at order 4 with tolerance 0.1 (HYB) the 400-sphere crowd goes from an L2 error of
//! 168 to 0.37, 300 nearly coincident spheres from 18.5 to 0.06, and 64 random spheres from
//! 0.25 to 0.23.

use sh_core::Real;

/// How a receiver's overlapping caps are treated before their logs are added.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Overlap {
    /// Every sphere adds its log (Ren et al. 2006).
    Sum,
    /// A cap inside another is dropped (exact).
    Contained,
    /// As `Contained`, and two caps whose bounding cap exceeds the larger one's solid angle by
    /// at most `tolerance` (a fraction) become that bounding cap.
    Merge {
        /// The allowed growth of the solid angle, a fraction in `(0, 1]`.
        tolerance: f64,
    },
}

/// Caps a receiver's list holds at most, and by default (a scene's `list_slots` may ask
/// for fewer); more are added without merging.
///
/// Every offer is tested against the listed caps, so the lists' cost grows with this. 16
/// measured (`prt bench --series crowd,stiff,default --backends cpu`, 2026-12-24, AVX2):
/// the crowd's accumulate stage 1.8x faster (HYB order 4 432 -> 236 ms) for 1% more
/// full-light error there (7.760e-2 -> 7.843e-2) and none on the default scene, but the
/// stiff cases lost their bound on the sum: HYB order 4 rmse `stiff_scattered_400`
/// 2.85e-2 -> 2.00e-1, `stiff_overlapping_300` 4.29e-2 -> 1.66e-1. So 32 by default, and a
/// scene that knows its skies are not crowded may ask for fewer (`[culling] list_slots`,
/// [`CapList::with_capacity`]): the crowd, HYB order 4, frame 0, `prt render --list-slots
/// 32 / 16 / 8 --reference --reference-rays 428`: accumulate 500 / 356 / 267 ms per frame
/// (means of 3 runs), full-light RMSE 7.759e-2 / 7.843e-2 / 7.898e-2.
pub const MERGE_SLOTS: usize = 32;

/// How far apart, in `cos(a + b) - cos(sep)`, a listed cap and a cluster's bounding cap must
/// be for a kernel to skip that listed cap while it offers the cluster's spheres (the CPU
/// lanes' `ReceiverLists::slots_near`, the GPU kernels' near mask). A cap within the bound is
/// then apart from the listed one by at least about `BOUND_MARGIN^2 / 2` = 5e-5 in the same
/// measure, hundreds of times the f32 rounding of [`absorb`]'s tests, which would pass it by:
/// skipping it changes no decision.
pub const BOUND_MARGIN: f32 = 1e-2;

impl Overlap {
    /// The default: merge within 10% of the solid angle (chosen by `prt report exp`).
    pub const DEFAULT: Overlap = Overlap::Merge { tolerance: 0.1 };

    /// The name scene files and the CLI use (`sum`, `contained`, `merge`).
    pub fn name(self) -> &'static str {
        match self {
            Overlap::Sum => "sum",
            Overlap::Contained => "contained",
            Overlap::Merge { .. } => "merge",
        }
    }

    /// Parses `sum`, `contained` or `merge` (with `tolerance` for `merge`).
    pub fn parse(name: &str, tolerance: f64) -> Result<Self, String> {
        match name {
            "sum" => Ok(Overlap::Sum),
            "contained" => Ok(Overlap::Contained),
            "merge" if tolerance > 0.0 && tolerance <= 1.0 => Ok(Overlap::Merge { tolerance }),
            "merge" => Err(format!("merge tolerance {tolerance} is not in (0, 1]")),
            other => Err(format!(
                "unknown overlap mode '{other}' (sum, contained, merge)"
            )),
        }
    }

    /// The kernels' encoding: negative for `Sum`, 0 for `Contained`, the tolerance for `Merge`.
    pub fn code(self) -> f64 {
        match self {
            Overlap::Sum => -1.0,
            Overlap::Contained => 0.0,
            Overlap::Merge { tolerance } => tolerance,
        }
    }
}

/// One cap seen from a receiver: unit axis, and `cos`, `sin` of its half-angle.
///
/// Every test below is written in these with `+ - * /` and `sqrt` only (no `acos`, `sin`,
/// `cos`), so two backends whose transcendental functions differ by a few ulps still take
/// the same decisions except within rounding of a threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cap<T> {
    /// Unit axis from the receiver.
    pub axis: [T; 3],
    /// `cos` of the half-angle.
    pub cos: T,
    /// `sin` of the half-angle.
    pub sin: T,
}

impl<T: Real> Cap<T> {
    /// The cap of a sphere of `radius` whose center is `offset` (at length `dist > radius`).
    pub fn of_sphere(offset: [T; 3], dist: T, radius: T) -> Self {
        let inv = T::ONE / dist;
        let sin = (radius * inv).min(T::ONE);
        // (1 - s)(1 + s) keeps its digits where s -> 1 (a point on the sphere).
        let cos = ((T::ONE - sin) * (T::ONE + sin)).max(T::ZERO).sqrt();
        Self {
            axis: [offset[0] * inv, offset[1] * inv, offset[2] * inv],
            cos,
            sin,
        }
    }

    /// The half-angle (what the log table is indexed by).
    pub fn half_angle(&self) -> T {
        self.sin.atan2(self.cos)
    }
}

/// A receiver's list of caps.
pub struct CapList<T> {
    caps: [Cap<T>; MERGE_SLOTS],
    len: usize,
    /// Caps it holds at most ([`CapList::with_capacity`]).
    capacity: usize,
    /// Whether any offered cap was absorbed: without that, every pair was already tested
    /// against an unchanged list and settling would change nothing.
    pub(crate) absorbed: bool,
}

impl<T: Real> Default for CapList<T> {
    fn default() -> Self {
        let none = Cap {
            axis: [T::ZERO; 3],
            cos: T::ONE,
            sin: T::ZERO,
        };
        Self {
            caps: [none; MERGE_SLOTS],
            len: 0,
            capacity: MERGE_SLOTS,
            absorbed: false,
        }
    }
}

/// `slots` as a list's capacity; panics outside `1..=MERGE_SLOTS`.
pub(crate) fn checked_capacity(slots: usize) -> usize {
    assert!(
        (1..=MERGE_SLOTS).contains(&slots),
        "an overlap list holds 1..={MERGE_SLOTS} caps, not {slots}"
    );
    slots
}

impl<T: Real> CapList<T> {
    /// An empty list that holds at most `slots` caps (`1..=MERGE_SLOTS`; the default holds
    /// [`MERGE_SLOTS`]): fewer slots, fewer tests per offer, and the caps past them add their
    /// logs unmerged (see [`MERGE_SLOTS`] for the measured trade).
    ///
    /// # Panics
    /// If `slots` is outside `1..=MERGE_SLOTS` (scene files and the CLI refuse such values).
    pub fn with_capacity(slots: usize) -> Self {
        Self {
            capacity: checked_capacity(slots),
            ..Self::default()
        }
    }

    /// Offers `cap` (`code` from [`Overlap::code`], at least 0). `false`: the list is full
    /// and the caller adds the cap itself.
    pub fn offer(&mut self, cap: Cap<T>, code: T) -> bool {
        if absorb(&mut self.caps[..self.len], cap, code) {
            self.absorbed = true;
            return true;
        }
        if self.len == self.capacity {
            return false;
        }
        self.caps[self.len] = cap;
        self.len += 1;
        true
    }

    /// Appends `cap` without testing it (a list copied from [`crate::lanes::ReceiverLists`]).
    pub(crate) fn push(&mut self, cap: Cap<T>) {
        self.caps[self.len] = cap;
        self.len += 1;
    }

    /// Merges the listed caps among themselves until the count stops falling: a cap grown by
    /// a merge may now hold or nearly hold caps listed before it (the greedy pass cannot see
    /// that). In place: the settled prefix never overtakes the cap being read.
    pub fn settle(&mut self, code: T) {
        if !self.absorbed {
            return;
        }
        loop {
            let before = self.len;
            let mut kept = 0;
            for read in 0..self.len {
                let cap = self.caps[read];
                if !absorb(&mut self.caps[..kept], cap, code) {
                    self.caps[kept] = cap;
                    kept += 1;
                }
            }
            self.len = kept;
            if kept == before {
                return;
            }
        }
    }

    /// The listed caps.
    pub fn caps(&self) -> &[Cap<T>] {
        &self.caps[..self.len]
    }
}

/// How far inside the merge's growth limit, in `cos 2t`, [`merge_clearly_too_large`] must
/// find a merge to refuse it (the f32 rounding of the exact test is about 1e-7).
pub const MERGE_TEST_MARGIN: f32 = 1e-4;

/// Whether the merge into a cap of angle `t` (`cos 2t` given, `2t` in `(0, pi)`) grows the
/// larger cap (`sin`, `cos` of its half-angle) by more than `code` in solid angle, clearly:
/// by [`MERGE_TEST_MARGIN`] in `cos 2t`, so that the exact test (`1 - cos t` against
/// `(1 + code) (1 - cos a)`, which needs `cos t`'s square root and two divisions) would
/// refuse it too, and skipping it changes no decision. The test: with `c = 1 - allowed > 0`,
/// `cos t < c` reads `cos 2t < 2 c^2 - 1`, and with `allowed = A / q` (`A = (1 + code)
/// sin^2 a`, `q = 1 + cos a`) `(cos 2t + 1) q^2 < 2 (q - A)^2`. Also on the CPU's lanes
/// (`lanes::merge_refused`) and in the WGSL kernel.
#[inline(always)]
pub fn merge_clearly_too_large<T: Real>(cos_twice: T, sin_a: T, cos_a: T, code: T) -> bool {
    let a = (T::ONE + code) * sin_a * sin_a;
    let q = T::ONE + cos_a;
    let room = q - a;
    a < q
        && (cos_twice + T::ONE + T::from_f64(MERGE_TEST_MARGIN as f64)) * q * q
            < T::from_f64(2.0) * room * room
}

/// Tries to absorb `cap` into one of `listed` (see the module docs); `true` when it did.
///
/// With `sep` the angle between the axes and `a`, `b` the half-angles: one cap holds the
/// other when `sep <= |a - b|`, i.e. `cos sep >= cos(a - b)`; they are apart when
/// `cos sep <= cos(a + b)`. The bounding cap has half-angle `t = (sep + a + b) / 2`, with
/// `cos 2t` and `sin 2t` by the angle-sum formulas and `t < pi/2` when `sin 2t > 0`; its
/// axis is `sin(sep - (t - a)) A + sin(t - a) B`, normalised.
#[inline]
pub fn absorb<T: Real>(listed: &mut [Cap<T>], cap: Cap<T>, code: T) -> bool {
    let half = T::from_f64(0.5);
    for held in listed {
        let cos_sep =
            (held.axis[0] * cap.axis[0] + held.axis[1] * cap.axis[1] + held.axis[2] * cap.axis[2])
                .max(-T::ONE)
                .min(T::ONE);
        let cos_cos = held.cos * cap.cos;
        let sin_sin = held.sin * cap.sin;
        if cos_sep >= cos_cos + sin_sin {
            if cap.sin > held.sin {
                *held = cap;
            }
            return true;
        }
        let cos_sum = cos_cos - sin_sin;
        if code <= T::ZERO || cos_sep <= cos_sum {
            continue;
        }
        let sin_sum = held.sin * cap.cos + held.cos * cap.sin;
        let sin_sep = ((T::ONE - cos_sep) * (T::ONE + cos_sep))
            .max(T::ZERO)
            .sqrt();
        let cos_twice = cos_sep * cos_sum - sin_sep * sin_sum;
        let sin_twice = sin_sep * cos_sum + cos_sep * sin_sum;
        if sin_twice <= T::ZERO {
            continue;
        }
        let larger = if held.sin > cap.sin { *held } else { cap };
        if merge_clearly_too_large(cos_twice, larger.sin, larger.cos, code) {
            continue;
        }
        let cos_t = (half * (T::ONE + cos_twice)).max(T::ZERO).sqrt();
        let sin_t = (half * (T::ONE - cos_twice)).max(T::ZERO).sqrt();
        // 1 - cos x = sin^2 x / (1 + cos x): the solid angle over 2 pi, without cancellation.
        let grown = sin_t * sin_t / (T::ONE + cos_t);
        let allowed = (T::ONE + code) * larger.sin * larger.sin / (T::ONE + larger.cos);
        if grown > allowed {
            continue;
        }
        // along = t - a, from the held axis toward the new one.
        let sin_along = sin_t * held.cos - cos_t * held.sin;
        let cos_along = cos_t * held.cos + sin_t * held.sin;
        let sin_rest = sin_sep * cos_along - cos_sep * sin_along;
        let m = [
            sin_rest * held.axis[0] + sin_along * cap.axis[0],
            sin_rest * held.axis[1] + sin_along * cap.axis[1],
            sin_rest * held.axis[2] + sin_along * cap.axis[2],
        ];
        let norm = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
        if norm > T::from_f64(1e-12) {
            held.axis = [m[0] / norm, m[1] / norm, m[2] / norm];
        }
        held.cos = cos_t;
        held.sin = sin_t;
        return true;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quick refusal only refuses merges the exact growth test refuses (in f32, the
    /// kernels' precision, with caps near the limit among them), and refuses most of those.
    #[test]
    fn the_quick_merge_refusal_agrees_with_the_exact_test() {
        let mut rng = sh_core::sampling::SplitMix64::new(31);
        let (mut refused_quickly, mut refused) = (0, 0);
        for _ in 0..200_000 {
            let code = [0.1f32, 0.5, 1.0][rng.next_u64() as usize % 3];
            let a = rng.range(0.1, 80.0).to_radians() as f32;
            let b = rng.range(0.1, 80.0).to_radians() as f32;
            let sep = (rng.range(0.0, 1.0) * (a + b) as f64) as f32;
            let (cos_sep, sin_sep) = (sep.cos(), sep.sin());
            let (cos_sum, sin_sum) = ((a + b).cos(), (a + b).sin());
            let cos_twice = cos_sep * cos_sum - sin_sep * sin_sum;
            let sin_twice = sin_sep * cos_sum + cos_sep * sin_sum;
            if sin_twice <= 0.0 {
                continue;
            }
            let larger = a.max(b);
            let cos_t = (0.5 * (1.0 + cos_twice)).max(0.0).sqrt();
            let sin_t = (0.5 * (1.0 - cos_twice)).max(0.0).sqrt();
            let grown = sin_t * sin_t / (1.0 + cos_t);
            let allowed = (1.0 + code) * larger.sin() * larger.sin() / (1.0 + larger.cos());
            let quick = merge_clearly_too_large(cos_twice, larger.sin(), larger.cos(), code);
            if quick {
                assert!(
                    grown > allowed,
                    "refused a merge the exact test takes: a {a}, b {b}, sep {sep}, code {code}"
                );
                refused_quickly += 1;
            }
            refused += usize::from(grown > allowed);
        }
        assert!(
            refused_quickly * 10 > refused * 9,
            "{refused_quickly} of {refused} refusals"
        );
    }

    fn cap(axis: [f64; 3], half_angle_deg: f64) -> Cap<f64> {
        let t = half_angle_deg.to_radians();
        let norm = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        Cap {
            axis: axis.map(|c| c / norm),
            cos: t.cos(),
            sin: t.sin(),
        }
    }

    fn degrees(c: &Cap<f64>) -> f64 {
        c.half_angle().to_degrees()
    }

    #[test]
    fn a_cap_inside_another_is_dropped_whichever_comes_first() {
        for code in [0.0, 0.1] {
            let mut list = CapList::default();
            assert!(list.offer(cap([0.0, 0.0, 1.0], 20.0), code));
            assert!(list.offer(cap([0.1, 0.0, 1.0], 5.0), code));
            assert_eq!(list.caps().len(), 1);
            assert!((degrees(&list.caps()[0]) - 20.0).abs() < 1e-9);
            let mut list = CapList::default();
            list.offer(cap([0.1, 0.0, 1.0], 5.0), code);
            list.offer(cap([0.0, 0.0, 1.0], 20.0), code);
            assert_eq!(list.caps().len(), 1);
            assert!((degrees(&list.caps()[0]) - 20.0).abs() < 1e-9);
        }
    }

    #[test]
    fn apart_or_partly_overlapping_caps_stay_without_merging() {
        let mut list = CapList::default();
        list.offer(cap([0.0, 0.0, 1.0], 10.0), 0.0);
        list.offer(cap([1.0, 0.0, 0.0], 10.0), 0.0);
        // 10 degrees apart, 10 degree caps: overlapping, neither inside the other.
        list.offer(
            cap(
                [10f64.to_radians().sin(), 0.0, 10f64.to_radians().cos()],
                10.0,
            ),
            0.0,
        );
        assert_eq!(list.caps().len(), 3);
    }

    #[test]
    fn a_merge_bounds_both_caps_within_the_tolerance() {
        // Two 10 degree caps 1 degree apart: the bounding cap has half-angle 10.5 degrees,
        // 10.25% more solid angle than one of them.
        let tilted = [1f64.to_radians().sin(), 0.0, 1f64.to_radians().cos()];
        for (code, merged) in [(0.05, false), (0.11, true)] {
            let mut list = CapList::default();
            list.offer(cap([0.0, 0.0, 1.0], 10.0), code);
            list.offer(cap(tilted, 10.0), code);
            assert_eq!(list.caps().len() == 1, merged, "tolerance {code}");
            if merged {
                let c = &list.caps()[0];
                assert!((degrees(c) - 10.5).abs() < 1e-9);
                // The axis halfway between the two.
                let mid = 0.5f64.to_radians();
                assert!((c.axis[0] - mid.sin()).abs() < 1e-9 && c.axis[1].abs() < 1e-12);
            }
        }
    }

    #[test]
    fn a_settled_list_has_no_pair_left_to_absorb() {
        // Random crowds of caps: after settling, no listed cap would absorb another.
        let mut rng = sh_core::sampling::SplitMix64::new(16);
        for _ in 0..200 {
            let mut list = CapList::default();
            for _ in 0..24 {
                let d = rng.direction();
                let axis = [0.3 * d[0], 0.3 * d[1], 1.0];
                list.offer(cap(axis, rng.range(1.0, 15.0)), 0.1);
            }
            list.settle(0.1);
            let caps = list.caps().to_vec();
            for (i, a) in caps.iter().enumerate() {
                for (j, b) in caps.iter().enumerate() {
                    if i != j {
                        let mut one = [*a];
                        assert!(!absorb(&mut one, *b, 0.1), "{a:?} would absorb {b:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_full_list_hands_the_cap_back() {
        let mut list = CapList::default();
        for k in 0..MERGE_SLOTS {
            let phi = k as f64 * std::f64::consts::TAU / MERGE_SLOTS as f64;
            assert!(list.offer(cap([phi.cos(), phi.sin(), 0.0], 1.0), 0.1));
        }
        assert!(!list.offer(cap([0.0, 0.0, 1.0], 1.0), 0.1));
        assert_eq!(list.caps().len(), MERGE_SLOTS);
    }

    #[test]
    fn names_parse_back() {
        for overlap in [Overlap::Sum, Overlap::Contained, Overlap::DEFAULT] {
            assert_eq!(Overlap::parse(overlap.name(), 0.1), Ok(overlap));
        }
        assert!(Overlap::parse("merge", 0.0).is_err());
        assert!(Overlap::parse("union", 0.1).is_err());
    }
}
