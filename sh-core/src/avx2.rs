//! The generated basis and product on AVX2 registers, 8 at once, for kernels compiled for
//! [`Isa::Avx2`].
//!
//! Why explicit vectors and not the generated code over [`Lanes`]: `Lanes` arithmetic is
//! loops over arrays that LLVM must turn back into vector instructions (its SLP vectoriser),
//! and it gives up on long, deep bodies: measured, the AVX2 kernels ran the order 5 and 6
//! products and the order 3..8 bases largely as scalar code (order 6: 8 products in 12.6 us,
//! against 1.2 us here). Here every operation of the generated body is one AVX instruction
//! whatever the body's size.
//!
//! The entry point is the [`Avx2`] token, made only where the CPU has AVX2 and FMA
//! ([`Avx2::detect`]); its [`LaneBasis`] methods call this module's
//! `#[target_feature(enable = "avx2,fma")]` functions, which inline into a caller's kernel
//! compiled for AVX2. The register type is private to this module and never leaves those
//! functions, which is what makes its operator impls sound. Multiplies and adds are not fused,
//! so each lane is bit for bit the scalar generated code's result.
//!
//! [`Isa::Avx2`]: crate::lanes::Isa::Avx2

use std::arch::x86_64::{
    __m256, __m256i, _mm256_add_epi32, _mm256_add_ps, _mm256_and_ps, _mm256_and_si256,
    _mm256_blend_ps, _mm256_blendv_ps, _mm256_castsi256_ps, _mm256_cmp_ps, _mm256_cmpeq_epi32,
    _mm256_cmpgt_epi32, _mm256_cvttps_epi32, _mm256_div_ps, _mm256_i32gather_ps,
    _mm256_loadu2_m128, _mm256_loadu_ps, _mm256_maskload_ps, _mm256_max_ps, _mm256_min_ps,
    _mm256_movemask_ps, _mm256_mul_ps, _mm256_mullo_epi32, _mm256_permute2f128_ps,
    _mm256_permutevar8x32_ps, _mm256_round_ps, _mm256_set1_epi32, _mm256_set1_ps,
    _mm256_setr_epi32, _mm256_setzero_ps, _mm256_shuffle_ps, _mm256_sqrt_ps, _mm256_storeu2_m128,
    _mm256_storeu_si256, _mm256_sub_ps, _mm256_unpackhi_ps, _mm256_unpacklo_ps, _mm256_xor_ps,
    _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_LT_OQ, _CMP_UNORD_Q, _MM_FROUND_NO_EXC,
    _MM_FROUND_TO_ZERO,
};
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use crate::basis::eval_generated;
use crate::lanes::{Isa, LaneBasis, LaneMath, Lanes};
use crate::product::{product_generated, square_generated};
use crate::Arith;

/// 8 lanes in one AVX register. Values of this type exist only inside this module's
/// `#[target_feature(enable = "avx2,fma")]` functions, so the CPU running an operator has AVX.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(crate) struct V8(pub(crate) __m256);

impl V8 {
    #[inline(always)]
    fn load(lanes: Lanes<8>) -> V8 {
        // SAFETY: `Lanes<8>` is `repr(transparent)` over `[f32; 8]`, the size of `__m256`;
        // both accept every bit pattern.
        V8(unsafe { std::mem::transmute::<[f32; 8], __m256>(lanes.0) })
    }

    #[inline(always)]
    fn store(self) -> Lanes<8> {
        // SAFETY: as in `load`.
        Lanes(unsafe { std::mem::transmute::<__m256, [f32; 8]>(self.0) })
    }
}

