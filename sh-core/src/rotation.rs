//! Rotation of SH vectors.
//!
//! **Semantics.** `Rotation::from_matrix(order, R).apply(f)` returns the coefficients of
//! `g(w) = f(R^T w)`: a lobe pointing at `d` ends up pointing at `R d`. Rotating then
//! evaluating at `R w` equals evaluating the original at `w`.
//!
//! The band matrices are built once by the Ivanic-Ruedenberg recurrence (1996, with the 1998
//! corrections) and then applied to any number of vectors as a block-diagonal product. The
//! recurrence is stated for real harmonics without the Condon-Shortley phase; this module runs
//! it in that basis and conjugates each band by `diag((-1)^m)` to reach ours.
//! [`rotate_z`] is the cheap path for rotations about `z` (each band mixes `m` with `-m`).

use crate::generated::rotation as gen;
use crate::index::{check_order, num_coeffs};
use crate::{Arith, Real, ShError};

/// The row-major rotation matrix of the unit quaternion `[x, y, z, w]`.
pub fn quaternion_matrix<T: Real>([x, y, z, w]: [T; 4]) -> [[T; 3]; 3] {
    let two = T::from_f64(2.0);
    [
        [
            T::ONE - two * (y * y + z * z),
            two * (x * y - w * z),
            two * (x * z + w * y),
        ],
        [
            two * (x * y + w * z),
            T::ONE - two * (x * x + z * z),
            two * (y * z - w * x),
        ],
        [
            two * (x * z - w * y),
            two * (y * z + w * x),
            T::ONE - two * (x * x + y * y),
        ],
    ]
}

/// Band 1 without the Condon-Shortley phase is `(y, z, x)`: `D1 = P R P^T` with this `P`.
pub const BAND1_PERMUTATION: [usize; 3] = [1, 2, 0];

/// Precomputed block-diagonal rotation of SH vectors of one order.
#[derive(Clone, Debug)]
pub struct Rotation<T> {
    order: usize,
    /// Band `l`'s `(2l+1) x (2l+1)` row-major block starts at `block_offset(l)`.
    blocks: Vec<T>,
}

/// Offset of band `l`'s block in the packed band matrices: `sum_{k<l} (2k+1)^2`.
pub const fn block_offset(l: usize) -> usize {
    if l == 0 {
        0
    } else {
        l * (2 * l - 1) * (2 * l + 1) / 3
    }
}

