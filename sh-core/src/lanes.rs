//! SIMD lanes and the instruction set chosen at run time.
//!
//! [`Lanes<N>`] is `N` `f32`s operated on element-wise. It holds no intrinsics: every operation
//! is a loop over a fixed-size array that LLVM turns into one vector instruction when the
//! caller is compiled for a vector instruction set. The kernels that use it are compiled
//! several times, once per [`Isa`] (`#[target_feature]` wrappers around one `#[inline(always)]`
//! body), and [`Isa::active`] picks one when the program runs, so a single portable binary
//! uses AVX2 where the machine has it and a scalar build elsewhere. The same
//! body instantiated without a target feature is the scalar path the tests compare against.
//!
//! Why not `std::simd` (nightly only) or a SIMD crate: the kernels need `+ - * /`, `sqrt`,
//! `min`, `max`, compares and selects, which arrays give portably, and the generated SH
//! code is generic over [`Arith`], which `Lanes` implements, so one generated body
//! evaluates a basis or a product for `N` directions at once.
//!
//! [`LaneMath`] is the same arithmetic in registers for kernels whose every step is a lane
//! operation (the CPU backend's accumulate kernel): [`Lanes`] under [`Portable`], 8 lanes in
//! an AVX register under [`crate::avx2::Avx2`] or 16 in an AVX-512 register under
//! [`crate::avx512::Avx512`], one instruction per operation.
//!
//! No operation fuses a multiply and an add: a lane computes exactly what the scalar code
//! computes, operation for operation, so decisions taken in lanes (a cap inside another, a
//! sphere culled) match the scalar path bit for bit.

use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};
use std::sync::OnceLock;

use crate::Arith;

/// `N` lanes of `f32`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const N: usize>(pub [f32; N]);

/// `N` lanes of a comparison's result.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(transparent)]
pub struct Mask<const N: usize>(pub [bool; N]);

macro_rules! elementwise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for Lanes<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                let mut out = self;
                for k in 0..N {
                    out.0[k] = self.0[k] $op other.0[k];
                }
                out
            }
        }
    };
}
elementwise!(Add, add, +);
elementwise!(Sub, sub, -);
elementwise!(Mul, mul, *);
elementwise!(Div, div, /);

impl<const N: usize> Neg for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut out = self;
        for v in &mut out.0 {
            *v = -*v;
        }
        out
    }
}

impl<const N: usize> AddAssign for Lanes<N> {
    #[inline(always)]
    fn add_assign(&mut self, other: Self) {
        *self = *self + other;
    }
}

impl<const N: usize> SubAssign for Lanes<N> {
    #[inline(always)]
    fn sub_assign(&mut self, other: Self) {
        *self = *self - other;
    }
}

impl<const N: usize> MulAssign for Lanes<N> {
    #[inline(always)]
    fn mul_assign(&mut self, other: Self) {
        *self = *self * other;
    }
}

impl<const N: usize> Arith for Lanes<N> {
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        Self::splat(x as f32)
    }
}

/// How a lanes body runs the generated basis and product on [`Lanes`]: [`Portable`] by
/// `Lanes` arithmetic (any `N`, any target), or [`crate::avx2::Avx2`] on AVX registers
/// (`N = 8`; LLVM does not reliably turn `Lanes` arithmetic on long bodies back into vector
/// code, see [`crate::avx2`]). Both give each lane bit for bit the scalar code's result.
pub trait LaneBasis<const N: usize>: Copy {
    /// [`crate::basis::eval_generated`] at `N` unit directions.
    fn eval<const COEFFS: usize>(
        self,
        x: Lanes<N>,
        y: Lanes<N>,
        z: Lanes<N>,
        out: &mut [Lanes<N>; COEFFS],
    );

    /// [`crate::product::product_generated`] of `N` pairs.
    fn product<const COEFFS: usize>(
        self,
        a: &[Lanes<N>; COEFFS],
        b: &[Lanes<N>; COEFFS],
        out: &mut [Lanes<N>; COEFFS],
    );