/// The operators of a register type (`V8` here, `F32x8` below; `avx512`'s 16-lane types): a
/// value of each exists only where the CPU has the instructions (see the types' docs), which
/// is what makes them sound.
macro_rules! operator {
    ($ty:ident, $trait:ident, $method:ident, $assign_trait:ident, $assign:ident, $intrinsic:ident) => {
        impl $trait for $ty {
            type Output = $ty;
            #[inline(always)]
            fn $method(self, other: $ty) -> $ty {
                // SAFETY: a value of this type exists only on a CPU with its instructions
                // (see its doc).
                $ty(unsafe { $intrinsic(self.0, other.0) })
            }
        }
        impl $assign_trait for $ty {
            #[inline(always)]
            fn $assign(&mut self, other: $ty) {
                *self = $trait::$method(*self, other);
            }
        }
    };
}
/// `+ - *` (with their assignments) and negation of a register type, by the instruction
/// set's add, sub, mul, xor and broadcast intrinsics.
macro_rules! operators {
    ($ty:ident, $add:ident, $sub:ident, $mul:ident, $xor:ident, $set1:ident) => {
        $crate::avx2::operator!($ty, Add, add, AddAssign, add_assign, $add);
        $crate::avx2::operator!($ty, Sub, sub, SubAssign, sub_assign, $sub);
        $crate::avx2::operator!($ty, Mul, mul, MulAssign, mul_assign, $mul);
        impl Neg for $ty {
            type Output = $ty;
            #[inline(always)]
            fn neg(self) -> $ty {
                // Flipping the sign bit is what scalar negation does, also for zeros and NaNs.
                // SAFETY: as for the operators above.
                $ty(unsafe { $xor(self.0, $set1(-0.0)) })
            }
        }
    };
}
pub(crate) use {operator, operators};

/// The AVX operators.
macro_rules! avx_operators {
    ($ty:ident) => {
        operators!(
            $ty,
            _mm256_add_ps,
            _mm256_sub_ps,
            _mm256_mul_ps,
            _mm256_xor_ps,
            _mm256_set1_ps
        );
    };
}
avx_operators!(V8);

impl Arith for V8 {
    #[inline(always)]
    fn from_f64(x: f64) -> V8 {
        // SAFETY: as for the operators above.
        V8(unsafe { _mm256_set1_ps(x as f32) })
    }
}

/// 8 lanes in one AVX register: [`Avx2`]'s [`LaneMath::V`]. Only [`Avx2`]'s methods make one
/// (no `Default`, no [`Arith`]: no constructor without the token), and the token exists only
/// on a CPU with AVX2 and FMA, so the CPU running an operator has AVX. (The generated code's
/// register type above is a separate, private one: it needs [`Arith::from_f64`], which makes a
/// value without the token.)
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct F32x8(pub(crate) __m256);

avx_operators!(F32x8);

impl Div for F32x8 {
    type Output = F32x8;
    #[inline(always)]
    fn div(self, other: F32x8) -> F32x8 {
        // SAFETY: as for the operators above.
        F32x8(unsafe { _mm256_div_ps(self.0, other.0) })
    }
}

/// Proof that this CPU has AVX2 and FMA: the [`LaneBasis`] that evaluates the generated basis
/// and product on AVX registers, for lanes bodies generic over how they evaluate.
#[derive(Clone, Copy, Debug)]
pub struct Avx2(());

impl Avx2 {
    /// The token, where this CPU has AVX2 and FMA.
    pub fn detect() -> Option<Avx2> {
        Isa::Avx2.available().then_some(Avx2(()))
    }

    /// The token without the check, for code that already runs under
    /// `#[target_feature(enable = "avx2,fma")]`.
    ///
    /// # Safety
    /// This CPU must have AVX2 and FMA.
    #[inline(always)]
    pub unsafe fn new_unchecked() -> Avx2 {
        Avx2(())
    }
}

impl LaneBasis<8> for Avx2 {
    #[inline(always)]
    fn eval<const COEFFS: usize>(
        self,
        x: Lanes<8>,
        y: Lanes<8>,
        z: Lanes<8>,
        out: &mut [Lanes<8>; COEFFS],
    ) {
        // SAFETY: an `Avx2` exists only on a CPU with AVX2 and FMA (its constructors).
        unsafe { eval8(x, y, z, out) }
    }

    #[inline(always)]
    fn product<const COEFFS: usize>(
        self,
        a: &[Lanes<8>; COEFFS],
        b: &[Lanes<8>; COEFFS],
        out: &mut [Lanes<8>; COEFFS],
    ) {
        // SAFETY: as in `eval`.
        unsafe { product8(a, b, out) }
    }

    #[inline(always)]
    fn square<const COEFFS: usize>(self, f: &[Lanes<8>; COEFFS], out: &mut [Lanes<8>; COEFFS]) {
        // SAFETY: as in `eval`.
        unsafe { square8(f, out) }
    }
}

impl Avx2 {
    /// Whether every lane of `rows` is a row number in `0..end` (NaN is not).
    #[inline(always)]
    fn rows_below(self, rows: F32x8, end: usize) -> bool {
        // SAFETY: an `Avx2` exists only on a CPU with AVX2 and FMA (its constructors).
        let inside = unsafe {
            let low = _mm256_cmp_ps::<_CMP_GE_OQ>(rows.0, _mm256_set1_ps(0.0));
            let high = _mm256_cmp_ps::<_CMP_LT_OQ>(rows.0, _mm256_set1_ps(end as f32));
            _mm256_movemask_ps(_mm256_and_ps(low, high))
        };
        inside == 0xFF
    }
}