impl<T: Real> Rotation<T> {
    /// Validates that `m` (row-major) is a proper rotation (orthonormal to 1e-4, det +1).
    pub fn from_matrix(order: usize, m: [[T; 3]; 3]) -> Result<Self, ShError> {
        check_order(order)?;
        let md = m.map(|row| row.map(Real::to_f64));
        if md.iter().flatten().any(|v| !v.is_finite()) {
            return Err(ShError::NotARotation {
                reason: "non-finite entry".into(),
            });
        }
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| md[k][i] * md[k][j]).sum();
                let expected = if i == j { 1.0 } else { 0.0 };
                if (dot - expected).abs() > 1e-4 {
                    return Err(ShError::NotARotation {
                        reason: format!(
                            "columns {i} and {j} have dot product {dot:.6}, expected {expected}"
                        ),
                    });
                }
            }
        }
        let det = md[0][0] * (md[1][1] * md[2][2] - md[1][2] * md[2][1])
            - md[0][1] * (md[1][0] * md[2][2] - md[1][2] * md[2][0])
            + md[0][2] * (md[1][0] * md[2][1] - md[1][1] * md[2][0]);
        if det < 0.0 {
            return Err(ShError::NotARotation {
                reason: format!("determinant {det:.6} (a reflection)"),
            });
        }
        Ok(Self::from_matrix_unchecked(order, m))
    }

    /// From a unit quaternion `[x, y, z, w]` (glam's order); it is normalised first.
    pub fn from_quaternion(order: usize, q: [T; 4]) -> Result<Self, ShError> {
        let len2 = q.iter().fold(T::ZERO, |acc, &c| acc + c * c);
        if !(len2.is_finite() && len2 > T::ZERO) {
            return Err(ShError::NotARotation {
                reason: "zero or non-finite quaternion".into(),
            });
        }
        let inv = T::ONE / len2.sqrt();
        let m = quaternion_matrix(q.map(|c| c * inv));
        Self::from_matrix(order, m)
    }

    /// Builds the band matrices without checking `m`: the per-frame runtime path, for
    /// matrices that are rotations by construction. `order` must be in `1..=8`. Runs the
    /// generated straight-line recurrence (`generated/rotation.rs`).
    pub fn from_matrix_unchecked(order: usize, m: [[T; 3]; 3]) -> Self {
        let mut rotation = Self {
            order,
            blocks: vec![T::ZERO; block_offset(order)],
        };
        rotation.rebuild_unchecked(m);
        rotation
    }

    /// Rebuilds the band matrices in place for a new rotation of the same order (no
    /// allocation: the per-frame path of a moving blocker).
    pub fn rebuild_unchecked(&mut self, m: [[T; 3]; 3]) {
        let blocks = &mut self.blocks[..];
        match self.order {
            1 => blocks[0] = T::ONE,
            2 => gen::rotation_blocks_order2(&m, blocks.try_into().unwrap()),
            3 => gen::rotation_blocks_order3(&m, blocks.try_into().unwrap()),
            4 => gen::rotation_blocks_order4(&m, blocks.try_into().unwrap()),
            5 => gen::rotation_blocks_order5(&m, blocks.try_into().unwrap()),
            6 => gen::rotation_blocks_order6(&m, blocks.try_into().unwrap()),
            7 => gen::rotation_blocks_order7(&m, blocks.try_into().unwrap()),
            _ => gen::rotation_blocks_order8(&m, blocks.try_into().unwrap()),
        }
    }

    /// The same band matrices by running the recurrence in a loop (any order up to 8): the
    /// reference the generated code is tested against.
    pub fn from_matrix_recurrence(order: usize, m: [[T; 3]; 3]) -> Self {
        let mut blocks = vec![T::ZERO; block_offset(order)];
        blocks[0] = T::ONE;
        if order == 1 {
            return Self { order, blocks };
        }
        // Band 1 in the basis (y, z, x) (no Condon-Shortley phase): D1 = P R P^T.
        let mut r1 = [T::ZERO; 9];
        for a in 0..3 {
            for b in 0..3 {
                r1[a * 3 + b] = m[BAND1_PERMUTATION[a]][BAND1_PERMUTATION[b]];
            }
        }
        blocks[1..10].copy_from_slice(&r1);
        for l in 2..order {
            let (done, rest) = blocks.split_at_mut(block_offset(l));
            let prev = &done[block_offset(l - 1)..];
            build_band(l, &r1, prev, &mut rest[..(2 * l + 1) * (2 * l + 1)]);
        }
        // Conjugate by diag((-1)^m) to reach the Condon-Shortley basis.
        for l in 1..order {
            let size = 2 * l + 1;
            let block = &mut blocks[block_offset(l)..block_offset(l) + size * size];
            for a in 0..size {
                for b in 0..size {
                    if (a + b) % 2 == 1 {
                        block[a * size + b] = -block[a * size + b];
                    }
                }
            }
        }
        Self { order, blocks }
    }

    /// The SH order it rotates.
    pub fn order(&self) -> usize {
        self.order
    }

    /// All band matrices packed one after another (band `l` at [`block_offset`]`(l)`): the
    /// layout the GPU backends upload.
    pub fn packed_blocks(&self) -> &[T] {
        &self.blocks
    }

    /// Band `l`'s `(2l+1) x (2l+1)` matrix, row-major, rows and columns ordered `m = -l..=l`.
    pub fn band(&self, l: usize) -> &[T] {
        &self.blocks[block_offset(l)..block_offset(l + 1)]
    }

    /// `out = D f` for `f` of this rotation's order.
    #[inline]
    pub fn apply(&self, f: &[T], out: &mut [T]) {
        match self.order {
            1 => out[0] = f[0],
            2 => apply_blocks::<T, 2, 4>(&self.blocks, f, out),
            3 => apply_blocks::<T, 3, 9>(&self.blocks, f, out),
            4 => apply_blocks::<T, 4, 16>(&self.blocks, f, out),
            5 => apply_blocks::<T, 5, 25>(&self.blocks, f, out),
            6 => apply_blocks::<T, 6, 36>(&self.blocks, f, out),
            7 => apply_blocks::<T, 7, 49>(&self.blocks, f, out),
            _ => apply_blocks::<T, 8, 64>(&self.blocks, f, out),
        }
    }

    /// Rotates in place.
    pub fn apply_in_place(&self, f: &mut [T]) {
        let mut tmp = [T::ZERO; 64];
        let n = num_coeffs(self.order);
        self.apply(f, &mut tmp[..n]);
        f[..n].copy_from_slice(&tmp[..n]);
    }
}

