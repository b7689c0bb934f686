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

//! ## The rotation by projection (AVX-512)
//! Rotating a function does not change its bands, and band `l` of the rotated function
//! `g(p) = f(m^T p)` is fixed by its values at any `2l + 1` points where band `l`'s basis
//! matrix is invertible. So [`rotate_once_f32`] builds no matrix at all: it turns 15 fixed
//! points (`PROJECTION_POINTS`) by `m^T` (nine multiply-adds in three registers),
//! evaluates the generated basis at all of them at once (one 16-lane evaluation), forms each
//! band's value at the points (a broadcast coefficient times a register of basis values per
//! coefficient, `order^2 - 1` multiply-adds), and fits each band to its values with the
//! least-squares inverse of its basis matrix, tabulated once per order in `f64`: one lane
//! selection and one multiply-add per point, bands packed two to a register where they fit
//! (bands 1-2 and 3-4 share one). Every prefix of `2l + 1` points is well conditioned for
//! band `l` (condition number at most about 5.8), so the result is the rotation to `f32`
//! rounding, as [`crate::rotate_once`]'s is. At order 6 that is about 100 vector
//! operations with no chain longer than the basis polynomials; no square root, division or
//! Euler angle, on which `rotate_once`'s z-y-z turns wait, and no recurrence from band to
//! band. On [`Isa::Avx2`] the points lie in two registers of 8 (one up to order 4), every
//! step is done for each, and the coefficients are fitted in runs of 8 (the broadcast of a
//! band's value at a point a lane permute, two bands in a run joined by a blend). Measured
//! on the Zen 5 VM (256 rotations on their own inputs per pass, alternated in one process,
//! fastest of 300 rounds), against `rotate_once` and against the
//! band recurrence this replaces (Ivanic and Ruedenberg's, a column of a band per register,
//! applied as it was built): at orders 3..8 0.53x, 0.34x, 0.27x, 0.31x, 0.28x and 0.29x of
//! `rotate_once`'s time, 0.62x, 0.48x, 0.41x, 0.44x, 0.33x and 0.34x of the recurrence's.
//! The AVX2 build on the same machine: 0.76x, 0.40x, 0.52x, 0.66x, 0.61x and 0.65x of
//! `rotate_once`'s time at orders 3..8 (order 3 at 1.33x before its matrix entries were read
//! one by one: see `project_body_narrow`).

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
/// by projection inside the one call where [`Isa::active`] is [`Isa::Avx512`] or
/// [`Isa::Avx2`] and `order` is [`PROJECTION_FROM_ORDER`] or more (see the module doc), else
/// `rotate_once` itself.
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
        Isa::Avx512 if order >= PROJECTION_FROM_ORDER => {
            // SAFETY: this CPU has the set (the callers' contract), the order is in range
            // and the slices hold `order * order`.
            unsafe { x86::rotate_avx512(order, &m, f, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 if order >= PROJECTION_FROM_ORDER => {
            // SAFETY: as above.
            unsafe { x86::rotate_avx2(order, &m, f, out) }
        }
        _ => crate::rotate_once(order, m, f, out),
    }
}

/// The lowest order the rotation by projection runs at (at order 2 the generated code's
/// nine multiply-adds take half its time).
pub const PROJECTION_FROM_ORDER: usize = 3;

/// The points the rotation by projection evaluates the rotated function at: every prefix
/// of `2l + 1` points determines band `l` (and the bands below it) well, the worst condition
/// number of a band's basis matrix on its prefix about 5.8 (found outside the project, by a
/// seeded random search in a numpy prototype minimising it over bands 1..=7; the unit test
/// below bounds each fit's size, the accuracy test holds the result to `f64`).
const PROJECTION_POINTS: [[f64; 3]; 15] = [
    [-0.15300564006214576, 0.9474609078271146, -0.280904080156542],
    [
        -0.9227311098264979,
        0.3078473721837384,
        -0.23194243768212475,
    ],
    [
        -0.8489489461346204,
        -0.3495432545366232,
        0.39636498339896664,
    ],
    [0.22464766916931247, 0.8781541467020019, 0.42234904920796756],
    [0.9510221055038012, 0.1111933784830906, 0.2884319459155544],
    [0.5012232156148372, 0.14747215500242605, -0.8526589304215743],
    [
        -0.7668448595557087,
        -0.6408029643965699,
        -0.03633898999083239,
    ],
    [-0.7963051681587979, 0.5901858279837082, -0.1325849448873182],
    [
        -0.13000588395582344,
        0.9654402646145236,
        0.22588396489769663,
    ],
    [
        -0.7617846216122754,
        0.49651838349447186,
        -0.41611739344454113,
    ],
    [
        -0.9499359468192596,
        -0.3014415659658412,
        0.08218685569273364,
    ],
    [-0.19486481263245628, -0.3092049495083827, 0.930816847718839],
    [-0.5754705030312797, -0.43294510504617995, 0.693824355408109],
    [
        -0.7004860002584957,
        -0.6178131582594285,
        -0.3572481839329138,
    ],
    [
        0.19488080598636123,
        -0.24743005232927595,
        0.9491047574754001,
    ],
];

/// Most groups of bands at any order (order 8: bands 1-2, 3-4, 5, 6, 7).
const MAX_GROUPS: usize = 5;

/// Bands `1..order` packed, from band 1 up, into groups of one band or two consecutive ones
/// that fit one register (`[first, last]` per group), and how many groups.
const fn projection_groups(order: usize) -> ([[usize; 2]; MAX_GROUPS], usize) {
    let mut groups = [[0; 2]; MAX_GROUPS];
    let (mut count, mut l) = (0, 1);
    while l < order {
        let pair = l + 1 < order && (2 * l + 1) + (2 * l + 3) <= BLOCK;
        let last = if pair { l + 1 } else { l };
        groups[count] = [l, last];
        count += 1;
        l = last + 1;
    }
    (groups, count)
}

/// One group's constants: at step `s` (one per point, `2 last + 1` of them) output lane
/// `j` (coefficient `first^2 + j`) adds `columns[s][j]` times the band's rotated function at
/// point `s`, read from the group's two registers of point values at lane `picks[s][j]`
/// (`s`, or `16 + s` for the second band).
struct ProjectionGroup {
    picks: [LaneMap; 15],
    columns: [Block; 15],
}

/// A lane selection of two registers (`0..16` the first, `16..32` the second), aligned for
/// one register load.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct LaneMap([i32; BLOCK]);

/// An order's groups.
struct ProjectionTable {
    groups: Vec<ProjectionGroup>,
}

/// [`PROJECTION_POINTS`] in lanes, `x`, `y` and `z` a block each (the same at every order: a
/// lane past an order's points is never read; lane 15 repeats point 14).
static PROJECTION_LANES: [Block; 3] = {
    let mut lanes = [Block([0.0; BLOCK]); 3];
    let mut k = 0;
    while k < BLOCK {
        let point = PROJECTION_POINTS[if k < 15 { k } else { 14 }];
        let mut axis = 0;
        while axis < 3 {
            lanes[axis].0[k] = point[axis] as f32;
            axis += 1;
        }
        k += 1;
    }
    lanes
};

fn projection_table(order: usize) -> &'static ProjectionTable {
    static TABLES: [OnceLock<ProjectionTable>; MAX_ORDER + 1] =
        [const { OnceLock::new() }; MAX_ORDER + 1];
    TABLES[order].get_or_init(|| build_projection_table(order))
}