    /// [`crate::product::square_generated`] of `N` vectors.
    fn square<const COEFFS: usize>(self, f: &[Lanes<N>; COEFFS], out: &mut [Lanes<N>; COEFFS]);
}

/// [`LaneBasis`] by the generated code over [`Lanes`] arithmetic.
#[derive(Clone, Copy, Debug, Default)]
pub struct Portable;

impl<const N: usize> LaneBasis<N> for Portable {
    #[inline(always)]
    fn eval<const COEFFS: usize>(
        self,
        x: Lanes<N>,
        y: Lanes<N>,
        z: Lanes<N>,
        out: &mut [Lanes<N>; COEFFS],
    ) {
        crate::basis::eval_generated(x, y, z, out)
    }

    #[inline(always)]
    fn product<const COEFFS: usize>(
        self,
        a: &[Lanes<N>; COEFFS],
        b: &[Lanes<N>; COEFFS],
        out: &mut [Lanes<N>; COEFFS],
    ) {
        crate::product::product_generated(a, b, out)
    }

    #[inline(always)]
    fn square<const COEFFS: usize>(self, f: &[Lanes<N>; COEFFS], out: &mut [Lanes<N>; COEFFS]) {
        crate::product::square_generated(f, out)
    }
}

/// Lane arithmetic in registers, for kernels whose every step runs on lanes (the CPU
/// backend's accumulate kernel): [`Portable`] computes on [`Lanes`] (LLVM's vectoriser turns
/// the loops into vector code where it can), [`crate::avx2::Avx2`] on AVX registers, one
/// instruction per operation (measured: `Lanes` loops of a long kernel came out as 128-bit
/// halves with shuffles and spills). Every operation is the scalar one per lane (no fused
/// multiply-add; `min`, `max` as [`f32::min`], [`f32::max`], NaN included; compares false
/// on NaN), so lanes take the scalar path's decisions bit for bit.
pub trait LaneMath<const N: usize>: LaneBasis<N> {
    /// `N` lanes of `f32` in registers.
    type V: Copy
        + Add<Output = Self::V>
        + Sub<Output = Self::V>
        + Mul<Output = Self::V>
        + Div<Output = Self::V>
        + Neg<Output = Self::V>
        + AddAssign
        + SubAssign
        + MulAssign;

    /// Every lane `v`.
    fn splat(self, v: f32) -> Self::V;
    /// From memory.
    fn load(self, lanes: Lanes<N>) -> Self::V;
    /// To memory.
    fn store(self, v: Self::V) -> Lanes<N>;
    /// Square roots.
    fn sqrt(self, v: Self::V) -> Self::V;
    /// Lane-wise [`f32::min`].
    fn min(self, a: Self::V, b: Self::V) -> Self::V;
    /// Lane-wise [`f32::max`].
    fn max(self, a: Self::V, b: Self::V) -> Self::V;
    /// Bit `k` set where `a < b` in lane `k`.
    fn lt(self, a: Self::V, b: Self::V) -> u64;
    /// Bit `k` set where `a <= b` in lane `k`.
    fn le(self, a: Self::V, b: Self::V) -> u64;
    /// `a` in the lanes whose bit is set in `bits`, else `b`.
    fn select(self, bits: u64, a: Self::V, b: Self::V) -> Self::V;
    /// `x` in the lanes where `a < b`, else `y`: [`LaneMath::select`] of [`LaneMath::lt`],
    /// which an instruction set with vector masks does without the bit mask between.
    #[inline(always)]
    fn select_lt(self, a: Self::V, b: Self::V, x: Self::V, y: Self::V) -> Self::V {
        self.select(self.lt(a, b), x, y)
    }
    /// Rounded toward zero to an integer value.
    fn trunc(self, v: Self::V) -> Self::V;
    /// `v.max(lo).min(hi)` lane by lane ([`f32::max`], then [`f32::min`]: NaN gives `lo`),
    /// for bounds `lo <= hi` that are neither NaN nor zero (at a zero bound the zero's sign
    /// could differ; [`crate::avx2::Avx2`] does it in two instructions, not six).
    #[inline(always)]
    fn clamp(self, v: Self::V, lo: f32, hi: f32) -> Self::V {
        self.min(self.max(v, self.splat(lo)), self.splat(hi))
    }
    /// Lane `k` of `out[w]` is `values[rows[k] * W + w]`: row `rows[k]` of a table of rows of
    /// `W` values, a different row per lane (`rows` whole numbers in `[0, 2^24)`). Panics when
    /// a row is past the end of `values`.
    fn gather_rows<const W: usize>(self, values: &[f32], rows: Self::V, out: &mut [Self::V; W]);