/// `out = D(m) f` for a rotation applied once, without building band matrices (what
/// DirectXMath's `XMSHRotate` does; [`Rotation`] pays off from two vectors per rotation on).
/// Bands 1 and 2 come from `m` itself (their matrices are linear and quadratic in it); the
/// higher bands rotate by `m`'s z-y-z Euler angles, the turn about `y` as a turn about `z`
/// between two fixed quarter turns about `x`
/// (`D(Ry(b)) = X^T D(Rz(b)) X`, `X = D(Rx(90 deg))`, generated sparse code), and each turn
/// about `z` mixes only `m` with `-m`. `m` (row-major) must be a rotation; `order` in
/// `1..=8`. Agrees with [`Rotation::apply`] to rounding (tests hold them together, also at
/// and near the Euler angles' singular poses). [`rotate_once_batch_f32`] rotates many
/// vectors, each by its own rotation, 8 at a time on AVX2.
pub fn rotate_once<T: Real>(order: usize, m: [[T; 3]; 3], f: &[T], out: &mut [T]) {
    macro_rules! by_order {
        ($($order:literal => $n:literal),*) => {
            match order {
                1 => out[0] = f[0],
                $($order => once::rotate_one::<T, $order, $n>(&m, f, out),)*
                _ => unreachable!("rotate_once: order {order} is not in 1..=8"),
            }
        };
    }
    by_order!(2 => 4, 3 => 9, 4 => 16, 5 => 25, 6 => 36, 7 => 49, 8 => 64)
}

/// [`rotate_once`] of many vectors, each by its own rotation: row `i` of `out` (`num_coeffs
/// (order)` values) is row `i` of `f` rotated by `mats[i]`. With [`Isa::Avx2`] (and
/// [`Isa::Avx512`], which runs the same AVX2 build) 8 rotations run at once, one per AVX lane
/// (their rows transposed in registers), the rest one by one;
/// every row is bit for bit [`rotate_once`]'s (the lanes run the same operations, unfused).
///
/// # Panics
/// When `isa` is not available on this CPU, `order` is not in `1..=8`, or the lengths of
/// `f` and `out` are not `mats.len()` rows.
///
/// [`Isa::Avx2`]: crate::lanes::Isa::Avx2
/// [`Isa::Avx512`]: crate::lanes::Isa::Avx512
pub fn rotate_once_batch_f32(
    isa: crate::lanes::Isa,
    order: usize,
    mats: &[[[f32; 3]; 3]],
    f: &[f32],
    out: &mut [f32],
) {
    assert!(
        isa.available(),
        "rotate_once_batch_f32: {} is not available",
        isa.name()
    );
    check_order(order).expect("rotate_once_batch_f32: order");
    let n = num_coeffs(order);
    assert_eq!(
        f.len(),
        mats.len() * n,
        "rotate_once_batch_f32: input length"
    );
    assert_eq!(
        out.len(),
        mats.len() * n,
        "rotate_once_batch_f32: output length"
    );
    macro_rules! by_order {
        ($($order:literal => $n:literal),*) => {
            match (isa, order) {
                $(
                    #[cfg(target_arch = "x86_64")]
                    (crate::lanes::Isa::Avx2 | crate::lanes::Isa::Avx512, $order) => {
                        // SAFETY: AVX2 and FMA are available (asserted above).
                        unsafe { crate::avx2::rotate_rows::<$order, $n>(mats, f, out) }
                    }
                )*
                _ => {
                    for ((m, f), out) in mats.iter().zip(f.chunks_exact(n)).zip(out.chunks_exact_mut(n)) {
                        rotate_once(order, *m, f, out);
                    }
                }
            }
        };
    }
    by_order!(2 => 4, 3 => 9, 4 => 16, 5 => 25, 6 => 36, 7 => 49, 8 => 64)
}

/// The one-shot rotation in two parts: [`euler_turns`] (square root, division and a branch,
/// on [`Real`]) and [`rotate`] (multiplies and adds only, on [`Arith`], so AVX registers run
/// it 8 rotations at a time).
pub(crate) mod once {
    use super::gen;
    use crate::{Arith, Real};

