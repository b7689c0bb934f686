//! One `f32` product or one-shot rotation per call, vectorised inside the call on the widest
//! registers this CPU has.
//!
//! [`crate::product()`] and [`crate::rotate_once`] run the generated straight-line code built
//! for the target's baseline, with the same bits on every machine: the runtime's scalar
//! path, to which the vectorised kernels are held bit for bit, is made of them, and the
//! batched entry points ([`crate::lanes::LaneBasis::product`],
//! [`crate::rotate_once_batch_f32`]) fill their lanes with independent products or
//! rotations. This module is for the caller with one at a time: [`product_f32`] and
//! [`rotate_once_f32`] vectorise inside the one call, on the instruction set
//! [`Isa::active`] names, with fused multiply-adds. Their results agree with the generated
//! code's to `f32` rounding (the tests hold both to the `f64` product and rotation: errors of
//! the same size), not bit for bit, and may differ in the last bits between instruction
//! sets.
//!
//! ## The product by quadrature
//! `(a * b)_i = integral y_i a b dw` is a polynomial of degree `3 (n - 1)` on the sphere, so
//! the Gauss product rule [`SphereQuadrature::exact_for_degree`] of that degree gives it
//! exactly (to rounding), as the Gaunt sum does. The call evaluates `a` and `b` at every
//! node (two matrix-vector products with the tabulated basis, SIMD over nodes: a broadcast
//! coefficient times a row of basis values), multiplies them, and projects back (SIMD over
//! output coefficients: a broadcast weighted value times a row of weighted basis values, in
//! independent accumulator sets so that no long chain of dependent adds forms). At order 6
//! that is 128 nodes and about 14k multiply-adds, five times the generated code's
//! arithmetic, but in 16-wide registers, with no instruction-cache misses (the generated
//! order 6 body is larger than the cache), and its tables data, not code (8 kB at order 4,
//! 42 kB at order 6, within the L1 and L2 data caches), made once per order in `f64` on first
//! use.
//!
//! Measured on this project's Zen 5 VM (one core; 256 products on their own inputs per pass,
//! as DirectXMath's harness runs them; quadrature and generated code alternating in one
//! process, fastest of 200 rounds), AVX-512: the quadrature at order 3 took twice the
//! generated code's time (42 against 21 ns), at order 4 0.65x (52 against 81 ns), 5: 0.48x,
//! 6: 0.13x (the generated order 6 is icache-bound); criterion's one-input rows at 7 and 8
//! about 0.1x. The AVX2 build on the same machine: 0.83x, 0.64x and 0.32x at orders 4..6.
//! So orders below [`QUADRATURE_FROM_ORDER`] run the generated code: order 3 compiled for
//! AVX2 where the CPU has it (VEX encodings, still unfused, so bit for bit [`crate::product()`];
//! 0.78-0.83x of the baseline build's time in three runs), orders 1 and 2 the baseline build
//! itself (there the call's dispatch costs more than the encodings save).
//!
//! Tried and not kept: the parity of the nodes (`y_lm(x, y, -z) = (-1)^(l+m) y_lm(x, y, z)`:
//! the upper half of an even number of rings gives both halves' values from the inputs' even
//! and odd parts, half the multiply-adds), in one process against this build: 0.77x of its
//! time at order 6, 0.44x at 7, 0.68x at 8, but 1.53x at order 4 and 1.55x at 5, and slower
//! again with the node values broadcast from registers and a lane selection per column. And
//! without the parity, the node values broadcast from registers instead of read back from a
//! stored block, the projection unrolled over every node: order 3 at 1.16x of the generated
//! code, order 4 0.87x of this build's time, but order 6 1.23x, and twice as slow on AVX2 at
//! orders 5 and 6.

//! ## The rotation by the recurrence (AVX-512)
//! [`rotate_once_f32`] builds the band matrices as [`crate::Rotation`] does (Ivanic and
//! Ruedenberg's recurrence, in the basis without the Condon-Shortley phase) but a whole
//! column of a band at once, one column per 512-bit register (a band has at most 15 rows),
//! and applies each band as soon as it is built, never storing a matrix. The recurrence's
//! weights `u, v, w` are separable into a row part (a register of constants per band) and a
//! column part (a scalar), and every term reads the previous band's column at one of five
//! lane maps (itself, shifted by one or two lanes, mirrored, mirrored and shifted), so an
//! inner column costs four lane permutes and six multiplies or multiply-adds, and each band
//! depends on the previous one through a chain of about five operations. No square root,
//! no division, no Euler angles: [`crate::rotate_once`]'s turns wait on those. AVX2's 8
//! lanes hold no column past band 3, so [`Isa::Avx2`] runs `rotate_once`. Measured on the
//! Zen 5 VM (256 rotations on their own inputs per pass, in one process against
//! `rotate_once`, fastest of 300 rounds): 0.89x of its time at order 3, 0.69x at 4, 0.64x at
//! 5, 0.57x at 6, 0.77x at 7, 0.79x at 8 (five separate lane maps, mirrored and shifted
//! terms not merged: 0.70-0.73x at orders 4..6; `rotate_once`'s own turns in packed
//! registers: 0.82-0.92x at 4..6 and slower at 2 and 3).