impl LaneMath<8> for Avx2 {
    type V = F32x8;

    #[inline(always)]
    fn splat(self, v: f32) -> F32x8 {
        // SAFETY: an `Avx2` exists only on a CPU with AVX2 and FMA (its constructors); so do
        // the intrinsics of every method below.
        F32x8(unsafe { _mm256_set1_ps(v) })
    }

    #[inline(always)]
    fn load(self, lanes: Lanes<8>) -> F32x8 {
        F32x8(V8::load(lanes).0)
    }

    #[inline(always)]
    fn store(self, v: F32x8) -> Lanes<8> {
        V8(v.0).store()
    }

    #[inline(always)]
    fn sqrt(self, v: F32x8) -> F32x8 {
        // SAFETY: see `splat`.
        F32x8(unsafe { _mm256_sqrt_ps(v.0) })
    }

    /// As LLVM lowers [`f32::min`] (what the scalar path runs): `minps(b, a)`, and `b` where
    /// `a` is NaN. (The operand order decides which zero comes out of `min(-0, 0)`.)
    #[inline(always)]
    fn min(self, a: F32x8, b: F32x8) -> F32x8 {
        // SAFETY: see `splat`.
        F32x8(unsafe {
            let nan = _mm256_cmp_ps::<_CMP_UNORD_Q>(a.0, a.0);
            _mm256_blendv_ps(_mm256_min_ps(b.0, a.0), b.0, nan)
        })
    }

    /// As [`LaneMath::min`], with `maxps`.
    #[inline(always)]
    fn max(self, a: F32x8, b: F32x8) -> F32x8 {
        // SAFETY: see `splat`.
        F32x8(unsafe {
            let nan = _mm256_cmp_ps::<_CMP_UNORD_Q>(a.0, a.0);
            _mm256_blendv_ps(_mm256_max_ps(b.0, a.0), b.0, nan)
        })
    }