fn build_projection_table(order: usize) -> ProjectionTable {
    let (layout, count) = projection_groups(order);
    let groups = layout[..count]
        .iter()
        .map(|&[first, last]| {
            let steps = 2 * last + 1;
            let mut group = ProjectionGroup {
                picks: [LaneMap([0; BLOCK]); 15],
                columns: [Block([0.0; BLOCK]); 15],
            };
            for l in first..=last {
                let pinv = band_pseudo_inverse(l, &PROJECTION_POINTS[..steps]);
                let lane0 = l * l - first * first;
                let register = if l == first { 0 } else { BLOCK };
                for (m, row) in pinv.iter().enumerate() {
                    for (s, &weight) in row.iter().enumerate() {
                        group.picks[s].0[lane0 + m] = (register + s) as i32;
                        group.columns[s].0[lane0 + m] = weight as f32;
                    }
                }
            }
            group
        })
        .collect();
    ProjectionTable { groups }
}

/// The least-squares inverse `(A^T A)^-1 A^T` of band `l`'s basis at `points`
/// (`A[k][m] = y_lm(points[k])`): row `m`, column `k`.
fn band_pseudo_inverse(l: usize, points: &[[f64; 3]]) -> Vec<Vec<f64>> {
    let width = 2 * l + 1;
    let mut values = vec![0.0; (l + 1) * (l + 1)];
    let a: Vec<Vec<f64>> = points
        .iter()
        .map(|&p| {
            eval(l + 1, p, &mut values);
            values[l * l..].to_vec()
        })
        .collect();
    // Gauss-Jordan on [A^T A | A^T] (symmetric positive definite: no pivoting needed).
    let mut rows: Vec<Vec<f64>> = (0..width)
        .map(|i| {
            let normal = (0..width).map(|j| a.iter().map(|r| r[i] * r[j]).sum::<f64>());
            normal.chain(a.iter().map(|r| r[i])).collect()
        })
        .collect();
    for i in 0..width {
        let pivot = rows[i][i];
        rows[i].iter_mut().for_each(|v| *v /= pivot);
        let pivot_row = rows[i].clone();
        for (r, row) in rows.iter_mut().enumerate() {
            if r != i {
                let factor = row[i];
                row.iter_mut()
                    .zip(&pivot_row)
                    .for_each(|(v, p)| *v -= factor * p);
            }
        }
    }
    rows.into_iter().map(|r| r[width..].to_vec()).collect()
}

