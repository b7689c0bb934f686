//! Evaluation of the real SH basis at unit directions.
//!
//! Two independent paths compute the same values: [`eval`] dispatches to generated
//! straight-line polynomials (one per order, `generated/eval.rs`, Sloan 2013's scheme:
//! associated Legendre recurrences in `z` with folded constants and `cos(m phi) sin^m(theta)`
//! built from `x`, `y`), and [`eval_recurrence`] is the general recurrence for any order.
//! Tests hold them to each other and to values computed outside the project.

use crate::generated::eval as gen;
pub use crate::generated::eval::{
    eval_order1, eval_order2, eval_order3, eval_order4, eval_order5, eval_order6, eval_order7,
    eval_order8,
};
use crate::index::{check_order, num_coeffs};
use crate::lanes::Isa;
use crate::{Arith, Real, ShError};

/// Normalisation `K_lm = sqrt((2l+1)/(4 pi) (l-m)!/(l+m)!)`, `m >= 0`, in f64.
pub fn normalization(l: usize, m: usize) -> f64 {
    let mut ratio = 1.0;
    for k in (l - m + 1)..=(l + m) {
        ratio /= k as f64;
    }
    ((2 * l + 1) as f64 / (4.0 * std::f64::consts::PI) * ratio).sqrt()
}

/// Evaluates all `order*order` basis functions at the unit direction `dir` into `out`
/// (generated code; `order` in `1..=8`, the recurrence above). `dir` must have unit length.
///
/// Each order runs out of line: with all eight generated bodies inlined into one function,
/// LLVM's code for the dispatch was three times slower than the body alone. When the order
/// is known, call [`eval_order3`] and friends directly (they inline), or use [`eval_batch`].
pub fn eval<T: Real>(order: usize, dir: [T; 3], out: &mut [T]) {
    let [x, y, z] = dir;
    let out = &mut out[..num_coeffs(order)];
    match order {
        1 => outlined::eval1(x, y, z, out.try_into().unwrap()),
        2 => outlined::eval2(x, y, z, out.try_into().unwrap()),
        3 => outlined::eval3(x, y, z, out.try_into().unwrap()),
        4 => outlined::eval4(x, y, z, out.try_into().unwrap()),
        5 => outlined::eval5(x, y, z, out.try_into().unwrap()),
        6 => outlined::eval6(x, y, z, out.try_into().unwrap()),
        7 => outlined::eval7(x, y, z, out.try_into().unwrap()),
        8 => outlined::eval8(x, y, z, out.try_into().unwrap()),
        _ => eval_recurrence(order, dir, out),
    }
}

mod outlined {
    use super::gen;
    use crate::Real;
    macro_rules! outlined {
        ($($name:ident => $f:ident, $n:literal;)*) => {$(
            #[inline(never)]
            pub fn $name<T: Real>(x: T, y: T, z: T, out: &mut [T; $n]) {
                gen::$f(x, y, z, out)
            }
        )*};
    }
    /// One order's rows of [`super::eval_batch`].
    #[inline(never)]
    pub fn rows<T: Real, const COEFFS: usize>(dirs: &[[T; 3]], out: &mut [T]) {
        for (d, row) in dirs.iter().zip(out.chunks_exact_mut(COEFFS)) {
            super::eval_generated::<T, COEFFS>(d[0], d[1], d[2], row.try_into().unwrap());
        }
    }
    outlined! {
        eval1 => eval_order1, 1; eval2 => eval_order2, 4; eval3 => eval_order3, 9;
        eval4 => eval_order4, 16; eval5 => eval_order5, 25; eval6 => eval_order6, 36;
        eval7 => eval_order7, 49; eval8 => eval_order8, 64;
    }
}

/// [`eval`] for an order known at compile time (`COEFFS = order * order`, orders 1..=8),
/// over any [`Arith`]: with [`crate::lanes::Lanes`], `N` directions at once by the same
/// generated code, operation for operation.
#[inline(always)]
pub fn eval_generated<T: Arith, const COEFFS: usize>(x: T, y: T, z: T, out: &mut [T; COEFFS]) {
    macro_rules! by_size {
        ($($n:literal => $f:ident),*) => {
            match COEFFS {
                $($n => gen::$f(x, y, z, (&mut out[..]).try_into().unwrap()),)*
                _ => panic!("no generated basis with {COEFFS} coefficients"),
            }
        };
    }
    by_size!(1 => eval_order1, 4 => eval_order2, 9 => eval_order3, 16 => eval_order4, 25 => eval_order5,
             36 => eval_order6, 49 => eval_order7, 64 => eval_order8)
}