    #[inline(always)]
    fn lt(self, a: F32x8, b: F32x8) -> u64 {
        // SAFETY: see `splat`.
        unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(a.0, b.0)) as u64 }
    }

    #[inline(always)]
    fn le(self, a: F32x8, b: F32x8) -> u64 {
        // SAFETY: see `splat`.
        unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(a.0, b.0)) as u64 }
    }

    #[inline(always)]
    fn select(self, bits: u64, a: F32x8, b: F32x8) -> F32x8 {
        // SAFETY: see `splat`.
        F32x8(unsafe {
            let lane_bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            let set = _mm256_and_si256(_mm256_set1_epi32(bits as i32), lane_bits);
            let mask = _mm256_castsi256_ps(_mm256_cmpeq_epi32(set, lane_bits));
            _mm256_blendv_ps(b.0, a.0, mask)
        })
    }

    /// `maxps(v, lo)` gives its second operand, `lo`, where `v` is NaN, as [`f32::max`]
    /// does; ties give the bound itself, whose sign is not in question (not zero).
    #[inline(always)]
    fn clamp(self, v: F32x8, lo: f32, hi: f32) -> F32x8 {
        debug_assert!(lo <= hi && lo != 0.0 && hi != 0.0, "clamp to [{lo}, {hi}]");
        // SAFETY: see `splat`.
        F32x8(unsafe { _mm256_min_ps(_mm256_max_ps(v.0, _mm256_set1_ps(lo)), _mm256_set1_ps(hi)) })
    }

    /// On the compare's vector mask directly.
    #[inline(always)]
    fn select_lt(self, a: F32x8, b: F32x8, x: F32x8, y: F32x8) -> F32x8 {
        // SAFETY: see `splat`.
        F32x8(unsafe { _mm256_blendv_ps(y.0, x.0, _mm256_cmp_ps::<_CMP_LT_OQ>(a.0, b.0)) })
    }

    #[inline(always)]
    fn trunc(self, v: F32x8) -> F32x8 {
        // SAFETY: see `splat`.
        F32x8(unsafe { _mm256_round_ps::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(v.0) })
    }

    /// By AVX2 gathers, one per value of the row (a load of 8 values per lane and 8x8
    /// transposes measured no faster).
    #[inline(always)]
    fn gather_rows<const W: usize>(self, values: &[f32], rows: F32x8, out: &mut [F32x8; W]) {
        assert!(
            self.rows_below(rows, values.len() / W.max(1)),
            "a gathered row is outside the {} values",
            values.len()
        );
        // SAFETY: every lane's row `r` satisfies `0 <= r < len / W` (checked above, NaN
        // failing), so its truncation `k` reads `values[k * W + w]` with `w < W` in bounds;
        // the CPU has AVX2 (see `splat`).
        unsafe {
            let first =
                _mm256_mullo_epi32(_mm256_cvttps_epi32(rows.0), _mm256_set1_epi32(W as i32));
            for (w, o) in out.iter_mut().enumerate() {
                let index = _mm256_add_epi32(first, _mm256_set1_epi32(w as i32));
                *o = F32x8(_mm256_i32gather_ps::<4>(values.as_ptr(), index));
            }
        }
    }

    /// By 8x8 transposes of 8 values at a time (`rows_to_lanes`).
    #[inline(always)]
    fn load_rows<const W: usize>(self, values: &[f32], stride: usize, out: &mut [F32x8; W]) {
        // SAFETY: see `splat`.
        let lanes = unsafe { rows_to_lanes::<W>(values, stride) };
        for (o, v) in out.iter_mut().zip(lanes) {
            *o = F32x8(v.0);
        }
    }

    /// By 8x8 transposes of 8 values at a time (`lanes_to_rows`).
    #[inline(always)]
    fn store_rows<const W: usize>(self, lanes: &[F32x8; W], rows: &mut [f32]) {
        // SAFETY: see `splat`.
        unsafe { lanes_to_rows::<W>(&lanes.map(|v| V8(v.0)), rows) }
    }

    /// By one unaligned load of the two rows per lane and in-register 8x8 transposes (per
    /// lane the two rows are `2 W` adjacent values); measured on the 1M-receiver plane at
    /// order 4, the 8 gathers of two [`LaneMath::gather_rows`] took a fifth of the
    /// accumulate kernel's time. Each load reads only the lane's own row pair (the last
    /// block of a pair shorter than 8 values by a masked load of a constant count), so one
    /// check of the rows covers every load: a bounds check and branch per lane and block
    /// took a tenth of that kernel's samples.
    #[inline(always)]
    fn gather_row_pairs<const W: usize>(
        self,
        values: &[f32],
        rows: F32x8,
        lo: &mut [F32x8; W],
        hi: &mut [F32x8; W],
    ) {
        // The pair's second row must exist too.
        assert!(
            self.rows_below(rows, (values.len() / W.max(1)).saturating_sub(1)),
            "a gathered row pair is outside the {} values",
            values.len()
        );
        let mut starts = [0i32; 8];
        // SAFETY: see `splat`; `starts` has room for 8 `i32`.
        unsafe {
            let first =
                _mm256_mullo_epi32(_mm256_cvttps_epi32(rows.0), _mm256_set1_epi32(W as i32));
            _mm256_storeu_si256(starts.as_mut_ptr().cast(), first);
        }
        for block in 0..(2 * W).div_ceil(8) {
            // Values of the pair in this block (a constant: `W` is).
            let wanted = (2 * W - 8 * block).min(8);
            let mut loaded = [self.splat(0.0); 8];
            for (load, &start) in loaded.iter_mut().zip(&starts) {
                // SAFETY: every lane's row `k` and `k + 1` lie inside `values` (asserted
                // above, NaN failing), so its pair `start..start + 2 W` (`start = k W`) is in
                // bounds, and this block reads `wanted` values of it from `start + 8 block`;
                // the CPU has AVX2 (see `splat`).
                *load = F32x8(unsafe {
                    let at = values.as_ptr().add(start as usize + 8 * block);
                    if wanted == 8 {
                        _mm256_loadu_ps(at)
                    } else {
                        _mm256_maskload_ps(at, first_lanes(wanted))
                    }
                });
            }
            // SAFETY: see `splat`.
            let columns = unsafe { transpose8(loaded.map(|v| v.0)) };
            for (c, column) in columns.into_iter().enumerate() {
                let w = 8 * block + c;
                if w < W {
                    lo[w] = F32x8(column);
                } else if w < 2 * W {
                    hi[w - W] = F32x8(column);
                }
            }
        }
    }
}

