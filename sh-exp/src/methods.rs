//! The four SH exp methods, generic over `f32` and `f64`.
//!
//! All of them isolate the DC term first: `exp(f) = e^(f_0/sqrt(4 pi)) exp(f^)` with `f^` the
//! function minus its mean (the factor is `e^(f_0/sqrt(4 pi))`, not `sqrt(4/pi)`: a pitfall of
//! a public implementation).

use sh_core::{num_coeffs, square, Real};

use crate::logexp::{exp_accurate, SQRT_4PI};
use crate::tables::{HasTables, OlTable};

/// How `exp` is evaluated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExpMethod {
    /// Eigen-decomposition of `M_f` in f64 (the reference; slow).
    Accurate,
    /// Product series: `f^` is scaled by `2^-s` into `|f^| <= 1` (`s = 0` when it already is),
    /// the Taylor series is summed with `terms` products (Horner), then squared `s` times.
    /// Truncation error below `1/(terms+1)!` relative before the squarings.
    Ps {
        /// Series terms.
        terms: usize,
    },
    /// Optimal linear: `exp(f^) ~ a(|f^|) 1 + b(|f^|) f^` from the fitted table; one scalar
    /// lookup and `n^2` multiply-adds. Inputs beyond the table (`|f^| > 8`) are clamped.
    Ol,
    /// Scaling and squaring: `f^` is scaled by `2^-k` into `|f^| <= threshold`, OL is applied,
    /// then the result is squared `k` times with the generated squaring code.
    Hyb {
        /// The bound on `|f^|` before OL.
        threshold: f64,
    },
}

impl ExpMethod {
    /// PS with 8 terms (error below `1/9! ~ 2.8e-6` before squarings).
    pub const PS: ExpMethod = ExpMethod::Ps { terms: 8 };
    /// HYB with `|f^| <= 1/4` before OL.
    pub const HYB: ExpMethod = ExpMethod::Hyb { threshold: 0.25 };
    /// Every method with its default parameters, in report order.
    pub const ALL: [ExpMethod; 4] = [
        ExpMethod::Accurate,
        ExpMethod::PS,
        ExpMethod::Ol,
        ExpMethod::HYB,
    ];

    /// The name reports and scene files use.
    pub fn name(self) -> &'static str {
        match self {
            ExpMethod::Accurate => "accurate",
            ExpMethod::Ps { .. } => "ps",
            ExpMethod::Ol => "ol",
            ExpMethod::Hyb { .. } => "hyb",
        }
    }
}

impl std::str::FromStr for ExpMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "accurate" => Ok(ExpMethod::Accurate),
            "ps" => Ok(ExpMethod::PS),
            "ol" => Ok(ExpMethod::Ol),
            "hyb" => Ok(ExpMethod::HYB),
            other => Err(format!(
                "unknown exp method '{other}' (accurate, ps, ol, hyb)"
            )),
        }
    }
}

fn hat_norm<T: Real>(f: &[T]) -> T {
    f[1..].iter().fold(T::ZERO, |acc, &v| acc + v * v).sqrt()
}

/// `out = exp(f)` of order `order` (`2..=8`) by `method`.
pub fn exp<T: HasTables>(order: usize, f: &[T], method: ExpMethod, out: &mut [T]) {
    exp_with(order, f, method, &T::tables(order).ol, out)
}

/// [`exp`] with an explicit OL table (fitted for the log table the logs came from).
pub fn exp_with<T: Real>(
    order: usize,
    f: &[T],
    method: ExpMethod,
    table: &OlTable<T>,
    out: &mut [T],
) {
    let n = num_coeffs(order);
    let (f, out) = (&f[..n], &mut out[..n]);
    if let ExpMethod::Accurate = method {
        let g = exp_accurate(order, &f.iter().map(|v| v.to_f64()).collect::<Vec<_>>());
        out.iter_mut().zip(g).for_each(|(o, v)| *o = T::from_f64(v));
        return;
    }
    let dc = (f[0] * T::from_f64(1.0 / SQRT_4PI)).exp();
    let norm = hat_norm(f);
    let mut hat = [T::ZERO; 64];
    hat[1..n].copy_from_slice(&f[1..]);
    let hat = &mut hat[..n];
    match method {
        ExpMethod::Ol => ol(table, hat, norm, out),
        ExpMethod::Hyb { threshold } => {
            scaled(order, hat, norm, threshold, out, |_, hat, norm, out| {
                ol(table, hat, norm, out)
            })
        }
        ExpMethod::Ps { terms } => scaled(order, hat, norm, 1.0, out, |order, hat, _, out| {
            series(order, hat, terms, out)
        }),
        ExpMethod::Accurate => unreachable!(),
    }
    out.iter_mut().for_each(|v| *v *= dc);
}

/// OL on a zero-mean `hat` with norm `norm`.
fn ol<T: Real>(table: &OlTable<T>, hat: &[T], norm: T, out: &mut [T]) {
    let (a, b) = table.lookup(norm);
    for (o, h) in out.iter_mut().zip(hat) {
        *o = b * *h;
    }
    out[0] = a * T::from_f64(SQRT_4PI);
}

/// Scales `hat` by `2^-k` into `norm <= threshold`, runs `small`, squares `k` times.
fn scaled<T: Real>(
    order: usize,
    hat: &mut [T],
    norm: T,
    threshold: f64,
    out: &mut [T],
    small: impl Fn(usize, &[T], T, &mut [T]),
) {
    let mut k = 0;
    let mut norm = norm;
    let limit = T::from_f64(threshold);
    // A bounded loop: 2^64 covers any finite f32 or f64 norm that matters.
    while norm > limit && k < 64 {
        norm *= T::from_f64(0.5);
        k += 1;
    }
    if k > 0 {
        let scale = T::from_f64(0.5f64.powi(k));
        hat.iter_mut().for_each(|v| *v *= scale);
    }
    small(order, hat, norm, out);
    let mut tmp = [T::ZERO; 64];
    for _ in 0..k {
        square(order, out, &mut tmp);
        out.copy_from_slice(&tmp[..out.len()]);
    }
}

/// `sum_{k<=terms} hat^k / k!` by Horner: `1 + hat (1 + hat/2 (1 + hat/3 (...)))`.
fn series<T: Real>(order: usize, hat: &[T], terms: usize, out: &mut [T]) {
    let n = hat.len();
    let one = T::from_f64(SQRT_4PI);
    out.fill(T::ZERO);
    out[0] = one;
    let mut tmp = [T::ZERO; 64];
    for k in (1..=terms).rev() {
        // out = 1 + (hat * out) / k
        sh_core::product(order, hat, out, &mut tmp[..n]);
        let inv = T::from_f64(1.0 / k as f64);
        for (o, t) in out.iter_mut().zip(&tmp[..n]) {
            *o = *t * inv;
        }
        out[0] += one;
    }
}
