//! Lanes of 16 in AVX-512 registers, for kernels compiled for [`Isa::Avx512`] that run 16
//! receivers at once.
//!
//! The same contract as [`crate::avx2`]'s lanes of 8 (every operation the scalar one per lane,
//! no fused multiply-add, [`f32::min`] and [`f32::max`] with their NaN rules, compares false on
//! NaN), one 512-bit instruction per operation. Why 16 lanes where the cores run 512-bit
//! operations in two 256-bit halves (this project's Zen 4 VM): a kernel's scalar bookkeeping
//! (lane masks, loop control, branches on "any lane") is paid once per group, so per receiver
//! it halves, and the 32 registers hold twice the state per instruction.
//!
//! Row moves (records to lanes and back, table row pairs) run as two halves of 8 through
//! [`crate::avx2`]'s transposes and are joined in one insert (the 8x8 transpose run in both
//! halves of 512-bit registers at once, rows `k` and `k + 8` in one register, has fewer
//! operations but measured no faster in the accumulate kernel).
//!
//! The entry point is the [`Avx512`] token, made only where the CPU has the x86-64-v4 set
//! ([`Avx512::detect`]); register values never leave this module's
//! `#[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]` functions and
//! the kernels compiled with those features, which is what makes the operator impls sound.
//!
//! [`Isa::Avx512`]: crate::lanes::Isa::Avx512

use std::arch::x86_64::{
    __m512, _mm512_add_ps, _mm512_castps256_ps512, _mm512_castps512_ps256, _mm512_cmp_ps_mask,
    _mm512_div_ps, _mm512_extractf32x8_ps, _mm512_insertf32x8, _mm512_mask_blend_ps, _mm512_max_ps,
    _mm512_min_ps, _mm512_mul_ps, _mm512_roundscale_ps, _mm512_set1_ps, _mm512_sqrt_ps,
    _mm512_sub_ps, _mm512_xor_ps, _CMP_LE_OQ, _CMP_LT_OQ, _CMP_UNORD_Q, _MM_FROUND_NO_EXC,
    _MM_FROUND_TO_ZERO,
};
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use crate::avx2::{operators, Avx2, F32x8};
use crate::basis::eval_generated;
use crate::lanes::{Isa, LaneBasis, LaneMath, Lanes};
use crate::product::{product_generated, square_generated};
use crate::Arith;

/// The AVX-512 operators.
macro_rules! avx512_operators {
    ($ty:ident) => {
        operators!(
            $ty,
            _mm512_add_ps,
            _mm512_sub_ps,
            _mm512_mul_ps,
            _mm512_xor_ps,
            _mm512_set1_ps
        );
    };
}

/// 16 lanes in one AVX-512 register, for the generated code (which needs
/// [`Arith::from_f64`]). Values exist only inside this module's `#[target_feature]`
/// functions, so the CPU running an operator has AVX-512.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(crate) struct V16(pub(crate) __m512);

impl V16 {
    #[inline(always)]
    fn load(lanes: Lanes<16>) -> V16 {
        // SAFETY: `Lanes<16>` is `repr(transparent)` over `[f32; 16]`, the size of `__m512`;
        // both accept every bit pattern.
        V16(unsafe { std::mem::transmute::<[f32; 16], __m512>(lanes.0) })
    }

    #[inline(always)]
    fn store(self) -> Lanes<16> {
        // SAFETY: as in `load`.
        Lanes(unsafe { std::mem::transmute::<__m512, [f32; 16]>(self.0) })
    }
}

avx512_operators!(V16);

impl Arith for V16 {
    #[inline(always)]
    fn from_f64(x: f64) -> V16 {
        // SAFETY: as for the operators above.
        V16(unsafe { _mm512_set1_ps(x as f32) })
    }
}

/// 16 lanes in one AVX-512 register: [`Avx512`]'s [`LaneMath::V`]. As [`F32x8`] for
/// [`Avx2`]: only the token's methods make one, and the token exists only on a CPU with the
/// instructions.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct F32x16(__m512);