/// The basis of order `sqrt(COEFFS)` (2..=8) at 8 unit directions, lane `k` of
/// `(x, y, z)` being direction `k`: lane `k` of `out[i]` is basis function `i` there, bit for
/// bit [`crate::eval`]'s value.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) fn eval8<const COEFFS: usize>(
    x: Lanes<8>,
    y: Lanes<8>,
    z: Lanes<8>,
    out: &mut [Lanes<8>; COEFFS],
) {
    let mut basis = [V8::from_f64(0.0); COEFFS];
    eval_generated(V8::load(x), V8::load(y), V8::load(z), &mut basis);
    for (out, value) in out.iter_mut().zip(basis) {
        *out = value.store();
    }
}

/// 8 products at once at order `sqrt(COEFFS)` (2..=6): lane `k` of `out` is the product of
/// lane `k` of `a` and `b`, bit for bit [`crate::product`]'s.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) fn product8<const COEFFS: usize>(
    a: &[Lanes<8>; COEFFS],
    b: &[Lanes<8>; COEFFS],
    out: &mut [Lanes<8>; COEFFS],
) {
    let (a, b) = (to_registers(a), to_registers(b));
    let mut product = [V8::from_f64(0.0); COEFFS];
    product_generated(&a, &b, &mut product);
    for (out, value) in out.iter_mut().zip(product) {
        *out = value.store();
    }
}

/// 8 squares at once at order `sqrt(COEFFS)` (2..=6), bit for bit [`crate::square`]'s.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) fn square8<const COEFFS: usize>(f: &[Lanes<8>; COEFFS], out: &mut [Lanes<8>; COEFFS]) {
    let f = to_registers(f);
    let mut square = [V8::from_f64(0.0); COEFFS];
    square_generated(&f, &mut square);
    for (out, value) in out.iter_mut().zip(square) {
        *out = value.store();
    }
}

/// `lanes` as registers, by a loop in the caller's `#[target_feature]` body: LLVM left
/// `[T; N]::map` out of line at the larger orders, a call and copies through memory
/// (`eval_batch_f32` at order 4, by way of the evaluation's own `Lanes`: 2.7-3.1 ns per
/// direction against 1.3-1.7 without, on the Zen 5 VM).
#[inline(always)]
fn to_registers<const N: usize>(lanes: &[Lanes<8>; N]) -> [V8; N] {
    let mut registers = [V8::from_f64(0.0); N];
    for (register, lanes) in registers.iter_mut().zip(lanes) {
        *register = V8::load(*lanes);
    }
    registers
}

/// Rows of [`crate::eval_batch_f32`] on AVX2, 8 directions per generated evaluation; the last
/// `dirs.len() % 8` go through the scalar body (the same operations).
#[target_feature(enable = "avx2,fma")]
pub(crate) fn eval_rows<const COEFFS: usize>(dirs: &[[f32; 3]], out: &mut [f32]) {
    let mut groups = dirs.chunks_exact(8);
    let mut rows = out.chunks_exact_mut(8 * COEFFS);
    for (group, rows) in (&mut groups).zip(&mut rows) {
        let [x, y, z] = deinterleave3(group.try_into().unwrap());
        let mut basis = [V8::from_f64(0.0); COEFFS];
        eval_generated(V8::load(x), V8::load(y), V8::load(z), &mut basis);
        // (Element by element, the extracts cost as much as the evaluation.)
        lanes_to_rows(&basis, rows);
    }
    let tail = groups.remainder();
    let tail_out = rows.into_remainder();
    for (d, row) in tail.iter().zip(tail_out.chunks_exact_mut(COEFFS)) {
        eval_generated::<f32, COEFFS>(d[0], d[1], d[2], row.try_into().unwrap());
    }
}