/// AVX2's chunks of the rotation by projection: 8 lanes hold too few points for the
/// 16-lane groups, so the coefficients from 1 on are cut into runs of 8 (a run spans at most
/// two bands), and the points lie in two registers of 8 (`0..8`, `8..15`).
const NARROW: usize = 8;

/// Chunk `c` of `order`: its first coefficient, its first and last band.
const fn narrow_chunk(order: usize, c: usize) -> (usize, usize, usize) {
    let first = 1 + NARROW * c;
    let mut end = first + NARROW;
    if end > order * order {
        end = order * order;
    }
    (first, band_of(first), band_of(end - 1))
}

/// How many chunks `order` has.
const fn narrow_chunks(order: usize) -> usize {
    (order * order - 1).div_ceil(NARROW)
}

/// The band of coefficient `i`.
const fn band_of(i: usize) -> usize {
    let mut l = 0;
    while (l + 1) * (l + 1) <= i {
        l += 1;
    }
    l
}

/// Eight `f32` aligned for one AVX load.
#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Narrow([f32; NARROW]);

/// One chunk's constants: at step `s` (one per point, `2 last + 1` of them) lane `j` adds
/// `columns[s][j]` times its band's value at point `s`; `second[j]` is all ones where lane
/// `j` belongs to the chunk's second band.
struct NarrowChunk {
    columns: [Narrow; 15],
    second: Narrow,
}

/// An order's chunks for AVX2.
struct NarrowTable {
    chunks: Vec<NarrowChunk>,
}

