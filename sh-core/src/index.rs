//! Orders, bands and the flat coefficient index `l*(l+1)+m`.

use crate::ShError;

/// The highest order (number of bands) sh-core supports.
pub const MAX_ORDER: usize = 8;

/// The orders with generated straight-line products and squares (sh-codegen), and so the
/// orders the GPU kernels are built for.
pub const GENERATED_ORDERS: std::ops::RangeInclusive<usize> = 2..=6;

/// Number of coefficients of order `order` (bands `0..order`).
#[inline]
pub const fn num_coeffs(order: usize) -> usize {
    order * order
}

/// Flat index of band `l`, degree `m` (`-l <= m <= l`).
#[inline]
pub const fn index(l: usize, m: i32) -> usize {
    (l * (l + 1)).wrapping_add_signed(m as isize)
}

/// Band `l` and degree `m` of a flat index.
#[inline]
pub fn band_and_degree(i: usize) -> (usize, i32) {
    let l = (i as f64).sqrt() as usize;
    // Guard against rounding of the square root near perfect squares.
    let l = if (l + 1) * (l + 1) <= i {
        l + 1
    } else if l * l > i {
        l - 1
    } else {
        l
    };
    (l, i as i32 - (l * (l + 1)) as i32)
}

/// Checks that `order` is within `1..=MAX_ORDER`.
pub fn check_order(order: usize) -> Result<(), ShError> {
    if (1..=MAX_ORDER).contains(&order) {
        Ok(())
    } else {
        Err(ShError::UnsupportedOrder {
            order,
            max: MAX_ORDER,
        })
    }
}

/// Checks that a coefficient slice has exactly `order*order` entries.
pub fn check_len(order: usize, len: usize, what: &'static str) -> Result<(), ShError> {
    check_order(order)?;
    if len == num_coeffs(order) {
        Ok(())
    } else {
        Err(ShError::WrongLength {
            what,
            expected: num_coeffs(order),
            got: len,
            order,
        })
    }
}

/// The order of a coefficient vector of length `len`, if `len` is a perfect square in range.
pub fn order_of_len(len: usize) -> Result<usize, ShError> {
    let n = (len as f64).sqrt().round() as usize;
    if n * n == len && (1..=MAX_ORDER).contains(&n) {
        Ok(n)
    } else {
        Err(ShError::NotASquare { len })
    }
}