    /// `(cos, sin)` of `m`'s z-y-z Euler angles `alpha, beta, gamma`, as `[ca, sa, cb, sb,
    /// cg, sg]`.
    #[inline(always)]
    pub(crate) fn euler_turns<T: Real>(m: &[[T; 3]; 3]) -> [T; 6] {
        // m = Rz(alpha) Ry(beta) Rz(gamma): m[2][2] = cos beta and (m02, m12) = sin beta
        // (cos alpha, sin alpha). Gamma is then solved from Rz(gamma) = Ry(beta)^T
        // Rz(alpha)^T m rather than read from m's last row, so that an error in alpha (large
        // near the poles, where only alpha + gamma is defined) is taken back by gamma and
        // the three turns compose to m to rounding at every pose; that column is a unit
        // vector to rounding, so it needs no normalising.
        let (cb, sb) = (m[2][2], (m[0][2] * m[0][2] + m[1][2] * m[1][2]).sqrt());
        let (ca, sa) = if sb > T::ZERO {
            let inv = T::ONE / sb;
            (m[0][2] * inv, m[1][2] * inv)
        } else {
            (T::ONE, T::ZERO)
        };
        let (cg, sg) = (
            cb * (ca * m[0][0] + sa * m[1][0]) - sb * m[2][0],
            ca * m[1][0] - sa * m[0][0],
        );
        [ca, sa, cb, sb, cg, sg]
    }

    /// [`rotate`] of one vector (its own function per order, as the generated bodies are long).
    #[inline(never)]
    pub(super) fn rotate_one<T: Real, const ORDER: usize, const N: usize>(
        m: &[[T; 3]; 3],
        f: &[T],
        out: &mut [T],
    ) {
        rotate::<T, ORDER, N>(
            m,
            euler_turns(m),
            f[..N].try_into().unwrap(),
            (&mut out[..N]).try_into().unwrap(),
        );
    }

    /// `(cos k phi, sin k phi)` for `k = 0..order` from `(cos phi, sin phi)`, by the
    /// angle-addition recurrence.
    #[inline(always)]
    fn multiples<T: Arith>(c: T, s: T, order: usize) -> [[T; 2]; 8] {
        let mut out = [[T::from_f64(1.0), T::from_f64(0.0)]; 8];
        for k in 1..order {
            let [cp, sp] = out[k - 1];
            out[k] = [cp * c - sp * s, sp * c + cp * s];
        }
        out
    }

    /// The turn about `z` of band `l` (its `2l + 1` coefficients, `m = -l..=l`), as
    /// [`super::rotate_z`] does it per band (here on tabulated multiples: the three turns of
    /// a band share them).
    #[inline(always)]
    fn turn_z<T: Arith>(l: usize, trig: &[[T; 2]; 8], band: &mut [T]) {
        for k in 1..=l {
            let [c, s] = trig[k];
            let (a, b) = (band[l + k], band[l - k]);
            band[l + k] = a * c - b * s;
            band[l - k] = a * s + b * c;
        }
    }

    /// `out = D(m) f`, `[ca, sa, cb, sb, cg, sg]` being [`euler_turns`]`(m)`.
    #[inline(always)]
    pub(crate) fn rotate<T: Arith, const ORDER: usize, const N: usize>(
        m: &[[T; 3]; 3],
        [ca, sa, cb, sb, cg, sg]: [T; 6],
        f: &[T; N],
        out: &mut [T; N],
    ) {
        // Bands 1 and 2 by their matrices, linear and quadratic in `m` (cheaper than three
        // turns, and independent of the Euler angles' square root and division, so the two
        // overlap).
        let zero = T::from_f64(0.0);
        if ORDER == 2 {
            let mut low = [zero; 10];
            gen::rotation_blocks_order2(m, &mut low);
            return super::apply_blocks::<T, 2, 4>(&low, f, out);
        }
        let mut low = [zero; 35];
        gen::rotation_blocks_order3(m, &mut low);
        super::apply_blocks::<T, 3, 9>(&low, f, out);
        if ORDER == 3 {
            return;
        }
        let (alpha, beta, gamma) = (
            multiples(ca, sa, ORDER),
            multiples(cb, sb, ORDER),
            multiples(cg, sg, ORDER),
        );
        // Band by band: gamma's turn, the quarter turn, beta's, the quarter turn back,
        // alpha's. (A macro, not a function taking the generated quarter turns as `impl Fn`:
        // the AVX lanes body must inline them, and the `Fn` shims stayed out of line.)
        macro_rules! bands {
            ($($l:literal, $size:literal => $x:ident, $xt:ident;)*) => {$(
                if ORDER > $l {
                    let range = $l * $l..$l * $l + $size;
                    let mut band: [T; $size] = f[range.clone()].try_into().unwrap();
                    let mut turned = band;
                    turn_z($l, &gamma, &mut band);
                    gen::$x(&band, &mut turned);
                    turn_z($l, &beta, &mut turned);
                    gen::$xt(&turned, &mut band);
                    turn_z($l, &alpha, &mut band);
                    out[range].copy_from_slice(&band);
                }
            )*};
        }
        bands! {
            3, 7 => x90_band3, x90t_band3;
            4, 9 => x90_band4, x90t_band4; 5, 11 => x90_band5, x90t_band5;
            6, 13 => x90_band6, x90t_band6; 7, 15 => x90_band7, x90t_band7;
        }
    }
}

