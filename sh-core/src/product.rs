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
#[inline]
pub fn product<T: Real>(order: usize, a: &[T], b: &[T], out: &mut [T]) {
    let n = num_coeffs(order);
    let (a, b, out) = (&a[..n], &b[..n], &mut out[..n]);
    dispatch_generated!(order, product_sparse(order, a, b, out),
        2 => gen::product_order2(a.try_into().unwrap(), b.try_into().unwrap(), out.try_into().unwrap()),
        3 => gen::product_order3(a.try_into().unwrap(), b.try_into().unwrap(), out.try_into().unwrap()),
        4 => gen::product_order4(a.try_into().unwrap(), b.try_into().unwrap(), out.try_into().unwrap()),
        5 => gen::product_order5(a.try_into().unwrap(), b.try_into().unwrap(), out.try_into().unwrap()),
        6 => gen::product_order6(a.try_into().unwrap(), b.try_into().unwrap(), out.try_into().unwrap())
    )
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

/// `out = f * f` (cheaper than [`product`]: symmetric terms are computed once).
#[inline]
pub fn square<T: Real>(order: usize, f: &[T], out: &mut [T]) {
    let n = num_coeffs(order);
    let (f, out) = (&f[..n], &mut out[..n]);
    dispatch_generated!(order, product_sparse(order, f, f, out),
        2 => gen::square_order2(f.try_into().unwrap(), out.try_into().unwrap()),
        3 => gen::square_order3(f.try_into().unwrap(), out.try_into().unwrap()),
        4 => gen::square_order4(f.try_into().unwrap(), out.try_into().unwrap()),
        5 => gen::square_order5(f.try_into().unwrap(), out.try_into().unwrap()),
        6 => gen::square_order6(f.try_into().unwrap(), out.try_into().unwrap())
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