/// Evaluates the basis at many unit directions; `out` holds `dirs.len()` rows of `order*order`.
/// The order is dispatched once, outside the loop (each order's loop runs out of line).
pub fn eval_batch<T: Real>(order: usize, dirs: &[[T; 3]], out: &mut [T]) {
    let n = num_coeffs(order);
    assert_eq!(out.len(), dirs.len() * n, "eval_batch: output length");
    match order {
        1 => outlined::rows::<T, 1>(dirs, out),
        2 => outlined::rows::<T, 4>(dirs, out),
        3 => outlined::rows::<T, 9>(dirs, out),
        4 => outlined::rows::<T, 16>(dirs, out),
        5 => outlined::rows::<T, 25>(dirs, out),
        6 => outlined::rows::<T, 36>(dirs, out),
        7 => outlined::rows::<T, 49>(dirs, out),
        8 => outlined::rows::<T, 64>(dirs, out),
        _ => {
            for (d, row) in dirs.iter().zip(out.chunks_exact_mut(n)) {
                eval_recurrence(order, *d, row);
            }
        }
    }
}

/// [`eval_batch`] for `f32` on the instruction set `isa` ([`Isa::active`] for the best this
/// CPU has): with [`Isa::Avx2`] (and [`Isa::Avx512`], which runs the same AVX2 build), 8
/// directions at a time through the same generated code in AVX registers ([`crate::avx2`]),
/// then written out as rows. The values are bit for bit those of [`eval_batch`] (the lanes do
/// not fuse multiplies and adds). `isa` must be [`Isa::available`].
pub fn eval_batch_f32(isa: Isa, order: usize, dirs: &[[f32; 3]], out: &mut [f32]) {
    assert!(
        isa.available(),
        "eval_batch_f32: {} is not available",
        isa.name()
    );
    let n = num_coeffs(order);
    assert_eq!(out.len(), dirs.len() * n, "eval_batch_f32: output length");
    macro_rules! by_order {
        ($($order:literal => $n:literal),*) => {
            match (isa, order) {
                $(
                    #[cfg(target_arch = "x86_64")]
                    (Isa::Avx2 | Isa::Avx512, $order) => {
                        // SAFETY: AVX2 and FMA are available (asserted above).
                        unsafe { crate::avx2::eval_rows::<$n>(dirs, out) }
                    }
                )*
                _ => eval_batch(order, dirs, out),
            }
        };
    }
    by_order!(2 => 4, 3 => 9, 4 => 16, 5 => 25, 6 => 36, 7 => 49, 8 => 64)
}

/// Checked evaluation for user input: normalises `dir`, rejects zero, NaN and infinite vectors.
pub fn eval_direction<T: Real>(order: usize, dir: [T; 3]) -> Result<Vec<T>, ShError> {
    check_order(order)?;
    let len2 = dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2];
    if !(len2.is_finite() && len2 > T::ZERO) {
        return Err(ShError::BadDirection {
            dir: dir.map(Real::to_f64),
        });
    }
    let inv = T::ONE / len2.sqrt();
    let mut out = vec![T::ZERO; num_coeffs(order)];
    eval(order, dir.map(|c| c * inv), &mut out);
    Ok(out)
}

/// The general recurrence: associated Legendre functions divided by `sin^m(theta)` (so no
/// square root is needed) times `Re/Im (x + i y)^m`. Any order; `dir` must have unit length.
pub fn eval_recurrence<T: Real>(order: usize, dir: [T; 3], out: &mut [T]) {
    let [x, y, z] = dir;
    let out = &mut out[..num_coeffs(order)];
    // (c, s) = Re, Im of (x + i y)^m.
    let (mut c, mut s) = (T::ONE, T::ZERO);
    // Q_m^m = (-1)^m (2m-1)!!, the Condon-Shortley phase included.
    let mut q_mm = T::ONE;
    for m in 0..order {
        let mut q_prev = T::ZERO;
        let mut q = q_mm;
        for l in m..order {
            if l > m {
                let next = if l == m + 1 {
                    T::from_f64((2 * m + 1) as f64) * z * q
                } else {
                    (T::from_f64((2 * l - 1) as f64) * z * q
                        - T::from_f64((l + m - 1) as f64) * q_prev)
                        / T::from_f64((l - m) as f64)
                };
                q_prev = q;
                q = next;
            }
            let k = normalization(l, m);
            let lm = l * (l + 1);
            if m == 0 {
                out[lm] = T::from_f64(k) * q;
            } else {
                let kq = T::from_f64(k * std::f64::consts::SQRT_2) * q;
                out[lm + m] = kq * c;
                out[lm - m] = kq * s;
            }
        }
        let (c_next, s_next) = (x * c - y * s, x * s + y * c);
        c = c_next;
        s = s_next;
        q_mm = -q_mm * T::from_f64((2 * m + 1) as f64);
    }
}