/// Rows of [`crate::rotation::rotate_once_batch_f32`] on AVX2, 8 rotations per pass, one per
/// lane: rows to lanes and back by [`rows_to_lanes`] and [`lanes_to_rows`], the matrices'
/// entries by gathers, the Euler angles on lanes as [`crate::rotation::once::euler_turns`]
/// computes them (the same correctly rounded square root and division; a select for its
/// branch). The last `mats.len() % 8` rows go through the scalar body.
#[target_feature(enable = "avx2,fma")]
pub(crate) fn rotate_rows<const ORDER: usize, const COEFFS: usize>(
    mats: &[[[f32; 3]; 3]],
    f: &[f32],
    out: &mut [f32],
) {
    let groups = mats.len() / 8;
    // Lane k of the gathers reads matrix k of a group.
    let matrix_index = _mm256_setr_epi32(0, 9, 18, 27, 36, 45, 54, 63);
    for group in 0..groups {
        let flat = mats[group * 8..group * 8 + 8].as_flattened().as_flattened();
        // (Loops, not `from_fn` closures: closures do not inherit the target features.)
        let mut m = [[V8::from_f64(0.0); 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, entry) in row.iter_mut().enumerate() {
                // SAFETY: `flat` holds 72 values; the gather reads `i * 3 + j` plus up to 63.
                *entry = V8(unsafe {
                    _mm256_i32gather_ps::<4>(flat.as_ptr().add(i * 3 + j), matrix_index)
                });
            }
        }
        let turns = euler_turns8(&m);
        let rows = group * 8 * COEFFS..(group + 1) * 8 * COEFFS;
        let lanes = rows_to_lanes::<COEFFS>(&f[rows.clone()], COEFFS);
        let mut rotated = [V8::from_f64(0.0); COEFFS];
        crate::rotation::once::rotate::<V8, ORDER, COEFFS>(&m, turns, &lanes, &mut rotated);
        lanes_to_rows(&rotated, &mut out[rows]);
    }
    for ((m, f), out) in mats[groups * 8..]
        .iter()
        .zip(f[groups * 8 * COEFFS..].chunks_exact(COEFFS))
        .zip(out[groups * 8 * COEFFS..].chunks_exact_mut(COEFFS))
    {
        crate::rotation::rotate_once(ORDER, *m, f, out);
    }
}

/// [`crate::rotation::once::euler_turns`] of 8 rotations, operation for operation.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn euler_turns8(m: &[[V8; 3]; 3]) -> [V8; 6] {
    let (cb, sb) = (
        m[2][2],
        V8(_mm256_sqrt_ps((m[0][2] * m[0][2] + m[1][2] * m[1][2]).0)),
    );
    let positive = _mm256_cmp_ps::<_CMP_GT_OQ>(sb.0, _mm256_setzero_ps());
    let inv = V8(_mm256_div_ps(_mm256_set1_ps(1.0), sb.0));
    let (ca, sa) = (
        V8(_mm256_blendv_ps(
            _mm256_set1_ps(1.0),
            (m[0][2] * inv).0,
            positive,
        )),
        V8(_mm256_blendv_ps(
            _mm256_setzero_ps(),
            (m[1][2] * inv).0,
            positive,
        )),
    );
    let (cg, sg) = (
        cb * (ca * m[0][0] + sa * m[1][0]) - sb * m[2][0],
        ca * m[1][0] - sa * m[0][0],
    );
    [ca, sa, cb, sb, cg, sg]
}

/// `[x, y, z]` of 8 directions stored one after the other: three loads, two blends and one
/// permute per axis (instead of 24 single-element inserts).
#[target_feature(enable = "avx2,fma")]
fn deinterleave3(dirs: &[[f32; 3]; 8]) -> [Lanes<8>; 3] {
    let flat = dirs.as_flattened();
    let load = |at: usize| V8::load(Lanes(flat[at..at + 8].try_into().unwrap())).0;
    let (m0, m1, m2) = (load(0), load(8), load(16));
    // Lane i of `gathered` holds one of the axis' floats, in an order that `order` undoes.
    let axis = |gathered: __m256, order: [i32; 8]| {
        let order = _mm256_setr_epi32(
            order[0], order[1], order[2], order[3], order[4], order[5], order[6], order[7],
        );
        V8(_mm256_permutevar8x32_ps(gathered, order)).store()
    };
    let x = _mm256_blend_ps::<0x24>(_mm256_blend_ps::<0x92>(m0, m1), m2);
    let y = _mm256_blend_ps::<0x49>(_mm256_blend_ps::<0x24>(m0, m1), m2);
    let z = _mm256_blend_ps::<0x92>(_mm256_blend_ps::<0x49>(m0, m1), m2);
    [
        axis(x, [0, 3, 6, 1, 4, 7, 2, 5]),
        axis(y, [1, 4, 7, 2, 5, 0, 3, 6]),
        axis(z, [2, 5, 0, 3, 6, 1, 4, 7]),
    ]
}