avx512_operators!(F32x16);

impl Div for F32x16 {
    type Output = F32x16;
    #[inline(always)]
    fn div(self, other: F32x16) -> F32x16 {
        // SAFETY: as for the operators above.
        F32x16(unsafe { _mm512_div_ps(self.0, other.0) })
    }
}

/// Proof that this CPU has AVX-512 F, VL, BW and DQ with AVX2 and FMA ([`Isa::Avx512`]):
/// the [`LaneMath`] of 16 lanes.
#[derive(Clone, Copy, Debug)]
pub struct Avx512(());

impl Avx512 {
    /// The token, where this CPU has [`Isa::Avx512`].
    pub fn detect() -> Option<Avx512> {
        Isa::Avx512.available().then_some(Avx512(()))
    }

    /// The token without the check, for code that already runs under
    /// `#[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]`.
    ///
    /// # Safety
    /// This CPU must have [`Isa::Avx512`].
    #[inline(always)]
    pub unsafe fn new_unchecked() -> Avx512 {
        Avx512(())
    }

    /// The AVX2 token for the halves (every [`Isa::Avx512`] CPU has AVX2 and FMA).
    #[inline(always)]
    fn halves(self) -> Avx2 {
        // SAFETY: an `Avx512` exists only on a CPU with `Isa::Avx512`, which includes AVX2
        // and FMA (`Isa::available`).
        unsafe { Avx2::new_unchecked() }
    }

    /// Lanes 0..8 and 8..16.
    #[inline(always)]
    fn split(self, v: F32x16) -> [F32x8; 2] {
        // SAFETY: see `LaneMath::splat` below.
        unsafe {
            [
                F32x8(_mm512_castps512_ps256(v.0)),
                F32x8(_mm512_extractf32x8_ps::<1>(v.0)),
            ]
        }
    }

    /// The inverse of [`Avx512::split`].
    #[inline(always)]
    fn join(self, [low, high]: [F32x8; 2]) -> F32x16 {
        // SAFETY: see `LaneMath::splat` below.
        F32x16(unsafe { _mm512_insertf32x8::<1>(_mm512_castps256_ps512(low.0), high.0) })
    }
}

impl LaneBasis<16> for Avx512 {
    #[inline(always)]
    fn eval<const COEFFS: usize>(
        self,
        x: Lanes<16>,
        y: Lanes<16>,
        z: Lanes<16>,
        out: &mut [Lanes<16>; COEFFS],
    ) {
        // SAFETY: an `Avx512` exists only on a CPU with `Isa::Avx512` (its constructors).
        unsafe { eval16(x, y, z, out) }
    }

    #[inline(always)]
    fn product<const COEFFS: usize>(
        self,
        a: &[Lanes<16>; COEFFS],
        b: &[Lanes<16>; COEFFS],
        out: &mut [Lanes<16>; COEFFS],
    ) {
        // SAFETY: as in `eval`.
        unsafe { product16(a, b, out) }
    }

    #[inline(always)]
    fn square<const COEFFS: usize>(self, f: &[Lanes<16>; COEFFS], out: &mut [Lanes<16>; COEFFS]) {
        // SAFETY: as in `eval`.
        unsafe { square16(f, out) }
    }
}

impl LaneMath<16> for Avx512 {
    type V = F32x16;

    #[inline(always)]
    fn splat(self, v: f32) -> F32x16 {
        // SAFETY: an `Avx512` exists only on a CPU with `Isa::Avx512` (its constructors); so
        // do the intrinsics of every method below.
        F32x16(unsafe { _mm512_set1_ps(v) })
    }

    #[inline(always)]
    fn load(self, lanes: Lanes<16>) -> F32x16 {
        F32x16(V16::load(lanes).0)
    }