    /// Lane `k` of `out[w]` is `values[k * stride + w]`: `N` rows of `W` values, `stride`
    /// apart, the first at `values[0]` (a group of neighbouring vertices' records). Panics
    /// when the last row is past the end of `values`.
    fn load_rows<const W: usize>(self, values: &[f32], stride: usize, out: &mut [Self::V; W]);

    /// The inverse of [`LaneMath::load_rows`] for adjacent rows: lane `k` of `lanes[w]` to
    /// `rows[k * W + w]` (`rows` holds `N * W` values).
    fn store_rows<const W: usize>(self, lanes: &[Self::V; W], rows: &mut [f32]);

    /// Rows `rows[k]` and `rows[k] + 1` of a table of rows of `W` values, the two ends of an
    /// interpolation: [`LaneMath::gather_rows`] of `rows` into `lo` and of `rows + 1` into
    /// `hi`. (One call, as the two rows are adjacent in memory: [`crate::avx2::Avx2`] loads
    /// them per lane in one go.) Panics when a row is past the end of `values`.
    #[inline(always)]
    fn gather_row_pairs<const W: usize>(
        self,
        values: &[f32],
        rows: Self::V,
        lo: &mut [Self::V; W],
        hi: &mut [Self::V; W],
    ) {
        self.gather_rows(values, rows, lo);
        self.gather_rows(values, rows + self.splat(1.0), hi);
    }

    /// [`Lanes::atan2_first_quadrant`] (which is this on [`Portable`]) in registers.
    #[inline(always)]
    fn atan2_first_quadrant(self, y: Self::V, x: Self::V) -> Self::V {
        let (small, large) = (self.min(y, x), self.max(y, x));
        let t = small / self.max(large, self.splat(f32::MIN_POSITIVE));
        // atan(s / l) = pi/4 + atan((s - l) / (s + l)), for s / l > tan(pi/8).
        let tan_eighth = self.splat(0.414_213_57);
        let r = self.select_lt(tan_eighth, t, (small - large) / (small + large), t);
        let z = r * r;
        let poly = (((self.splat(8.053_744_5e-2) * z - self.splat(1.387_768_6e-1)) * z
            + self.splat(1.997_771_1e-1))
            * z
            - self.splat(3.333_295e-1))
            * z
            * r
            + r;
        let angle = self.select_lt(
            tan_eighth,
            t,
            self.splat(std::f32::consts::FRAC_PI_4) + poly,
            poly,
        );
        self.select_lt(x, y, self.splat(std::f32::consts::FRAC_PI_2) - angle, angle)
    }
}

impl<const N: usize> LaneMath<N> for Portable {
    type V = Lanes<N>;