/// The block-diagonal product with the order fixed at compile time, so every band loop has a
/// constant trip count and unrolls. Always inlined: the one-shot rotation's AVX lanes body
/// runs it on registers.
#[inline(always)]
fn apply_blocks<T: Arith, const ORDER: usize, const N: usize>(
    blocks: &[T],
    f: &[T],
    out: &mut [T],
) {
    let f: &[T; N] = f[..N].try_into().unwrap();
    let out: &mut [T; N] = (&mut out[..N]).try_into().unwrap();
    let blocks = &blocks[..block_offset(ORDER)];
    out[0] = f[0];
    for l in 1..ORDER {
        let size = 2 * l + 1;
        let start = l * l;
        let block = &blocks[block_offset(l)..block_offset(l) + size * size];
        for (r, row) in block.chunks_exact(size).enumerate() {
            let mut acc = T::from_f64(0.0);
            for c in 0..size {
                acc += row[c] * f[start + c];
            }
            out[start + r] = acc;
        }
    }
}

/// Applies packed band matrices (as [`Rotation::packed_blocks`] lays them out, e.g. copied
/// into a runtime buffer) to `f` of order `order`: `out = R f`.
pub fn apply_packed<T: Real>(order: usize, blocks: &[T], f: &[T], out: &mut [T]) {
    match order {
        1 => out[0] = f[0],
        2 => apply_blocks::<T, 2, 4>(blocks, f, out),
        3 => apply_blocks::<T, 3, 9>(blocks, f, out),
        4 => apply_blocks::<T, 4, 16>(blocks, f, out),
        5 => apply_blocks::<T, 5, 25>(blocks, f, out),
        6 => apply_blocks::<T, 6, 36>(blocks, f, out),
        7 => apply_blocks::<T, 7, 49>(blocks, f, out),
        _ => apply_blocks::<T, 8, 64>(blocks, f, out),
    }
}

/// The weights `u, v, w` of the Ivanic-Ruedenberg recurrence for entry `(m, n)` of band `l`
/// (`l >= 2`), with the `sqrt(2)` of the `V` term at `|m| = 1` folded into `v`. Shared by the
/// runtime recurrence and by sh-codegen's straight-line rotation code.
pub fn recurrence_weights(l: usize, m: i32, n: i32) -> [f64; 3] {
    let li = l as i32;
    let am = m.abs();
    let d0 = if m == 0 { 1.0 } else { 0.0 };
    let denom = if n.abs() == li {
        (2 * li * (2 * li - 1)) as f64
    } else {
        ((li + n) * (li - n)) as f64
    };
    let u = (((li + m) * (li - m)) as f64 / denom).sqrt();
    let v =
        0.5 * ((1.0 + d0) * ((li + am - 1) * (li + am)) as f64 / denom).sqrt() * (1.0 - 2.0 * d0);
    let w = -0.5 * (((li - am - 1) * (li - am)) as f64 / denom).sqrt() * (1.0 - d0);
    let v = if am == 1 {
        v * std::f64::consts::SQRT_2
    } else {
        v
    };
    [u, v, w]
}