fn narrow_table(order: usize) -> &'static NarrowTable {
    static TABLES: [OnceLock<NarrowTable>; MAX_ORDER + 1] =
        [const { OnceLock::new() }; MAX_ORDER + 1];
    TABLES[order].get_or_init(|| {
        let chunks = (0..narrow_chunks(order))
            .map(|c| {
                let (first, a, b) = narrow_chunk(order, c);
                let steps = 2 * b + 1;
                let mut chunk = NarrowChunk {
                    columns: [Narrow([0.0; NARROW]); 15],
                    second: Narrow([0.0; NARROW]),
                };
                let fits: Vec<_> = (a..=b)
                    .map(|l| band_pseudo_inverse(l, &PROJECTION_POINTS[..steps]))
                    .collect();
                for j in 0..NARROW.min(order * order - first) {
                    let l = band_of(first + j);
                    let m = first + j - l * l;
                    if l != a {
                        chunk.second.0[j] = f32::from_bits(u32::MAX);
                    }
                    for (s, &weight) in fits[l - a][m].iter().enumerate() {
                        chunk.columns[s].0[j] = weight as f32;
                    }
                }
                chunk
            })
            .collect();
        NarrowTable { chunks }
    })
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::{
        __m256, __m512, _mm256_add_ps, _mm256_blendv_ps, _mm256_fmadd_ps, _mm256_load_ps,
        _mm256_loadu_ps, _mm256_mul_ps, _mm256_permutevar8x32_ps, _mm256_set1_epi32,
        _mm256_set1_ps, _mm256_setzero_ps, _mm256_store_ps, _mm256_storeu_ps, _mm512_add_ps,
        _mm512_fmadd_ps, _mm512_load_ps, _mm512_load_si512, _mm512_loadu_ps, _mm512_mask_storeu_ps,
        _mm512_mul_ps, _mm512_permutex2var_ps, _mm512_set1_ps, _mm512_setzero_ps, _mm512_storeu_ps,
    };

    use crate::avx2::V8;
    use crate::avx512::V16;

    use super::{
        coefficient_blocks, narrow_chunk, narrow_chunks, narrow_table, node_blocks, product_table,
        projection_groups, projection_table, Block, Narrow, NarrowChunk, ProductTable,
        ProjectionGroup, BLOCK, MAX_ORDER, NARROW, PROJECTION_LANES,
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

    /// # Safety
    /// This CPU has AVX-512 F.
    #[inline(always)]
    unsafe fn block(b: &Block) -> __m512 {
        // SAFETY: the caller's contract; `Block` is 64 aligned bytes.
        unsafe { _mm512_load_ps(b.0.as_ptr()) }
    }

    /// `body::<ORDER, COEFFS>(m, f, out)` at the run-time `order` (from
    /// [`PROJECTION_FROM_ORDER`](super::PROJECTION_FROM_ORDER) to 8).
    const _: () = assert!(
        super::PROJECTION_FROM_ORDER == 3,
        "rotation_orders! starts at 3"
    );
    macro_rules! rotation_orders {
        ($body:ident, $order:expr, $m:expr, $f:expr, $out:expr) => {
            match $order {
                3 => $body::<3, 9>($m, $f, $out),
                4 => $body::<4, 16>($m, $f, $out),
                5 => $body::<5, 25>($m, $f, $out),
                6 => $body::<6, 36>($m, $f, $out),
                7 => $body::<7, 49>($m, $f, $out),
                8 => $body::<8, 64>($m, $f, $out),
                order => unreachable!("rotation order {order}"),
            }
        };
    }

    /// Band `L` of the rotated function at the points of one AVX half.
    ///
    /// # Safety
    /// This CPU has AVX2 and FMA; `f` holds band `L`.
    #[inline(always)]
    unsafe fn band_values_narrow<const L: usize>(f: &[f32], basis: &[V8]) -> __m256 {
        // SAFETY: the caller's contract.
        unsafe {
            let mut sums = [_mm256_setzero_ps(); 2];
            for i in L * L..(L + 1) * (L + 1) {
                let c = _mm256_set1_ps(*f.get_unchecked(i));
                sums[i % 2] = _mm256_fmadd_ps(c, basis[i].0, sums[i % 2]);
            }
            _mm256_add_ps(sums[0], sums[1])
        }
    }

    /// Chunk `C`'s coefficients of the order `ORDER` (AVX2).
    ///
    /// # Safety
    /// This CPU has AVX2 and FMA; `out` holds `ORDER * ORDER` values; `C` is one of the
    /// order's chunks.
    #[inline(always)]
    unsafe fn fit_chunk<const ORDER: usize, const C: usize>(
        values: &[[__m256; MAX_ORDER]; 2],
        chunk: &NarrowChunk,
        out: &mut [f32],
    ) {
        let (first, a, b) = const { narrow_chunk(ORDER, C) };
        // SAFETY: the caller's contract.
        unsafe {
            let second = _mm256_load_ps(chunk.second.0.as_ptr());
            let mut sums = [_mm256_setzero_ps(); 2];
            for s in 0..2 * b + 1 {
                let lane = _mm256_set1_epi32((s % NARROW) as i32);
                let mut picked = _mm256_permutevar8x32_ps(values[s / NARROW][a], lane);
                if b != a {
                    let other = _mm256_permutevar8x32_ps(values[s / NARROW][b], lane);
                    picked = _mm256_blendv_ps(picked, other, second);
                }
                let column = _mm256_load_ps(chunk.columns[s].0.as_ptr());
                sums[s % 2] = _mm256_fmadd_ps(column, picked, sums[s % 2]);
            }
            let fitted = _mm256_add_ps(sums[0], sums[1]);
            let lanes = (ORDER * ORDER - first).min(NARROW);
            if lanes == NARROW {
                _mm256_storeu_ps(out.as_mut_ptr().add(first), fitted);
            } else {
                let mut spill = Narrow([0.0; NARROW]);
                _mm256_store_ps(spill.0.as_mut_ptr(), fitted);
                out[first..first + lanes].copy_from_slice(&spill.0[..lanes]);
            }
        }
    }

    /// The rotation by projection on AVX2 at a compile-time order: as [`project_body`],
    /// the points in two registers of 8 (one up to order 4), the coefficients in chunks of 8.
    ///
    /// # Safety
    /// This CPU has AVX2 and FMA; `f` and `out` hold `ORDER * ORDER = COEFFS` values.
    #[inline(always)]
    unsafe fn project_body_narrow<const ORDER: usize, const COEFFS: usize>(
        m: &[[f32; 3]; 3],
        f: &[f32],
        out: &mut [f32],
    ) {
        let table = narrow_table(ORDER);
        let halves = const { (2 * ORDER - 1).div_ceil(NARROW) };
        let chunks = const { narrow_chunks(ORDER) };
        out[0] = f[0];
        // SAFETY: the caller's contract; each chunk's values lie within `COEFFS`.
        unsafe {
            let mut values = [[_mm256_setzero_ps(); MAX_ORDER]; 2];
            for (h, half) in values.iter_mut().enumerate().take(halves) {
                let [px, py, pz] = PROJECTION_LANES
                    .each_ref()
                    .map(|b| _mm256_load_ps(b.0.as_ptr().add(NARROW * h)));
                // Each entry read on its own (volatile, so LLVM cannot merge the reads):
                // LLVM otherwise loads the matrix as two overlapping 256-bit vectors and
                // shuffles, and those loads stall when the caller has just stored the
                // matrix in smaller pieces (no store forwarding): 22 against 15.6 ns at order 3.
                let entry = |r: usize, i: usize| _mm256_set1_ps(std::ptr::read_volatile(&m[r][i]));
                let turn = |i: usize| {
                    _mm256_fmadd_ps(
                        entry(2, i),
                        pz,
                        _mm256_fmadd_ps(entry(1, i), py, _mm256_mul_ps(entry(0, i), px)),
                    )
                };
                let mut basis = [V8(_mm256_setzero_ps()); COEFFS];
                crate::basis::eval_generated(V8(turn(0)), V8(turn(1)), V8(turn(2)), &mut basis);
                macro_rules! bands {
                    ($($l:literal),*) => {$(
                        if ORDER > $l {
                            half[$l] = band_values_narrow::<$l>(f, &basis);
                        }
                    )*};
                }
                bands!(1, 2, 3, 4, 5, 6, 7);
            }
            macro_rules! chunks {
                ($($c:literal),*) => {$(
                    if chunks > $c {
                        fit_chunk::<ORDER, $c>(&values, &table.chunks[$c], out);
                    }
                )*};
            }
            chunks!(0, 1, 2, 3, 4, 5, 6, 7);
        }
    }

    /// [`project_body_narrow`] at a run-time order.
    ///
    /// # Safety
    /// This CPU has AVX2 and FMA; `order` in `3..=8`, slices of `order * order`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn rotate_avx2(order: usize, m: &[[f32; 3]; 3], f: &[f32], out: &mut [f32]) {
        // SAFETY: the contract passed on, the order matching the body's.
        unsafe { rotation_orders!(project_body_narrow, order, m, f, out) }
    }

    /// Band `L` of the rotated function at the points: `sum_m f_lm y_lm(m^T p)`.
    ///
    /// # Safety
    /// This CPU has AVX-512 F; `f` holds band `L`.
    #[inline(always)]
    unsafe fn band_values<const L: usize>(f: &[f32], basis: &[V16]) -> __m512 {
        // SAFETY: the caller's contract.
        unsafe {
            let mut sums = [_mm512_setzero_ps(); 2];
            for i in L * L..(L + 1) * (L + 1) {
                sums[i % 2] =
                    _mm512_fmadd_ps(_mm512_set1_ps(*f.get_unchecked(i)), basis[i].0, sums[i % 2]);
            }
            _mm512_add_ps(sums[0], sums[1])
        }
    }

    /// Group `G`'s coefficients of the order `ORDER`, the least-squares fit of its bands to
    /// their values at the points.
    ///
    /// # Safety
    /// This CPU has AVX-512 F; `out` holds `ORDER * ORDER` values; `G` is one of the
    /// order's groups.
    #[inline(always)]
    unsafe fn fit_group<const ORDER: usize, const G: usize>(
        values: &[__m512; MAX_ORDER],
        group: &ProjectionGroup,
        out: &mut [f32],
    ) {
        let [first, last] = const { projection_groups(ORDER).0[G] };
        // SAFETY: the caller's contract.
        unsafe {
            let (a, b) = (values[first], values[last]);
            let mut sums = [_mm512_setzero_ps(); 2];
            for s in 0..2 * last + 1 {
                let picks = _mm512_load_si512(group.picks[s].0.as_ptr().cast());
                let picked = _mm512_permutex2var_ps(a, picks, b);
                sums[s % 2] = _mm512_fmadd_ps(block(&group.columns[s]), picked, sums[s % 2]);
            }
            let lanes = (last + 1) * (last + 1) - first * first;
            _mm512_mask_storeu_ps(
                out.as_mut_ptr().add(first * first),
                ((1u32 << lanes) - 1) as u16,
                _mm512_add_ps(sums[0], sums[1]),
            );
        }
    }

    /// The rotation by projection at a compile-time order: the rotated function at the
    /// points (`f` at `m^T p`, the basis evaluated in one register of 16 points), and each
    /// band's coefficients its least-squares fit to those values.
    ///
    /// # Safety
    /// This CPU has AVX-512 F; `f` and `out` hold `ORDER * ORDER = COEFFS` values.
    #[inline(always)]
    unsafe fn project_body<const ORDER: usize, const COEFFS: usize>(
        m: &[[f32; 3]; 3],
        f: &[f32],
        out: &mut [f32],
    ) {
        let table = projection_table(ORDER);
        let count = const { projection_groups(ORDER).1 };
        out[0] = f[0];
        // SAFETY: the caller's contract; each group's values lie within `COEFFS`.
        unsafe {
            let [px, py, pz] = PROJECTION_LANES.each_ref().map(|b| block(b));
            let turn = |i: usize| {
                _mm512_fmadd_ps(
                    _mm512_set1_ps(m[2][i]),
                    pz,
                    _mm512_fmadd_ps(
                        _mm512_set1_ps(m[1][i]),
                        py,
                        _mm512_mul_ps(_mm512_set1_ps(m[0][i]), px),
                    ),
                )
            };
            let mut basis = [V16(_mm512_setzero_ps()); COEFFS];
            crate::basis::eval_generated(V16(turn(0)), V16(turn(1)), V16(turn(2)), &mut basis);
            let mut values = [_mm512_setzero_ps(); MAX_ORDER];
            macro_rules! bands {
                ($($l:literal),*) => {$(
                    if ORDER > $l {
                        values[$l] = band_values::<$l>(f, &basis);
                    }
                )*};
            }
            bands!(1, 2, 3, 4, 5, 6, 7);
            macro_rules! groups {
                ($($g:literal),*) => {$(
                    if count > $g {
                        fit_group::<ORDER, $g>(&values, &table.groups[$g], out);
                    }
                )*};
            }
            groups!(0, 1, 2, 3, 4);
        }
    }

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
        unsafe { rotation_orders!(project_body, order, m, f, out) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// AVX2's runs of 8 cover every coefficient past the first once, span at most two bands,
    /// and fit the unrolled bodies (at most 8 runs, 15 points).
    #[test]
    fn avx2_runs_cover_each_coefficient_once_and_span_two_bands_at_most() {
        for order in 2..=MAX_ORDER {
            let mut next = 1;
            assert!(narrow_chunks(order) <= 8);
            for c in 0..narrow_chunks(order) {
                let (first, a, b) = narrow_chunk(order, c);
                assert_eq!(first, next, "order {order} run {c}");
                assert!(b <= a + 1 && 2 * b < PROJECTION_POINTS.len());
                next = (first + NARROW).min(order * order);
            }
            assert_eq!(next, order * order, "order {order}");
        }
    }

    /// Every group's least-squares inverse inverts its bands' basis at its points, and its
    /// size (the condition of the fit: how much it amplifies rounding) stays small.
    #[test]
    fn each_bands_fit_at_its_points_is_an_inverse_of_moderate_size() {
        for order in 2..=MAX_ORDER {
            let (layout, count) = projection_groups(order);
            assert_eq!(
                layout[count - 1][1],
                order - 1,
                "order {order}: every band fitted"
            );
            for &[first, last] in &layout[..count] {
                assert!((last + 1) * (last + 1) - first * first <= BLOCK);
                let points = &PROJECTION_POINTS[..2 * last + 1];
                for l in first..=last {
                    let pinv = band_pseudo_inverse(l, points);
                    let mut values = vec![0.0; (l + 1) * (l + 1)];
                    let basis: Vec<Vec<f64>> = points
                        .iter()
                        .map(|&p| {
                            eval(l + 1, p, &mut values);
                            values[l * l..].to_vec()
                        })
                        .collect();
                    let mut largest = 0.0f64;
                    for (i, row) in pinv.iter().enumerate() {
                        for j in 0..2 * l + 1 {
                            let product: f64 = row.iter().zip(&basis).map(|(p, b)| p * b[j]).sum();
                            let want = if i == j { 1.0 } else { 0.0 };
                            assert!((product - want).abs() < 1e-10, "order {order} band {l}");
                        }
                        largest = largest.max(row.iter().map(|v| v * v).sum::<f64>().sqrt());
                    }
                    // A row of the inverse at well-spread points is about sqrt(4 pi / (2l+1));
                    // a near-singular point set makes it orders of magnitude larger.
                    assert!(largest < 10.0, "order {order} band {l}: row norm {largest}");
                }
            }
        }
    }
}