/// `COEFFS` coefficients of 8 rows `stride` apart as lanes: lane `k` of `out[c]` is
/// `rows[k * stride + c]` (panics when the last row is past the end of `rows`). By 8x8
/// transposes of 8 coefficients at a time, a row's last block of 4 by 128-bit loads
/// ([`quads_to_lanes`]), one of another width in `1..=7` by masked loads.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn rows_to_lanes<const COEFFS: usize>(rows: &[f32], stride: usize) -> [V8; COEFFS] {
    assert!(
        rows.len() >= 7 * stride + COEFFS,
        "rows_to_lanes: 8 rows of {COEFFS}, {stride} apart, in {} values",
        rows.len()
    );
    let mut out = [V8::from_f64(0.0); COEFFS];
    for start in (0..COEFFS).step_by(8) {
        let width = (COEFFS - start).min(8);
        if width == 4 {
            let quads: [&[f32; 4]; 8] =
                std::array::from_fn(|k| rows[k * stride + start..][..4].try_into().unwrap());
            for (o, column) in out[start..].iter_mut().zip(quads_to_lanes(quads)) {
                *o = V8(column);
            }
            continue;
        }
        let mut block = [_mm256_setzero_ps(); 8];
        for (k, loaded) in block.iter_mut().enumerate() {
            let values = &rows[k * stride + start..][..width];
            *loaded = if width == 8 {
                V8::load(Lanes(values.try_into().unwrap())).0
            } else {
                // SAFETY: the mask enables the `width` lanes `values` holds.
                unsafe { _mm256_maskload_ps(values.as_ptr(), first_lanes(width)) }
            };
        }
        for (o, column) in out[start..].iter_mut().zip(transpose8(block)) {
            *o = V8(column);
        }
    }
    out
}

/// The inverse of [`rows_to_lanes`]: lane `k` of `lanes[c]` to `rows[k * COEFFS + c]`, a
/// row's last block of 4 by 128-bit stores ([`lanes_to_quads`]), one of another width (the
/// last coefficient at orders 3, 5 and 7) value by value: masked stores are microcoded on
/// AMD's cores (`eval_batch_f32` at order 5: 4.6-5.7 -> 2.7-2.9 ns per direction, order 7
/// 7.7-8.6 -> 5.3-6.4, order 3 0.80-0.88 -> 0.97-1.18).
#[target_feature(enable = "avx2,fma")]
#[inline]
fn lanes_to_rows<const COEFFS: usize>(lanes: &[V8; COEFFS], rows: &mut [f32]) {
    assert_eq!(rows.len(), 8 * COEFFS, "lanes_to_rows: 8 rows of {COEFFS}");
    for start in (0..COEFFS).step_by(8) {
        let width = (COEFFS - start).min(8);
        if width == 4 {
            let columns = [0, 1, 2, 3].map(|c| lanes[start + c].0);
            let mut quads = rows[start..].chunks_mut(COEFFS);
            let quads: [&mut [f32; 4]; 8] =
                std::array::from_fn(|_| (&mut quads.next().unwrap()[..4]).try_into().unwrap());
            lanes_to_quads(columns, quads);
            continue;
        }
        if width != 8 {
            for (c, lane) in lanes[start..].iter().enumerate() {
                for (k, value) in lane.store().0.into_iter().enumerate() {
                    rows[k * COEFFS + start + c] = value;
                }
            }
            continue;
        }
        let mut block = [lanes[start].0; 8];
        for (slot, lane) in block.iter_mut().zip(&lanes[start..]) {
            *slot = lane.0;
        }
        for (k, row) in transpose8(block).into_iter().enumerate() {
            let slot: &mut [f32; 8] = (&mut rows[k * COEFFS + start..][..8]).try_into().unwrap();
            *slot = V8(row).store().0;
        }
    }
}

/// Eight rows of 4 (`quads[k]`) as 4 lanes of 8: lane `k` of the `c`-th result is
/// `quads[k][c]`. Rows `k` and `k + 4` share a register (the two 128-bit halves), so a 4x4
/// transpose in each half does it. Rows of 4 (positions, normals, colours, the order-2 and
/// order-6 tails) went by masked loads and stores of 4 of 8 lanes and an 8x8 transpose: on
/// Zen 3 a masked store is microcoded, and the shade kernel's masked loads and stores were
/// its hottest instructions in the profile. (Its time, `shade/cpu/68339` of the backends
/// bench, moved by 2x between runs of either build on the VM this was measured on: no gain
/// could be told from that noise.)
#[target_feature(enable = "avx2,fma")]
#[inline]
fn quads_to_lanes(quads: [&[f32; 4]; 8]) -> [__m256; 4] {
    // SAFETY: each pointer is a `[f32; 4]`'s, 16 readable bytes.
    let pair =
        |lo: &[f32; 4], hi: &[f32; 4]| unsafe { _mm256_loadu2_m128(hi.as_ptr(), lo.as_ptr()) };
    let [a, b, c, d] = [0, 1, 2, 3].map(|k| pair(quads[k], quads[k + 4]));
    let (ab_lo, ab_hi) = (_mm256_unpacklo_ps(a, b), _mm256_unpackhi_ps(a, b));
    let (cd_lo, cd_hi) = (_mm256_unpacklo_ps(c, d), _mm256_unpackhi_ps(c, d));
    [
        _mm256_shuffle_ps::<0x44>(ab_lo, cd_lo),
        _mm256_shuffle_ps::<0xEE>(ab_lo, cd_lo),
        _mm256_shuffle_ps::<0x44>(ab_hi, cd_hi),
        _mm256_shuffle_ps::<0xEE>(ab_hi, cd_hi),
    ]
}