    #[inline(always)]
    fn store(self, v: F32x16) -> Lanes<16> {
        V16(v.0).store()
    }

    #[inline(always)]
    fn sqrt(self, v: F32x16) -> F32x16 {
        // SAFETY: see `splat`.
        F32x16(unsafe { _mm512_sqrt_ps(v.0) })
    }

    /// As [`Avx2`]'s: `minps(b, a)`, and `b` where `a` is NaN.
    #[inline(always)]
    fn min(self, a: F32x16, b: F32x16) -> F32x16 {
        // SAFETY: see `splat`.
        F32x16(unsafe {
            let nan = _mm512_cmp_ps_mask::<_CMP_UNORD_Q>(a.0, a.0);
            _mm512_mask_blend_ps(nan, _mm512_min_ps(b.0, a.0), b.0)
        })
    }

    /// As [`LaneMath::min`], with `maxps`.
    #[inline(always)]
    fn max(self, a: F32x16, b: F32x16) -> F32x16 {
        // SAFETY: see `splat`.
        F32x16(unsafe {
            let nan = _mm512_cmp_ps_mask::<_CMP_UNORD_Q>(a.0, a.0);
            _mm512_mask_blend_ps(nan, _mm512_max_ps(b.0, a.0), b.0)
        })
    }

    #[inline(always)]
    fn lt(self, a: F32x16, b: F32x16) -> u64 {
        // SAFETY: see `splat`.
        u64::from(unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a.0, b.0) })
    }

    #[inline(always)]
    fn le(self, a: F32x16, b: F32x16) -> u64 {
        // SAFETY: see `splat`.
        u64::from(unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a.0, b.0) })
    }

    #[inline(always)]
    fn select(self, bits: u64, a: F32x16, b: F32x16) -> F32x16 {
        // SAFETY: see `splat`.
        F32x16(unsafe { _mm512_mask_blend_ps(bits as u16, b.0, a.0) })
    }

    /// As [`Avx2`]'s: `maxps(v, lo)` gives `lo` where `v` is NaN.
    #[inline(always)]
    fn clamp(self, v: F32x16, lo: f32, hi: f32) -> F32x16 {
        debug_assert!(lo <= hi && lo != 0.0 && hi != 0.0, "clamp to [{lo}, {hi}]");
        // SAFETY: see `splat`.
        F32x16(unsafe { _mm512_min_ps(_mm512_max_ps(v.0, _mm512_set1_ps(lo)), _mm512_set1_ps(hi)) })
    }

    /// On the compare's mask register directly.
    #[inline(always)]
    fn select_lt(self, a: F32x16, b: F32x16, x: F32x16, y: F32x16) -> F32x16 {
        // SAFETY: see `splat`.
        F32x16(unsafe {
            _mm512_mask_blend_ps(_mm512_cmp_ps_mask::<_CMP_LT_OQ>(a.0, b.0), y.0, x.0)
        })
    }

    #[inline(always)]
    fn trunc(self, v: F32x16) -> F32x16 {
        // SAFETY: see `splat`.
        F32x16(unsafe { _mm512_roundscale_ps::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(v.0) })
    }

    /// By the two halves' [`Avx2`] gathers (which check the rows).
    #[inline(always)]
    fn gather_rows<const W: usize>(self, values: &[f32], rows: F32x16, out: &mut [F32x16; W]) {
        let m = self.halves();
        let mut halves = [[m.splat(0.0); W]; 2];
        for (half, rows) in halves.iter_mut().zip(self.split(rows)) {
            m.gather_rows(values, rows, half);
        }
        for (w, o) in out.iter_mut().enumerate() {
            *o = self.join([halves[0][w], halves[1][w]]);
        }
    }

    /// By the two halves' [`Avx2`] transposes.
    #[inline(always)]
    fn load_rows<const W: usize>(self, values: &[f32], stride: usize, out: &mut [F32x16; W]) {
        let m = self.halves();
        let (mut low, mut high) = ([m.splat(0.0); W], [m.splat(0.0); W]);
        m.load_rows(values, stride, &mut low);
        m.load_rows(&values[8 * stride..], stride, &mut high);
        for ((o, low), high) in out.iter_mut().zip(low).zip(high) {
            *o = self.join([low, high]);
        }
    }

    /// By the two halves' [`Avx2`] transposes.
    #[inline(always)]
    fn store_rows<const W: usize>(self, lanes: &[F32x16; W], rows: &mut [f32]) {
        assert_eq!(rows.len(), 16 * W, "store_rows: 16 rows of {W}");
        let m = self.halves();
        let (mut low, mut high) = ([m.splat(0.0); W], [m.splat(0.0); W]);
        for ((lane, low), high) in lanes.iter().zip(&mut low).zip(&mut high) {
            [*low, *high] = self.split(*lane);
        }
        let (first, second) = rows.split_at_mut(8 * W);
        m.store_rows(&low, first);
        m.store_rows(&high, second);
    }

    /// By the two halves' [`Avx2`] row-pair loads and transposes (which check the rows).
    #[inline(always)]
    fn gather_row_pairs<const W: usize>(
        self,
        values: &[f32],
        rows: F32x16,
        lo: &mut [F32x16; W],
        hi: &mut [F32x16; W],
    ) {
        let m = self.halves();
        let mut halves = [[[m.splat(0.0); W]; 2]; 2];
        for (half, rows) in halves.iter_mut().zip(self.split(rows)) {
            let [lo, hi] = half;
            m.gather_row_pairs(values, rows, lo, hi);
        }
        for w in 0..W {
            lo[w] = self.join([halves[0][0][w], halves[1][0][w]]);
            hi[w] = self.join([halves[0][1][w], halves[1][1][w]]);
        }
    }
}