    #[inline(always)]
    fn splat(self, v: f32) -> Lanes<N> {
        Lanes::splat(v)
    }
    #[inline(always)]
    fn load(self, lanes: Lanes<N>) -> Lanes<N> {
        lanes
    }
    #[inline(always)]
    fn store(self, v: Lanes<N>) -> Lanes<N> {
        v
    }
    #[inline(always)]
    fn sqrt(self, v: Lanes<N>) -> Lanes<N> {
        v.sqrt()
    }
    #[inline(always)]
    fn min(self, a: Lanes<N>, b: Lanes<N>) -> Lanes<N> {
        a.min(b)
    }
    #[inline(always)]
    fn max(self, a: Lanes<N>, b: Lanes<N>) -> Lanes<N> {
        a.max(b)
    }
    #[inline(always)]
    fn lt(self, a: Lanes<N>, b: Lanes<N>) -> u64 {
        a.lt(b).bits()
    }
    #[inline(always)]
    fn le(self, a: Lanes<N>, b: Lanes<N>) -> u64 {
        a.le(b).bits()
    }
    #[inline(always)]
    fn select(self, bits: u64, a: Lanes<N>, b: Lanes<N>) -> Lanes<N> {
        Mask::from_fn(|k| bits >> k & 1 != 0).select(a, b)
    }
    #[inline(always)]
    fn trunc(self, v: Lanes<N>) -> Lanes<N> {
        Lanes(v.0.map(f32::trunc))
    }
    #[inline(always)]
    fn load_rows<const W: usize>(self, values: &[f32], stride: usize, out: &mut [Lanes<N>; W]) {
        assert!(
            N > 0 && values.len() >= (N - 1) * stride + W,
            "load_rows: {N} rows of {W}, {stride} apart, in {} values",
            values.len()
        );
        for (k, row) in (0..N).map(|k| (k, &values[k * stride..][..W])) {
            for (o, v) in out.iter_mut().zip(row) {
                o.0[k] = *v;
            }
        }
    }
    #[inline(always)]
    fn store_rows<const W: usize>(self, lanes: &[Lanes<N>; W], rows: &mut [f32]) {
        assert_eq!(rows.len(), N * W, "store_rows: {N} rows of {W}");
        for (k, row) in rows.chunks_exact_mut(W).enumerate() {
            for (r, v) in row.iter_mut().zip(lanes) {
                *r = v.0[k];
            }
        }
    }
    #[inline(always)]
    fn gather_rows<const W: usize>(self, values: &[f32], rows: Lanes<N>, out: &mut [Lanes<N>; W]) {
        for (k, &row) in rows.0.iter().enumerate() {
            let row = &values[row as usize * W..][..W];
            for (o, v) in out.iter_mut().zip(row) {
                o.0[k] = *v;
            }
        }
    }
}

impl<const N: usize> Default for Lanes<N> {
    fn default() -> Self {
        Self::splat(0.0)
    }
}

impl<const N: usize> Lanes<N> {
    /// Every lane `v`.
    #[inline(always)]
    pub fn splat(v: f32) -> Self {
        Self([v; N])
    }

