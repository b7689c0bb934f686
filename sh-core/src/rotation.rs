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

use crate::index::{check_order, num_coeffs};
use crate::{Real, ShError};

/// Precomputed block-diagonal rotation of SH vectors of one order.
#[derive(Clone, Debug)]
pub struct Rotation<T> {
    order: usize,
    /// Band `l`'s `(2l+1) x (2l+1)` row-major block starts at `block_offset(l)`.
    blocks: Vec<T>,
}

/// Offset of band `l`'s block: `sum_{k<l} (2k+1)^2`.
const fn block_offset(l: usize) -> usize {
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
            return Err(ShError::NotARotation { reason: "non-finite entry".into() });
        }
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| md[k][i] * md[k][j]).sum();
                let expected = if i == j { 1.0 } else { 0.0 };
                if (dot - expected).abs() > 1e-4 {
                    return Err(ShError::NotARotation {
                        reason: format!("columns {i} and {j} have dot product {dot:.6}, expected {expected}"),
                    });
                }
            }
        }
        let det = md[0][0] * (md[1][1] * md[2][2] - md[1][2] * md[2][1])
            - md[0][1] * (md[1][0] * md[2][2] - md[1][2] * md[2][0])
            + md[0][2] * (md[1][0] * md[2][1] - md[1][1] * md[2][0]);
        if det < 0.0 {
            return Err(ShError::NotARotation { reason: format!("determinant {det:.6} (a reflection)") });
        }
        Ok(Self::from_matrix_unchecked(order, m))
    }

    /// From a unit quaternion `[x, y, z, w]` (glam's order); it is normalised first.
    pub fn from_quaternion(order: usize, q: [T; 4]) -> Result<Self, ShError> {
        let len2 = q.iter().fold(T::ZERO, |acc, &c| acc + c * c);
        if !(len2.is_finite() && len2 > T::ZERO) {
            return Err(ShError::NotARotation { reason: "zero or non-finite quaternion".into() });
        }
        let inv = T::ONE / len2.sqrt();
        let [x, y, z, w] = q.map(|c| c * inv);
        let two = T::from_f64(2.0);
        let m = [
            [T::ONE - two * (y * y + z * z), two * (x * y - w * z), two * (x * z + w * y)],
            [two * (x * y + w * z), T::ONE - two * (x * x + z * z), two * (y * z - w * x)],
            [two * (x * z - w * y), two * (y * z + w * x), T::ONE - two * (x * x + y * y)],
        ];
        Self::from_matrix(order, m)
    }

    /// Builds the band matrices without checking `m`: the per-frame runtime path, for
    /// matrices that are rotations by construction. `order` must be in `1..=8`.
    pub fn from_matrix_unchecked(order: usize, m: [[T; 3]; 3]) -> Self {
        let mut blocks = vec![T::ZERO; block_offset(order)];
        blocks[0] = T::ONE;
        if order == 1 {
            return Self { order, blocks };
        }
        // Band 1 in the basis (y, z, x) (no Condon-Shortley phase): D1 = P R P^T.
        const PERM: [usize; 3] = [1, 2, 0];
        let mut r1 = [T::ZERO; 9];
        for a in 0..3 {
            for b in 0..3 {
                r1[a * 3 + b] = m[PERM[a]][PERM[b]];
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

    pub fn order(&self) -> usize {
        self.order
    }

    /// Band `l`'s `(2l+1) x (2l+1)` matrix, row-major, rows and columns ordered `m = -l..=l`.
    pub fn band(&self, l: usize) -> &[T] {
        &self.blocks[block_offset(l)..block_offset(l + 1)]
    }

    /// `out = D f` for `f` of this rotation's order.
    #[inline]
    pub fn apply(&self, f: &[T], out: &mut [T]) {
        let n = num_coeffs(self.order);
        let (f, out) = (&f[..n], &mut out[..n]);
        out[0] = f[0];
        for l in 1..self.order {
            let size = 2 * l + 1;
            let start = l * l;
            let block = &self.blocks[block_offset(l)..block_offset(l) + size * size];
            let input = &f[start..start + size];
            for (row, o) in block.chunks_exact(size).zip(&mut out[start..start + size]) {
                let mut acc = T::ZERO;
                for (r, x) in row.iter().zip(input) {
                    acc += *r * *x;
                }
                *o = acc;
            }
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

/// One band of the Ivanic-Ruedenberg recurrence (real basis without Condon-Shortley phase).
fn build_band<T: Real>(l: usize, r1: &[T; 9], prev: &[T], out: &mut [T]) {
    let li = l as i32;
    let prev_size = 2 * l - 1;
    let r1_at = |i: i32, j: i32| r1[((i + 1) * 3 + (j + 1)) as usize];
    let prev_at = |a: i32, b: i32| prev[((a + li - 1) as usize) * prev_size + (b + li - 1) as usize];
    let p = |i: i32, a: i32, b: i32| -> T {
        if b == li {
            r1_at(i, 1) * prev_at(a, li - 1) - r1_at(i, -1) * prev_at(a, -li + 1)
        } else if b == -li {
            r1_at(i, 1) * prev_at(a, -li + 1) + r1_at(i, -1) * prev_at(a, li - 1)
        } else {
            r1_at(i, 0) * prev_at(a, b)
        }
    };
    let size = 2 * l + 1;
    for m in -li..=li {
        for n in -li..=li {
            let am = m.abs();
            let d0 = if m == 0 { 1.0 } else { 0.0 };
            let denom = if n.abs() == li { (2 * li * (2 * li - 1)) as f64 } else { ((li + n) * (li - n)) as f64 };
            let u = (((li + m) * (li - m)) as f64 / denom).sqrt();
            let v = 0.5 * ((1.0 + d0) * ((li + am - 1) * (li + am)) as f64 / denom).sqrt() * (1.0 - 2.0 * d0);
            let w = -0.5 * (((li - am - 1) * (li - am)) as f64 / denom).sqrt() * (1.0 - d0);
            let mut value = T::ZERO;
            if u != 0.0 {
                value += T::from_f64(u) * p(0, m, n);
            }
            if v != 0.0 {
                let term = if m == 0 {
                    p(1, 1, n) + p(-1, -1, n)
                } else if m > 0 {
                    let d1 = if m == 1 { 1.0 } else { 0.0 };
                    p(1, m - 1, n) * T::from_f64((1.0 + d1).sqrt()) - p(-1, -m + 1, n) * T::from_f64(1.0 - d1)
                } else {
                    let d1 = if m == -1 { 1.0 } else { 0.0 };
                    p(1, m + 1, n) * T::from_f64(1.0 - d1) + p(-1, -m - 1, n) * T::from_f64((1.0 + d1).sqrt())
                };
                value += T::from_f64(v) * term;
            }
            if w != 0.0 {
                let term = if m > 0 {
                    p(1, m + 1, n) + p(-1, -m - 1, n)
                } else {
                    p(1, m - 1, n) - p(-1, -m + 1, n)
                };
                value += T::from_f64(w) * term;
            }
            out[(m + li) as usize * size + (n + li) as usize] = value;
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