/// `lanes` as registers, by a loop in the caller's `#[target_feature]` body (as
/// `crate::avx2`'s: `[T; N]::map` may stay out of line).
#[inline(always)]
fn to_registers<const N: usize>(lanes: &[Lanes<16>; N]) -> [V16; N] {
    let mut registers = [V16::from_f64(0.0); N];
    for (register, lanes) in registers.iter_mut().zip(lanes) {
        *register = V16::load(*lanes);
    }
    registers
}

/// The basis of order `sqrt(COEFFS)` at 16 unit directions, bit for bit [`crate::eval`]'s.
#[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
#[inline]
fn eval16<const COEFFS: usize>(
    x: Lanes<16>,
    y: Lanes<16>,
    z: Lanes<16>,
    out: &mut [Lanes<16>; COEFFS],
) {
    let mut basis = [V16::from_f64(0.0); COEFFS];
    eval_generated(V16::load(x), V16::load(y), V16::load(z), &mut basis);
    for (out, value) in out.iter_mut().zip(basis) {
        *out = value.store();
    }
}

/// 16 products at once, bit for bit [`crate::product`]'s.
#[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
#[inline]
fn product16<const COEFFS: usize>(
    a: &[Lanes<16>; COEFFS],
    b: &[Lanes<16>; COEFFS],
    out: &mut [Lanes<16>; COEFFS],
) {
    let (a, b) = (to_registers(a), to_registers(b));
    let mut product = [V16::from_f64(0.0); COEFFS];
    product_generated(&a, &b, &mut product);
    for (out, value) in out.iter_mut().zip(product) {
        *out = value.store();
    }
}

/// 16 squares at once, bit for bit [`crate::square`]'s.
#[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
#[inline]
fn square16<const COEFFS: usize>(f: &[Lanes<16>; COEFFS], out: &mut [Lanes<16>; COEFFS]) {
    let f = to_registers(f);
    let mut square = [V16::from_f64(0.0); COEFFS];
    square_generated(&f, &mut square);
    for (out, value) in out.iter_mut().zip(square) {
        *out = value.store();
    }
}