    /// Lane `k` is `f(k)`.
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> f32) -> Self {
        Self(std::array::from_fn(f))
    }

    /// Square roots.
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        let mut out = self;
        for v in &mut out.0 {
            *v = v.sqrt();
        }
        out
    }

    /// Lane-wise `f32::max`.
    #[inline(always)]
    pub fn max(self, other: Self) -> Self {
        let mut out = self;
        for k in 0..N {
            out.0[k] = self.0[k].max(other.0[k]);
        }
        out
    }

    /// Lane-wise `f32::min`.
    #[inline(always)]
    pub fn min(self, other: Self) -> Self {
        let mut out = self;
        for k in 0..N {
            out.0[k] = self.0[k].min(other.0[k]);
        }
        out
    }

    /// `self < other` per lane.
    #[inline(always)]
    pub fn lt(self, other: Self) -> Mask<N> {
        let mut out = Mask([false; N]);
        for k in 0..N {
            out.0[k] = self.0[k] < other.0[k];
        }
        out
    }

    /// `self <= other` per lane.
    #[inline(always)]
    pub fn le(self, other: Self) -> Mask<N> {
        let mut out = Mask([false; N]);
        for k in 0..N {
            out.0[k] = self.0[k] <= other.0[k];
        }
        out
    }

    /// `self > other` per lane.
    #[inline(always)]
    pub fn gt(self, other: Self) -> Mask<N> {
        other.lt(self)
    }

    /// `self >= other` per lane.
    #[inline(always)]
    pub fn ge(self, other: Self) -> Mask<N> {
        other.le(self)
    }

    /// The sum of the lanes, in lane order.
    #[inline(always)]
    pub fn sum(self) -> f32 {
        self.0.iter().sum()
    }

    /// `atan2(y, x)` for `y, x >= 0`, not both 0: the angle in `[0, pi/2]` (Cephes' `atanf`
    /// polynomial after reducing the ratio to `[0, 1]` and then to `|t| <= tan(pi/8)`; within
    /// 3 ulp of `f32::atan2` over the quadrant, which a test checks).
    #[inline(always)]
    pub fn atan2_first_quadrant(y: Self, x: Self) -> Self {
        LaneMath::<N>::atan2_first_quadrant(Portable, y, x)
    }
}

impl<const N: usize> std::ops::Not for Mask<N> {
    type Output = Self;
    /// Set where unset.
    #[inline(always)]
    fn not(self) -> Self {
        let mut out = self;
        for set in &mut out.0 {
            *set = !*set;
        }
        out
    }
}

impl<const N: usize> Mask<N> {
    /// Lane `k` is `f(k)`.
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> bool) -> Self {
        Self(std::array::from_fn(f))
    }

    /// `a` where set, else `b`.
    #[inline(always)]
    pub fn select(self, a: Lanes<N>, b: Lanes<N>) -> Lanes<N> {
        Lanes(std::array::from_fn(
            |k| if self.0[k] { a.0[k] } else { b.0[k] },
        ))
    }

    /// Both set.
    #[inline(always)]
    pub fn and(self, other: Self) -> Self {
        let mut out = self;
        for k in 0..N {
            out.0[k] &= other.0[k];
        }
        out
    }

    /// Either set.
    #[inline(always)]
    pub fn or(self, other: Self) -> Self {
        let mut out = self;
        for k in 0..N {
            out.0[k] |= other.0[k];
        }
        out
    }

    /// Lane `k` as bit `k` (`N <= 64`).
    #[inline(always)]
    pub fn bits(self) -> u64 {
        // Eight lanes at a time: their bytes (0 or 1) as one word, times a constant that
        // moves byte `i` to bit `56 + i` with no two partial products on the same bit, so
        // nothing carries (a loop of shifts compiled to 11% of the accumulate kernel).
        let mut bits = 0;
        for (group, lanes) in self.0.chunks(8).enumerate() {
            let mut bytes = [0u8; 8];
            for (byte, &set) in bytes.iter_mut().zip(lanes) {
                *byte = u8::from(set);
            }
            let packed = u64::from_le_bytes(bytes).wrapping_mul(0x0102_0408_1020_4080) >> 56;
            bits |= packed << (8 * group);
        }
        bits
    }
}