use std::sync::OnceLock;

use crate::basis::eval;
use crate::index::{check_order, num_coeffs, MAX_ORDER};
use crate::lanes::Isa;
use crate::quadrature::SphereQuadrature;

/// `out = a * b` at `order`, vectorised inside the one call on [`Isa::active`]'s registers
/// (see the module doc); the slices hold at least `order * order` values.
///
/// # Panics
/// When `order` is not in `1..=8` or a slice is shorter than `order * order`.
pub fn product_f32(order: usize, a: &[f32], b: &[f32], out: &mut [f32]) {
    // No availability check: the active set is one this CPU has.
    product_on_available(Isa::active(), order, a, b, out);
}

/// [`product_f32`] on a given instruction set (tests and benchmarks compare them).
///
/// # Panics
/// As [`product_f32`], and when this CPU does not have `isa`.
pub fn product_f32_on(isa: Isa, order: usize, a: &[f32], b: &[f32], out: &mut [f32]) {
    isa.assert_available();
    product_on_available(isa, order, a, b, out);
}

/// [`product_f32_on`] for a set this CPU has.
#[inline(always)]
fn product_on_available(isa: Isa, order: usize, a: &[f32], b: &[f32], out: &mut [f32]) {
    check_order(order).expect("product_f32");
    let n = num_coeffs(order);
    let (a, b, out) = (&a[..n], &b[..n], &mut out[..n]);
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if order >= QUADRATURE_FROM_ORDER => {
            // SAFETY: this CPU has the set (the callers' contract), the order is in range
            // and the slices hold `order * order`.
            unsafe { x86::product_avx512(order, a, b, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 if order >= QUADRATURE_FROM_ORDER => {
            // SAFETY: as above.
            unsafe { x86::product_avx2(order, a, b, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 | Isa::Avx512 if order == 3 => {
            // SAFETY: as above.
            unsafe { x86::generated_order3_avx2(a, b, out) }
        }
        _ => crate::product(order, a, b, out),
    }
}

/// The lowest order the quadrature product runs at (below it the generated code is faster:
/// the module doc's measurements).
pub const QUADRATURE_FROM_ORDER: usize = 4;

/// Floats in a table block: one AVX-512 register, two AVX2 ones.
const BLOCK: usize = 16;

/// A block of table values aligned to a cache line, so no register load splits one.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Block([f32; BLOCK]);

/// The degree of `integral y_i a b` at `order`: the product rule's.
const fn product_degree(order: usize) -> usize {
    3 * (order - 1)
}

/// Nodes of [`SphereQuadrature::exact_for_degree`]`(degree)` (`degree / 2 + 1` rings of
/// `degree + 1`).
const fn product_nodes(order: usize) -> usize {
    let degree = product_degree(order);
    (degree / 2 + 1) * (degree + 1)
}

/// Blocks per basis row (the nodes, zero past the rule's).
const fn node_blocks(order: usize) -> usize {
    product_nodes(order).div_ceil(BLOCK)
}

/// Blocks per projection row (the coefficients, zero past `order * order`).
const fn coefficient_blocks(order: usize) -> usize {
    (order * order).div_ceil(BLOCK)
}

/// The quadrature product's tables at one order.
struct ProductTable {
    /// Nodes of the rule (rows past them are zero in both tables).
    nodes: usize,
    /// `y_j` at every node: row `j` of [`node_blocks`] blocks.
    basis: Vec<Block>,
    /// `w_q y_i` at node `q`: row `q` (every padded node's) of [`coefficient_blocks`] blocks.
    projection: Vec<Block>,
}

fn product_table(order: usize) -> &'static ProductTable {
    static TABLES: [OnceLock<ProductTable>; MAX_ORDER + 1] =
        [const { OnceLock::new() }; MAX_ORDER + 1];
    TABLES[order].get_or_init(|| {
        let rule = SphereQuadrature::exact_for_degree(product_degree(order));
        assert_eq!(rule.len(), product_nodes(order), "the product rule's size");
        let n = num_coeffs(order);
        let (rows, columns) = (node_blocks(order), coefficient_blocks(order));
        let mut basis = vec![Block([0.0; BLOCK]); n * rows];
        let mut projection = vec![Block([0.0; BLOCK]); rows * BLOCK * columns];
        let mut y = vec![0.0f64; n];
        for (q, (direction, weight)) in rule.directions.iter().zip(&rule.weights).enumerate() {
            eval(order, *direction, &mut y);
            for (j, &value) in y.iter().enumerate() {
                basis[j * rows + q / BLOCK].0[q % BLOCK] = value as f32;
                projection[q * columns + j / BLOCK].0[j % BLOCK] = (weight * value) as f32;
            }
        }
        ProductTable {
            nodes: rule.len(),
            basis,
            projection,
        }
    })
}

/// `out = D(m) f`, the rotation [`crate::rotate_once`] applies (`m` row-major, a rotation),
/// vectorised inside the one call where [`Isa::active`] is [`Isa::Avx512`] and `order` is 3
/// or more (see the module doc), else `rotate_once` itself.
///
/// # Panics
/// When `order` is not in `1..=8` or a slice is shorter than `order * order`.
pub fn rotate_once_f32(order: usize, m: [[f32; 3]; 3], f: &[f32], out: &mut [f32]) {
    // No availability check: the active set is one this CPU has.
    rotate_on_available(Isa::active(), order, m, f, out);
}

/// [`rotate_once_f32`] on a given instruction set (tests and benchmarks compare them).
///
/// # Panics
/// As [`rotate_once_f32`], and when this CPU does not have `isa`.
pub fn rotate_once_f32_on(isa: Isa, order: usize, m: [[f32; 3]; 3], f: &[f32], out: &mut [f32]) {
    isa.assert_available();
    rotate_on_available(isa, order, m, f, out);
}

/// [`rotate_once_f32_on`] for a set this CPU has.
#[inline(always)]
fn rotate_on_available(isa: Isa, order: usize, m: [[f32; 3]; 3], f: &[f32], out: &mut [f32]) {
    check_order(order).expect("rotate_once_f32");
    let n = num_coeffs(order);
    let (f, out) = (&f[..n], &mut out[..n]);
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if order >= RECURRENCE_FROM_ORDER => {
            // SAFETY: this CPU has the set (the callers' contract), the order is in range
            // and the slices hold `order * order`.
            unsafe { x86::rotate_avx512(order, &m, f, out) }
        }
        _ => crate::rotate_once(order, m, f, out),
    }
}

/// The lowest order the vectorised recurrence rotates at (at order 2 the generated code's
/// nine multiply-adds are as fast).
pub const RECURRENCE_FROM_ORDER: usize = 3;

/// One band's constants for the vectorised Ivanic-Ruedenberg recurrence (`l >= 2`, basis
/// without the Condon-Shortley phase): output lane `k = m + l` of a column takes the
/// previous band's column at four lane maps (`k - 1`, `k - 2`, `2l - k`, `2l - 2 - k`; and
/// `k` itself) with these weights, the parts of the recurrence's `u, v, w` that depend on
/// the row; the column's part is `scale[n + l]` (the weights are separable:
/// `u(l, m, n) = u'(m) / sqrt(d(n))` and likewise `v`, `w`).
struct RecurrenceBand {
    /// The lane maps [`SHIFT1`], [`SHIFT2`], [`MIRROR0`], [`MIRROR2`] (clamped in range where
    /// their weight is zero).
    maps: [LaneMap; 4],
    /// Weights [`ON_P0_SHIFT1`] .. [`ON_PM_MIRROR2`].
    weights: [Block; 5],
    /// `1 / sqrt(d(n))` per column `n + l`.
    scale: [f32; BLOCK],
    /// `(-1)^m` per lane, the Condon-Shortley conjugation.
    sign: Block,
}

/// A lane permutation, aligned for one register load.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct LaneMap([i32; BLOCK]);

/// Lane maps of a previous column: output lane `k` reads lane `k - 1`, `k - 2`, `2l - k` or
/// `2l - 2 - k`.
const SHIFT1: usize = 0;
const SHIFT2: usize = 1;
const MIRROR0: usize = 2;
const MIRROR2: usize = 3;
/// Weights: `P0` through [`SHIFT1`] (the `U` term); `P1` as it is and through [`SHIFT2`];
/// `P-1` through [`MIRROR0`] and [`MIRROR2`] (the `V` and `W` terms).
const ON_P0_SHIFT1: usize = 0;
const ON_P1: usize = 1;
const ON_P1_SHIFT2: usize = 2;
const ON_PM_MIRROR0: usize = 3;
const ON_PM_MIRROR2: usize = 4;

fn recurrence_bands() -> &'static [RecurrenceBand] {
    static BANDS: OnceLock<Vec<RecurrenceBand>> = OnceLock::new();
    BANDS.get_or_init(|| (0..MAX_ORDER).map(recurrence_band).collect())
}

fn recurrence_band(l: usize) -> RecurrenceBand {
    let mut band = RecurrenceBand {
        maps: [LaneMap([0; BLOCK]); 4],
        weights: [Block([0.0; BLOCK]); 5],
        scale: [0.0; BLOCK],
        sign: Block([0.0; BLOCK]),
    };
    if l < 2 {
        return band;
    }
    let li = l as i32;
    let top = 2 * li;
    let column_factor = |n: i32| -> f64 {
        let d = if n.abs() == li {
            2 * li * (2 * li - 1)
        } else {
            (li + n) * (li - n)
        };
        (d as f64).sqrt()
    };
    for n in -li..=li {
        band.scale[(n + li) as usize] = (1.0 / column_factor(n)) as f32;
    }
    for k in 0..=top {
        let lane = k as usize;
        let clamp = |p: i32| p.clamp(0, top - 2);
        band.maps[SHIFT1].0[lane] = clamp(k - 1);
        band.maps[SHIFT2].0[lane] = clamp(k - 2);
        band.maps[MIRROR0].0[lane] = clamp(top - k);
        band.maps[MIRROR2].0[lane] = clamp(top - 2 - k);
    }
    for m in -li..=li {
        let k = m + li;
        let lane = k as usize;
        band.sign.0[lane] = if m % 2 == 0 { 1.0 } else { -1.0 };
        let [u, v, w] = crate::rotation::recurrence_weights(l, m, 0).map(|x| x * column_factor(0));
        // A term `value * P_i[a]`: the lane map of the previous column that reads `a` (its
        // lane `a + l - 1`) into lane `k`.
        let mut add = |i: i32, a: i32, value: f64| {
            let p = a + li - 1;
            let slot = match i {
                0 => ON_P0_SHIFT1,
                1 if p == k => ON_P1,
                1 => ON_P1_SHIFT2,
                _ if p == top - k => ON_PM_MIRROR0,
                _ => ON_PM_MIRROR2,
            };
            debug_assert!(match slot {
                ON_P0_SHIFT1 => p == k - 1,
                ON_P1_SHIFT2 => p == k - 2,
                ON_PM_MIRROR2 => p == top - 2 - k,
                _ => true,
            });
            band.weights[slot].0[lane] += value as f32;
        };
        // The terms of `crate::rotation`'s `build_band`, row `m`.
        if m.abs() < li {
            add(0, m, u);
        }
        match m {
            0 => {
                add(1, 1, v);
                add(-1, -1, v);
            }
            1 => add(1, 0, v),
            -1 => add(-1, 0, v),
            m if m > 0 => {
                add(1, m - 1, v);
                add(-1, -m + 1, -v);
            }
            m => {
                add(1, m + 1, v);
                add(-1, -m - 1, v);
            }
        }
        if m != 0 && m.abs() < li - 1 {
            if m > 0 {
                add(1, m + 1, w);
                add(-1, -m - 1, w);
            } else {
                add(1, m - 1, w);
                add(-1, -m + 1, -w);
            }
        }
    }
    band
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::{
        __m256, __m512, _mm256_add_ps, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_mul_ps,
        _mm256_set1_ps, _mm256_setzero_ps, _mm256_storeu_ps, _mm512_add_ps, _mm512_fmadd_ps,
        _mm512_fnmadd_ps, _mm512_load_ps, _mm512_load_si512, _mm512_loadu_ps,
        _mm512_mask_storeu_ps, _mm512_mul_ps, _mm512_permutexvar_ps, _mm512_set1_ps,
        _mm512_setr_ps, _mm512_setzero_ps, _mm512_storeu_ps,
    };

    use super::{
        coefficient_blocks, node_blocks, product_table, recurrence_bands, Block, LaneMap,
        ProductTable, RecurrenceBand, BLOCK, ON_P0_SHIFT1, ON_P1, ON_P1_SHIFT2, ON_PM_MIRROR0,
        ON_PM_MIRROR2,
    };

    /// A register of `f32` lanes. Values exist only inside this module's
    /// `#[target_feature]` functions (the types are private to it), so the CPU running an
    /// operation has its instructions: what makes the safe methods sound.
    trait Register: Copy {
        const LANES: usize;
        fn zero() -> Self;
        fn splat(x: f32) -> Self;
        /// # Safety
        /// `p` points at `LANES` readable floats.
        unsafe fn load(p: *const f32) -> Self;
        /// # Safety
        /// `p` points at `LANES` writable floats.
        unsafe fn store(self, p: *mut f32);
        fn mul(self, other: Self) -> Self;
        fn add(self, other: Self) -> Self;
        /// `self * factor + addend`, rounded once.
        fn mul_add(self, factor: Self, addend: Self) -> Self;
    }

    #[derive(Clone, Copy)]
    struct Ymm(__m256);

    #[derive(Clone, Copy)]
    struct Zmm(__m512);

    /// A [`Register`] impl over one instruction set's intrinsics.
    macro_rules! register {
        ($ty:ident, $lanes:literal, $zero:ident, $set1:ident, $load:ident, $store:ident,
         $mul:ident, $add:ident, $fmadd:ident) => {
            impl Register for $ty {
                const LANES: usize = $lanes;
                #[inline(always)]
                fn zero() -> Self {
                    // SAFETY: see the trait's doc: values and calls exist only where the CPU
                    // has the set; so for every method here.
                    $ty(unsafe { $zero() })
                }
                #[inline(always)]
                fn splat(x: f32) -> Self {
                    // SAFETY: as in `zero`.
                    $ty(unsafe { $set1(x) })
                }
                #[inline(always)]
                unsafe fn load(p: *const f32) -> Self {
                    // SAFETY: the caller's contract, and the set as in `zero`.
                    $ty(unsafe { $load(p) })
                }
                #[inline(always)]
                unsafe fn store(self, p: *mut f32) {
                    // SAFETY: as in `load`.
                    unsafe { $store(p, self.0) }
                }
                #[inline(always)]
                fn mul(self, other: Self) -> Self {
                    // SAFETY: as in `zero`.
                    $ty(unsafe { $mul(self.0, other.0) })
                }
                #[inline(always)]
                fn add(self, other: Self) -> Self {
                    // SAFETY: as in `zero`.
                    $ty(unsafe { $add(self.0, other.0) })
                }
                #[inline(always)]
                fn mul_add(self, factor: Self, addend: Self) -> Self {
                    // SAFETY: as in `zero`.
                    $ty(unsafe { $fmadd(self.0, factor.0, addend.0) })
                }
            }
        };
    }
    register!(
        Ymm,
        8,
        _mm256_setzero_ps,
        _mm256_set1_ps,
        _mm256_loadu_ps,
        _mm256_storeu_ps,
        _mm256_mul_ps,
        _mm256_add_ps,
        _mm256_fmadd_ps
    );
    register!(
        Zmm,
        16,
        _mm512_setzero_ps,
        _mm512_set1_ps,
        _mm512_loadu_ps,
        _mm512_storeu_ps,
        _mm512_mul_ps,
        _mm512_add_ps,
        _mm512_fmadd_ps
    );

    /// The largest divisor of `vectors` that is at most `max`: node vectors per pass, so that
    /// a pass's values of `a` and `b` stay in registers.
    const fn chunk(vectors: usize, max: usize) -> usize {
        let mut c = max;
        while !vectors.is_multiple_of(c) {
            c -= 1;
        }
        c
    }

    /// Independent accumulator sets for the projection: enough chains to hide the
    /// multiply-add latency, few enough to stay in registers.
    const fn sets(vectors_per_row: usize, registers: usize) -> usize {
        let mut s = 8;
        while s > 1 && s * vectors_per_row > registers / 2 {
            s /= 2;
        }
        s
    }

    /// The quadrature product on registers of type `R`: `N` coefficients, node vectors in
    /// passes of `CHUNK`, `COLUMNS` register rows per projection row, `SETS` accumulator sets.
    ///
    /// # Safety
    /// `table` is `product_table` of the order with `N` coefficients, and `R::LANES` divides
    /// [`BLOCK`].
    #[inline(always)]
    unsafe fn product_body<
        R: Register,
        const N: usize,
        const CHUNK: usize,
        const COLUMNS: usize,
        const SETS: usize,
    >(
        table: &ProductTable,
        a: &[f32; N],
        b: &[f32; N],
        out: &mut [f32; N],
    ) {
        let lanes = R::LANES;
        let node_vectors = table.basis.len() / N * BLOCK / lanes;
        let row = table.projection.len() * BLOCK / (node_vectors * lanes);
        debug_assert!(COLUMNS * lanes <= row && node_vectors.is_multiple_of(CHUNK));
        let basis = table.basis.as_ptr().cast::<f32>();
        let projection = table.projection.as_ptr().cast::<f32>();
        let mut sums = [[R::zero(); COLUMNS]; SETS];
        let mut values = [0.0f32; 8 * BLOCK];
        for pass in (0..node_vectors).step_by(CHUNK) {
            let (mut at_a, mut at_b) = ([R::zero(); CHUNK], [R::zero(); CHUNK]);
            for j in 0..N {
                let (coefficient_a, coefficient_b) = (R::splat(a[j]), R::splat(b[j]));
                for v in 0..CHUNK {
                    // SAFETY: row `j` holds `node_vectors` vectors and `pass + v` is below
                    // that (`CHUNK` divides it).
                    let y = unsafe { R::load(basis.add((j * node_vectors + pass + v) * lanes)) };
                    at_a[v] = y.mul_add(coefficient_a, at_a[v]);
                    at_b[v] = y.mul_add(coefficient_b, at_b[v]);
                }
            }
            for v in 0..CHUNK {
                // SAFETY: `CHUNK * lanes <= 8 * BLOCK` (`chunk`'s maxima below).
                unsafe {
                    at_a[v]
                        .mul(at_b[v])
                        .store(values.as_mut_ptr().add(v * lanes))
                };
            }
            let first = pass * lanes;
            // Nodes past the rule's are zero rows; the count rounds up to whole sets, which
            // stay within the pass (`SETS` divides `CHUNK * lanes`).
            let count = table
                .nodes
                .saturating_sub(first)
                .min(CHUNK * lanes)
                .next_multiple_of(SETS);
            for q in (0..count).step_by(SETS) {
                for (s, sum) in sums.iter_mut().enumerate() {
                    let value = R::splat(values[q + s]);
                    // SAFETY: node `first + q + s` is below the padded node count, and each
                    // row has `row >= COLUMNS * lanes` floats.
                    let at = unsafe { projection.add((first + q + s) * row) };
                    for (c, sum) in sum.iter_mut().enumerate() {
                        // SAFETY: as above.
                        *sum = unsafe { R::load(at.add(c * lanes)) }.mul_add(value, *sum);
                    }
                }
            }
        }
        // Pairwise, so the sets' sum is a tree of depth log2(SETS), not a chain.
        let mut width = SETS;
        while width > 1 {
            width /= 2;
            for s in 0..width {
                let upper = sums[s + width];
                for (sum, other) in sums[s].iter_mut().zip(upper) {
                    *sum = sum.add(other);
                }
            }
        }
        let total = sums[0];
        let mut result = [0.0f32; 4 * BLOCK];
        for (c, t) in total.iter().enumerate() {
            // SAFETY: `COLUMNS * lanes <= 64` for every order up to 8.
            unsafe { t.store(result.as_mut_ptr().add(c * lanes)) };
        }
        out.copy_from_slice(&result[..N]);
    }

    /// The instantiations per order of [`product_body`] for one register type.
    macro_rules! product_orders {
        ($reg:ty, $lanes:literal, $max_chunk:literal, $registers:literal, $order:expr,
         $a:expr, $b:expr, $out:expr; $($o:literal => $n:literal),*) => {
            match $order {
                $($o => {
                    const VECTORS: usize = node_blocks($o) * BLOCK / $lanes;
                    const COLUMNS: usize = ($n as usize).div_ceil($lanes);
                    // SAFETY: the table of this order; `$lanes` divides `BLOCK`.
                    unsafe {
                        product_body::<
                            $reg,
                            $n,
                            { chunk(VECTORS, $max_chunk) },
                            COLUMNS,
                            { sets(COLUMNS, $registers) },
                        >(
                            product_table($o),
                            $a.try_into().unwrap(),
                            $b.try_into().unwrap(),
                            $out.try_into().unwrap(),
                        )
                    }
                })*
                _ => unreachable!("product order {}", $order),
            }
        };
    }

    /// # Safety
    /// This CPU has AVX-512 (F, VL, BW, DQ), AVX2 and FMA; `order` in `4..=8`, slices of
    /// `order * order`.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
    pub(super) unsafe fn product_avx512(order: usize, a: &[f32], b: &[f32], out: &mut [f32]) {
        const _: () = assert!(coefficient_blocks(8) * BLOCK <= 4 * BLOCK);
        product_orders!(Zmm, 16, 8, 32, order, a, b, out;
            4 => 16, 5 => 25, 6 => 36, 7 => 49, 8 => 64)
    }

    /// The generated order 3 product compiled for AVX2 (VEX encodings; its multiplies and
    /// adds stay unfused, so its bits are [`crate::product()`]'s).
    ///
    /// # Safety
    /// This CPU has AVX2 and FMA; slices of 9.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn generated_order3_avx2(a: &[f32], b: &[f32], out: &mut [f32]) {
        crate::product::product_generated::<f32, 9>(
            a.try_into().unwrap(),
            b.try_into().unwrap(),
            out.try_into().unwrap(),
        )
    }

    /// # Safety
    /// This CPU has AVX2 and FMA; `order` in `4..=8`, slices of `order * order`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn product_avx2(order: usize, a: &[f32], b: &[f32], out: &mut [f32]) {
        product_orders!(Ymm, 8, 4, 16, order, a, b, out;
            4 => 16, 5 => 25, 6 => 36, 7 => 49, 8 => 64)
    }

    /// `map` applied to `v`'s lanes.
    ///
    /// # Safety
    /// This CPU has AVX-512 F.
    #[inline(always)]
    unsafe fn remap(map: &LaneMap, v: __m512) -> __m512 {
        // SAFETY: the caller's contract; `LaneMap` is 64 aligned bytes.
        unsafe { _mm512_permutexvar_ps(_mm512_load_si512(map.0.as_ptr().cast()), v) }
    }

    /// # Safety
    /// This CPU has AVX-512 F.
    #[inline(always)]
    unsafe fn block(b: &Block) -> __m512 {
        // SAFETY: the caller's contract; `Block` is 64 aligned bytes.
        unsafe { _mm512_load_ps(b.0.as_ptr()) }
    }

    /// Band `L`'s columns (lanes `m + L`, without the Condon-Shortley phase) from band
    /// `L - 1`'s (`previous`, `2L - 1` of them) and band 1 `r` (`r[i + 1][j + 1] = R1(i, j)`):
    /// the recurrence's `P_i` of an inner column is `R1(i, 0)` times the previous column, of
    /// the two outer ones a combination of the previous outer columns.
    ///
    /// # Safety
    /// This CPU has AVX-512 F; `2 <= L <= 7`.
    #[inline(always)]
    unsafe fn next_band<const L: usize>(
        previous: &[__m512; BLOCK],
        r: &[[f32; 3]; 3],
        band: &RecurrenceBand,
    ) -> [__m512; BLOCK] {
        // SAFETY: the caller's contract.
        unsafe {
            let mut columns = [_mm512_setzero_ps(); BLOCK];
            let [shift1, shift2, mirror0, mirror2] = &band.maps;
            let w = &band.weights;
            let (r00, r10, rm0) = (
                _mm512_set1_ps(r[1][1]),
                _mm512_set1_ps(r[2][1]),
                _mm512_set1_ps(r[0][1]),
            );
            let on_p0 = _mm512_mul_ps(block(&w[ON_P0_SHIFT1]), r00);
            let on_p1 = _mm512_mul_ps(block(&w[ON_P1]), r10);
            let on_p1_shifted = _mm512_mul_ps(block(&w[ON_P1_SHIFT2]), r10);
            let on_pm = _mm512_mul_ps(block(&w[ON_PM_MIRROR0]), rm0);
            let on_pm_shifted = _mm512_mul_ps(block(&w[ON_PM_MIRROR2]), rm0);
            for n in 1..2 * L {
                let p = _mm512_mul_ps(previous[n - 1], _mm512_set1_ps(band.scale[n]));
                let x = _mm512_fmadd_ps(on_p1, p, _mm512_mul_ps(on_p0, remap(shift1, p)));
                let y = _mm512_fmadd_ps(
                    on_pm,
                    remap(mirror0, p),
                    _mm512_mul_ps(on_pm_shifted, remap(mirror2, p)),
                );
                columns[n] = _mm512_add_ps(_mm512_fmadd_ps(on_p1_shifted, remap(shift2, p), x), y);
            }
            let (first, last) = (previous[0], previous[2 * L - 2]);
            // n = +L: P_i = R1(i, 1) last - R1(i, -1) first; n = -L: R1(i, 1) first +
            // R1(i, -1) last.
            for (n, (a, b, sign)) in [(2 * L, (last, first, -1.0f32)), (0, (first, last, 1.0))] {
                let s = band.scale[n];
                let p = |i: usize| {
                    _mm512_fmadd_ps(
                        b,
                        _mm512_set1_ps(sign * s * r[i][0]),
                        _mm512_mul_ps(a, _mm512_set1_ps(s * r[i][2])),
                    )
                };
                let (p0, p1, pm) = (p(1), p(2), p(0));
                let x = _mm512_fmadd_ps(
                    block(&w[ON_P1]),
                    p1,
                    _mm512_mul_ps(block(&w[ON_P0_SHIFT1]), remap(shift1, p0)),
                );
                let y = _mm512_fmadd_ps(
                    block(&w[ON_PM_MIRROR0]),
                    remap(mirror0, pm),
                    _mm512_mul_ps(block(&w[ON_PM_MIRROR2]), remap(mirror2, pm)),
                );
                columns[n] = _mm512_add_ps(
                    _mm512_fmadd_ps(block(&w[ON_P1_SHIFT2]), remap(shift2, p1), x),
                    y,
                );
            }
            columns
        }
    }

    /// `out = S D S f` for band `L` (`D`'s columns `columns`, `S = diag((-1)^m)` as
    /// `sign`): the Condon-Shortley basis's rotation of the band.
    ///
    /// # Safety
    /// This CPU has AVX-512 F; `f` and `out` hold band `L` (`(L + 1)^2` values at least).
    #[inline(always)]
    unsafe fn apply_band<const L: usize>(
        columns: &[__m512; BLOCK],
        sign: &Block,
        f: &[f32],
        out: &mut [f32],
    ) {
        let start = L * L;
        let end = start + 2 * L + 1;
        debug_assert!(f.len() >= end && out.len() >= end);
        // SAFETY: the caller's contract.
        unsafe {
            let mut sums = [_mm512_setzero_ps(); 4];
            for n in 0..2 * L + 1 {
                let g = _mm512_set1_ps(*f.get_unchecked(start + n));
                // `(-1)^n` of the column's `m = n - L`.
                sums[n % 4] = if n % 2 == L % 2 {
                    _mm512_fmadd_ps(g, columns[n], sums[n % 4])
                } else {
                    _mm512_fnmadd_ps(g, columns[n], sums[n % 4])
                };
            }
            let total = _mm512_add_ps(
                _mm512_add_ps(sums[0], sums[1]),
                _mm512_add_ps(sums[2], sums[3]),
            );
            let mask = ((1u32 << (2 * L + 1)) - 1) as u16;
            _mm512_mask_storeu_ps(
                out.as_mut_ptr().add(start),
                mask,
                _mm512_mul_ps(total, block(sign)),
            );
        }
    }

    /// The recurrence rotation at a compile-time order (every band loop unrolls).
    ///
    /// # Safety
    /// This CPU has AVX-512 F; `f` and `out` hold `ORDER * ORDER` values.
    #[inline(always)]
    unsafe fn rotate_body<const ORDER: usize>(m: &[[f32; 3]; 3], f: &[f32], out: &mut [f32]) {
        let p = crate::rotation::BAND1_PERMUTATION;
        let r: [[f32; 3]; 3] = std::array::from_fn(|a| std::array::from_fn(|b| m[p[a]][p[b]]));
        out[0] = f[0];
        let bands = recurrence_bands();
        // SAFETY: the caller's contract; each band's values lie within `ORDER * ORDER`.
        unsafe {
            let mut columns = [_mm512_setzero_ps(); BLOCK];
            for (b, column) in columns.iter_mut().take(3).enumerate() {
                *column = _mm512_setr_ps(
                    r[0][b], r[1][b], r[2][b], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                    0.0, 0.0, 0.0,
                );
            }
            apply_band::<1>(&columns, &BAND1_SIGN, f, out);
            macro_rules! bands {
                ($($l:literal),*) => {$(
                    if ORDER > $l {
                        columns = next_band::<$l>(&columns, &r, &bands[$l]);
                        apply_band::<$l>(&columns, &bands[$l].sign, f, out);
                    }
                )*};
            }
            bands!(2, 3, 4, 5, 6, 7);
        }
    }

    /// `(-1)^m` for band 1.
    const BAND1_SIGN: Block = Block([
        -1.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ]);

    /// # Safety
    /// This CPU has AVX-512 (F, VL, BW, DQ), AVX2 and FMA; `order` in `3..=8`, slices of
    /// `order * order`.
    #[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
    pub(super) unsafe fn rotate_avx512(
        order: usize,
        m: &[[f32; 3]; 3],
        f: &[f32],
        out: &mut [f32],
    ) {
        // SAFETY: the contract passed on, the order matching the body's.
        unsafe {
            match order {
                3 => rotate_body::<3>(m, f, out),
                4 => rotate_body::<4>(m, f, out),
                5 => rotate_body::<5>(m, f, out),
                6 => rotate_body::<6>(m, f, out),
                7 => rotate_body::<7>(m, f, out),
                8 => rotate_body::<8>(m, f, out),
                _ => unreachable!("rotation order {order}"),
            }
        }
    }
}