/// The inverse of [`quads_to_lanes`]: lane `k` of `columns[c]` to `quads[k][c]`.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn lanes_to_quads(columns: [__m256; 4], quads: [&mut [f32; 4]; 8]) {
    let [c0, c1, c2, c3] = columns;
    let (lo01, hi01) = (_mm256_unpacklo_ps(c0, c1), _mm256_unpackhi_ps(c0, c1));
    let (lo23, hi23) = (_mm256_unpacklo_ps(c2, c3), _mm256_unpackhi_ps(c2, c3));
    let pairs = [
        _mm256_shuffle_ps::<0x44>(lo01, lo23),
        _mm256_shuffle_ps::<0xEE>(lo01, lo23),
        _mm256_shuffle_ps::<0x44>(hi01, hi23),
        _mm256_shuffle_ps::<0xEE>(hi01, hi23),
    ];
    let [q0, q1, q2, q3, q4, q5, q6, q7] = quads;
    for (pair, (lo, hi)) in pairs
        .into_iter()
        .zip([(q0, q4), (q1, q5), (q2, q6), (q3, q7)])
    {
        // SAFETY: each pointer is a `[f32; 4]`'s, 16 writable bytes.
        unsafe { _mm256_storeu2_m128(hi.as_mut_ptr(), lo.as_mut_ptr(), pair) }
    }
}

/// The mask of the first `count` (`0..=8`) lanes, for masked loads and stores.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn first_lanes(count: usize) -> __m256i {
    _mm256_cmpgt_epi32(
        _mm256_set1_epi32(count as i32),
        _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
    )
}

/// The 8x8 transpose: lane `j` of row `k` of the result is lane `k` of `r[j]`.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn transpose8(r: [__m256; 8]) -> [__m256; 8] {
    let t = [
        _mm256_unpacklo_ps(r[0], r[1]),
        _mm256_unpackhi_ps(r[0], r[1]),
        _mm256_unpacklo_ps(r[2], r[3]),
        _mm256_unpackhi_ps(r[2], r[3]),
        _mm256_unpacklo_ps(r[4], r[5]),
        _mm256_unpackhi_ps(r[4], r[5]),
        _mm256_unpacklo_ps(r[6], r[7]),
        _mm256_unpackhi_ps(r[6], r[7]),
    ];
    let u = [
        _mm256_shuffle_ps::<0x44>(t[0], t[2]),
        _mm256_shuffle_ps::<0xEE>(t[0], t[2]),
        _mm256_shuffle_ps::<0x44>(t[1], t[3]),
        _mm256_shuffle_ps::<0xEE>(t[1], t[3]),
        _mm256_shuffle_ps::<0x44>(t[4], t[6]),
        _mm256_shuffle_ps::<0xEE>(t[4], t[6]),
        _mm256_shuffle_ps::<0x44>(t[5], t[7]),
        _mm256_shuffle_ps::<0xEE>(t[5], t[7]),
    ];
    [
        _mm256_permute2f128_ps::<0x20>(u[0], u[4]),
        _mm256_permute2f128_ps::<0x20>(u[1], u[5]),
        _mm256_permute2f128_ps::<0x20>(u[2], u[6]),
        _mm256_permute2f128_ps::<0x20>(u[3], u[7]),
        _mm256_permute2f128_ps::<0x31>(u[0], u[4]),
        _mm256_permute2f128_ps::<0x31>(u[1], u[5]),
        _mm256_permute2f128_ps::<0x31>(u[2], u[6]),
        _mm256_permute2f128_ps::<0x31>(u[3], u[7]),
    ]
}