/// An instruction set the CPU kernels are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// The target's baseline (SSE2 on x86-64), no lanes: the reference path.
    Scalar,
    /// x86-64 AVX2 with FMA (x86-64-v3), lanes of 8 in 256-bit registers.
    Avx2,
    /// AVX-512 F, VL, BW and DQ as well (the x86-64-v4 set). The SHEXP accumulate kernel
    /// runs 16 lanes in 512-bit registers here ([`crate::avx512::Avx512`]): its per-group
    /// bookkeeping (lane masks, the overlap lists' slot loop, branches on "any lane") is paid
    /// once per 16 receivers. Measured by `prt report isa` (AVX2 and AVX-512 builds in one
    /// process, in turn; the AVX2 build, the same in both binaries, is the yardstick) on this
    /// project's 2-core Zen 4 VM, which runs 512-bit operations in two halves: the
    /// 1M-receiver plane's accumulate at 0.72-0.88x of AVX2's median time (five runs; the
    /// 8-lane AVX-512 build 0.88-0.94x, three runs), the 20-robot crowd's at 0.73-0.79x
    /// (8 lanes: 0.86-0.92x). The exp kernel keeps lanes of 8 in AVX-512's encodings
    /// (32 registers, compares into mask registers): 16 lanes measured 2.5x slower there
    /// (its products' state no longer fits the registers). The 8-lane encodings against
    /// AVX2: exp 0.86-0.89x and shade 0.89-0.91x on the plane; on the crowd exp 0.67x, shade
    /// 0.84x; shade's 16 lanes no faster there. On a 2-core Zen 5 VM (512-bit operations at
    /// full width), the same report: the plane's accumulate at 0.59-0.81x of AVX2's median
    /// (five runs), the crowd's 0.71x, the default scene's 0.77x; exp 0.69-1.20x and shade's
    /// 8 lanes 0.90-1.25x on the plane (the VM's noise: their fastest rounds within 5% of
    /// AVX2's). There shade's 16 lanes took 0.70-0.73x of its 8 lanes' time on the plane at
    /// order 4, so the shade kernel runs 16 lanes here too.
    /// Kernels without an AVX-512 build of their own run their AVX2 build here.
    Avx512,
}

impl Isa {
    /// Every instruction set, weakest first.
    pub const ALL: [Isa; 3] = [Isa::Scalar, Isa::Avx2, Isa::Avx512];