/// [`recurrence_weights`] for every `(l, m, n)`, laid out like the blocks.
fn uvw_table() -> &'static [[f64; 3]] {
    static TABLE: std::sync::OnceLock<Vec<[f64; 3]>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut table = vec![[0.0; 3]; block_offset(crate::MAX_ORDER)];
        for l in 2..crate::MAX_ORDER {
            let li = l as i32;
            let size = 2 * l + 1;
            for m in -li..=li {
                for n in -li..=li {
                    table[block_offset(l) + (m + li) as usize * size + (n + li) as usize] =
                        recurrence_weights(l, m, n);
                }
            }
        }
        table
    })
}

/// One band of the Ivanic-Ruedenberg recurrence (real basis without Condon-Shortley phase).
///
/// Column by column: for output column `n`, the helper `P(i, a, n)` of the paper depends on
/// `n` only through which entries of the previous band it reads, so the three vectors
/// `P(-1, ., n)`, `P(0, ., n)`, `P(1, ., n)` are built first and every row `m` of the column
/// is then a few multiply-adds with the precomputed `u, v, w`.
fn build_band<T: Real>(l: usize, r1: &[T; 9], prev: &[T], out: &mut [T]) {
    let li = l as i32;
    let prev_size = 2 * l - 1;
    let size = 2 * l + 1;
    let r1_at = |i: i32, j: i32| r1[((i + 1) * 3 + (j + 1)) as usize];
    let table = &uvw_table()[block_offset(l)..block_offset(l) + size * size];
    // cols[i + 1][a + l - 1] = P(i, a, n), a in -(l-1)..=(l-1).
    let mut cols = [[T::ZERO; 2 * crate::MAX_ORDER - 1]; 3];
    for n in -li..=li {
        for i in -1..=1 {
            let col = &mut cols[(i + 1) as usize];
            let (r_plus, r_zero, r_minus) = (r1_at(i, 1), r1_at(i, 0), r1_at(i, -1));
            for (a, slot) in col[..prev_size].iter_mut().enumerate() {
                let row = &prev[a * prev_size..(a + 1) * prev_size];
                *slot = if n == li {
                    r_plus * row[prev_size - 1] - r_minus * row[0]
                } else if n == -li {
                    r_plus * row[0] + r_minus * row[prev_size - 1]
                } else {
                    r_zero * row[(n + li - 1) as usize]
                };
            }
        }
        let [minus, zero, plus] = &cols;
        // Reads P(i, a, n) for a in range.
        let at = |c: &[T], a: i32| c[(a + li - 1) as usize];
        for m in -li..=li {
            let slot = (m + li) as usize * size + (n + li) as usize;
            let [u, v, w] = table[slot];
            let mut value = T::ZERO;
            if m.abs() < li {
                value += T::from_f64(u) * at(zero, m);
            }
            // |m| = 1 drops the second P term (its factor 1 - delta vanishes); the sqrt(2)
            // of the first is folded into v.
            let v_term = match m {
                0 => at(plus, 1) + at(minus, -1),
                1 => at(plus, 0),
                -1 => at(minus, 0),
                m if m > 0 => at(plus, m - 1) - at(minus, -m + 1),
                m => at(plus, m + 1) + at(minus, -m - 1),
            };
            value += T::from_f64(v) * v_term;
            if m != 0 && m.abs() < li - 1 {
                let w_term = if m > 0 {
                    at(plus, m + 1) + at(minus, -m - 1)
                } else {
                    at(plus, m - 1) - at(minus, -m + 1)
                };
                value += T::from_f64(w) * w_term;
            }
            out[slot] = value;
        }
    }
}

/// Rotation about `z` by `angle` (radians, counter-clockwise seen from `+z`), same semantics as
/// [`Rotation`]: `O(n^2)` with one `sin`/`cos` pair.
pub fn rotate_z<T: Real>(order: usize, angle: T, f: &[T], out: &mut [T]) {
    let (c1, s1) = (angle.cos(), angle.sin());
    out[0] = f[0];
    for l in 1..order {
        let center = l * (l + 1);
        out[center] = f[center];
    }
    // (cm, sm) = (cos m angle, sin m angle) by the angle-addition recurrence.
    let (mut cm, mut sm) = (T::ONE, T::ZERO);
    for m in 1..order {
        (cm, sm) = (cm * c1 - sm * s1, sm * c1 + cm * s1);
        for l in m..order {
            let center = l * (l + 1);
            let (a, b) = (f[center + m], f[center - m]);
            out[center + m] = a * cm - b * sm;
            out[center - m] = a * sm + b * cm;
        }
    }
}
