//! Projected products `f * g`, squaring `f * f` and the product matrix `M_f`.
//!
//! Orders 2..=6 use generated straight-line code (`generated/product.rs`, Snyder 2006's
//! factoring: terms grouped by the pair of input indices they share, so each group costs
//! `3|S| + 6` multiplies instead of `9|S|`); order 1 and 7..=8 use the sparse tensor.

use crate::gaunt::expanded_entries;
use crate::generated::product as gen;
use crate::index::num_coeffs;
use crate::{Arith, Real};

macro_rules! dispatch_generated {
    ($order:expr, $fallback:expr, $( $n:literal => $call:expr ),* ) => {
        match $order {
            $( $n => $call, )*
            _ => $fallback,
        }
    };
}

/// `out = a * b`, the projection of the pointwise product onto order `order`.
/// All three slices must hold at least `order*order` coefficients.
///
/// Each generated order runs out of line (the bodies are `#[inline(always)]` so that lanes
/// kernels compile them for their instruction set; inlining all five into this dispatch would
/// make one huge function). When the order is known at compile time, use
/// [`product_generated`].
#[inline]
pub fn product<T: Real>(order: usize, a: &[T], b: &[T], out: &mut [T]) {
    let n = num_coeffs(order);
    let (a, b, out) = (&a[..n], &b[..n], &mut out[..n]);
    dispatch_generated!(order, product_sparse(order, a, b, out),
        2 => outlined::product2(a.try_into().unwrap(), b.try_into().unwrap(), out.try_into().unwrap()),
        3 => outlined::product3(a.try_into().unwrap(), b.try_into().unwrap(), out.try_into().unwrap()),
        4 => outlined::product4(a.try_into().unwrap(), b.try_into().unwrap(), out.try_into().unwrap()),
        5 => outlined::product5(a.try_into().unwrap(), b.try_into().unwrap(), out.try_into().unwrap()),
        6 => outlined::product6(a.try_into().unwrap(), b.try_into().unwrap(), out.try_into().unwrap())
    )
}

mod outlined {
    use super::gen;
    use crate::Real;
    macro_rules! outlined {
        ($($product:ident, $square:ident => $fp:ident, $fs:ident, $n:literal;)*) => {$(
            #[inline(never)]
            pub fn $product<T: Real>(a: &[T; $n], b: &[T; $n], c: &mut [T; $n]) {
                gen::$fp(a, b, c)
            }
            #[inline(never)]
            pub fn $square<T: Real>(f: &[T; $n], c: &mut [T; $n]) {
                gen::$fs(f, c)
            }
        )*};
    }
    outlined! {
        product2, square2 => product_order2, square_order2, 4;
        product3, square3 => product_order3, square_order3, 9;
        product4, square4 => product_order4, square_order4, 16;
        product5, square5 => product_order5, square_order5, 25;
        product6, square6 => product_order6, square_order6, 36;
    }
}

/// [`product`] for an order known at compile time (`COEFFS = order * order`, orders in
/// [`crate::GENERATED_ORDERS`]), over any [`Arith`]: with [`crate::lanes::Lanes`], `N`
/// products at once by the same generated code, operation for operation.
#[inline(always)]
pub fn product_generated<T: Arith, const COEFFS: usize>(
    a: &[T; COEFFS],
    b: &[T; COEFFS],
    out: &mut [T; COEFFS],
) {
    macro_rules! by_size {
        ($($n:literal => $f:ident),*) => {
            match COEFFS {
                $($n => gen::$f(
                    (&a[..]).try_into().unwrap(),
                    (&b[..]).try_into().unwrap(),
                    (&mut out[..]).try_into().unwrap(),
                ),)*
                _ => panic!("no generated product with {COEFFS} coefficients"),
            }
        };
    }
    by_size!(4 => product_order2, 9 => product_order3, 16 => product_order4,
             25 => product_order5, 36 => product_order6)
}

/// [`square`] for an order known at compile time (`COEFFS = order * order`, orders in
/// [`crate::GENERATED_ORDERS`]), over any [`Arith`], as [`product_generated`].
#[inline(always)]
pub fn square_generated<T: Arith, const COEFFS: usize>(f: &[T; COEFFS], out: &mut [T; COEFFS]) {
    macro_rules! by_size {
        ($($n:literal => $f:ident),*) => {
            match COEFFS {
                $($n => gen::$f(
                    (&f[..]).try_into().unwrap(),
                    (&mut out[..]).try_into().unwrap(),
                ),)*
                _ => panic!("no generated square of {COEFFS} coefficients"),
            }
        };
    }
    by_size!(4 => square_order2, 9 => square_order3, 16 => square_order4,
             25 => square_order5, 36 => square_order6)
}

/// `out = f * f` (cheaper than [`product`]: symmetric terms are computed once).
#[inline]
pub fn square<T: Real>(order: usize, f: &[T], out: &mut [T]) {
    let n = num_coeffs(order);
    let (f, out) = (&f[..n], &mut out[..n]);
    dispatch_generated!(order, product_sparse(order, f, f, out),
        2 => outlined::square2(f.try_into().unwrap(), out.try_into().unwrap()),
        3 => outlined::square3(f.try_into().unwrap(), out.try_into().unwrap()),
        4 => outlined::square4(f.try_into().unwrap(), out.try_into().unwrap()),
        5 => outlined::square5(f.try_into().unwrap(), out.try_into().unwrap()),
        6 => outlined::square6(f.try_into().unwrap(), out.try_into().unwrap())
    )
}

/// The plain sparse loop `c_i = sum G_ijk a_j b_k` over every nonzero entry (any order).
/// Entries are grouped by `i` and summed with four independent accumulators, so the loop is
/// bound by arithmetic rather than by one long chain of dependent additions.
pub fn product_sparse<T: Real>(order: usize, a: &[T], b: &[T], out: &mut [T]) {
    let n = num_coeffs(order);
    out[..n].fill(T::ZERO);
    for row in expanded_entries(order).chunk_by(|x, y| x.i == y.i) {
        let mut acc = [T::ZERO; 4];
        let mut quads = row.chunks_exact(4);
        for quad in &mut quads {
            for (acc, e) in acc.iter_mut().zip(quad) {
                *acc += T::from_f64(e.value) * a[e.j as usize] * b[e.k as usize];
            }
        }
        for e in quads.remainder() {
            acc[0] += T::from_f64(e.value) * a[e.j as usize] * b[e.k as usize];
        }
        out[row[0].i as usize] = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    }
}

/// The product matrix `(M_f)_ij = sum_k G_ijk f_k` (row-major, `n^2 x n^2`, symmetric), so
/// that `f * g = M_f g`.
pub fn product_matrix<T: Real>(order: usize, f: &[T]) -> Vec<T> {
    let n = num_coeffs(order);
    let mut m = vec![T::ZERO; n * n];
    for e in expanded_entries(order) {
        m[e.i as usize * n + e.j as usize] += T::from_f64(e.value) * f[e.k as usize];
    }
    m
}