    /// The name `PRT_CPU_ISA` takes and reports print.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Whether this CPU can run code compiled for `self`.
    pub fn available(self) -> bool {
        match self {
            Isa::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                Isa::Avx2.available()
                    && is_x86_feature_detected!("avx512f")
                    && is_x86_feature_detected!("avx512vl")
                    && is_x86_feature_detected!("avx512bw")
                    && is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Whether `self` runs the lanes paths (every set but [`Isa::Scalar`]; each of them has
    /// AVX2 and FMA, so [`crate::avx2::Avx2`]'s operations run on all).
    pub fn has_lanes(self) -> bool {
        self != Isa::Scalar
    }

    /// The sets with lanes this CPU has, weakest first (the tests hold each to the scalar
    /// path).
    pub fn available_lanes() -> impl Iterator<Item = Isa> {
        Isa::ALL
            .into_iter()
            .filter(|isa| isa.has_lanes() && isa.available())
    }

    /// The sets with lanes that a test suite holds to the scalar path: every one this CPU
    /// has, weakest first. A CPU without AVX2 fails unless `PRT_ALLOW_NO_SIMD=1`, and one
    /// without [`Isa::Avx512`] unless `PRT_ALLOW_NO_AVX512=1` (`scripts/test-all.sh` sets it
    /// where `/proc/cpuinfo` lacks the set and says so): then a loud notice on stderr, never a
    /// silent pass of a build that did not run.
    pub fn lanes_to_test() -> Vec<Isa> {
        let allowed = |name: &str| std::env::var(name).is_ok_and(|v| v == "1");
        for (isa, variable) in [
            (Isa::Avx2, "PRT_ALLOW_NO_SIMD"),
            (Isa::Avx512, "PRT_ALLOW_NO_AVX512"),
        ] {
            if isa.available() {
                continue;
            }
            let name = isa.name();
            if !allowed(variable) {
                panic!(
                    "this CPU has no {name}: its lanes builds cannot be tested (set \
                     {variable}=1 to run without them, loudly)"
                );
            }
            eprintln!(
                "\n!!!!!!!! {name} lanes builds NOT TESTED: this CPU lacks them; {variable}=1 \
                 allowed it. !!!!!!!!\n"
            );
        }
        Isa::available_lanes().collect()
    }

    /// Panics unless this CPU can run code compiled for `self`: the check a kernel makes
    /// before it calls its `#[target_feature]` build.
    pub fn assert_available(self) {
        assert!(
            self.available(),
            "{} is not available on this CPU",
            self.name()
        );
    }

    /// The best instruction set this CPU has.
    pub fn detected() -> Isa {
        Isa::ALL
            .into_iter()
            .rev()
            .find(|isa| isa.available())
            .unwrap_or(Isa::Scalar)
    }

    /// The instruction set the kernels run: [`Isa::detected`], or the one the environment
    /// variable `PRT_CPU_ISA` (`scalar`, `avx2`, `avx512`) names when this CPU has it
    /// (benchmarks and tests compare the paths that way). Decided once per process.
    pub fn active() -> Isa {
        static ACTIVE: OnceLock<Isa> = OnceLock::new();
        *ACTIVE.get_or_init(|| {
            let asked = std::env::var("PRT_CPU_ISA").ok();
            match asked.as_deref().and_then(Isa::parse) {
                Some(isa) if isa.available() => isa,
                _ => Isa::detected(),
            }
        })
    }

    /// Parses a [`Isa::name`].
    pub fn parse(name: &str) -> Option<Isa> {
        Isa::ALL.into_iter().find(|isa| isa.name() == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_compute_what_scalars_compute() {
        let a = Lanes::<8>::from_fn(|k| 0.3 + k as f32);
        let b = Lanes::<8>::from_fn(|k| 1.7 - 0.25 * k as f32);
        let c = (a * b + a - b / a).sqrt().max(b).min(a);
        for k in 0..8 {
            let (x, y) = (a.0[k], b.0[k]);
            assert_eq!(c.0[k], (x * y + x - y / x).sqrt().max(y).min(x));
        }
        assert_eq!(
            a.lt(b).bits(),
            (0..8).fold(0, |m, k| m | (u64::from(a.0[k] < b.0[k]) << k))
        );
        // Every pattern of 12 lanes (a full group of eight and a partial one).
        for pattern in 0..4096u64 {
            let mask = Mask::<12>::from_fn(|k| pattern >> k & 1 != 0);
            assert_eq!(mask.bits(), pattern);
        }
    }

    #[test]
    fn the_quadrant_arc_tangent_is_within_three_ulp_of_libm() {
        let mut worst = 0u32;
        for i in 0..=20_000 {
            let angle = std::f32::consts::FRAC_PI_2 * i as f32 / 20_000.0;
            let (y, x) = (angle.sin().max(0.0), angle.cos().max(0.0));
            let got = Lanes::<4>::atan2_first_quadrant(Lanes::splat(y), Lanes::splat(x)).0[0];
            let want = y.atan2(x);
            let ulps = (got.to_bits() as i64 - want.to_bits() as i64).unsigned_abs() as u32;
            worst = worst.max(if want == 0.0 {
                u32::from(got != 0.0)
            } else {
                ulps
            });
        }
        assert!(worst <= 3, "{worst} ulp");
        let edge = Lanes::<4>::atan2_first_quadrant(
            Lanes([0.0, 1.0, 1e-30, 1.0]),
            Lanes([1.0, 0.0, 1.0, 1e-30]),
        );
        assert_eq!(edge.0[0], 0.0);
        assert_eq!(edge.0[1], std::f32::consts::FRAC_PI_2);
        assert!(edge.0[2] < 1e-29 && edge.0[3] <= std::f32::consts::FRAC_PI_2);
    }

    #[test]
    fn the_active_set_is_one_this_cpu_has() {
        assert!(Isa::active().available());
        assert!(Isa::active() <= Isa::detected());
        for isa in Isa::ALL {
            assert_eq!(Isa::parse(isa.name()), Some(isa));
        }
    }
}
