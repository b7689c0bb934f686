//! Sphere log-visibility tables and the OL `a, b` tables, generated on first use.
//!
//! Both are code, not data: [`SphereLogTable::build`] takes the closed-form cap visibility of
//! sh-core and its zonal log (an `order x order` eigenproblem per sample); [`OlTable::build`]
//! fits `a, b` by least squares over random sphere configurations (documented there). The
//! per-order tables are built once per process ([`HasTables::tables`]).

use std::f64::consts::FRAC_PI_2;
use std::sync::OnceLock;

use rayon::prelude::*;
use sh_core::sampling::SplitMix64;
use sh_core::zonal::cap_visibility;
use sh_core::{num_coeffs, Real, MAX_ORDER};

use crate::logexp::{exp_accurate, log_zonal, SQRT_4PI};

/// Intervals of the sphere table over `theta_s in [0, pi/2]` (`THETA_INTERVALS + 1` samples).
pub const THETA_INTERVALS: usize = 1024;

/// Entries of the OL table over `|f^| in [0, OL_MAX_NORM]`.
pub const OL_ENTRIES: usize = 64;

/// The largest `|f^|` the OL table covers; beyond it OL clamps to the last entry (and loses
/// accuracy: HYB exists for that).
pub const OL_MAX_NORM: f64 = 8.0;

/// The zonal log of the visibility of a sphere that subtends half-angle `theta_s`, tabulated.
#[derive(Clone, Debug)]
pub struct SphereLogTable<T> {
    /// SH order.
    pub order: usize,
    /// `(THETA_INTERVALS + 1) x order`, row `k` at `theta_s = k pi / (2 THETA_INTERVALS)`.
    pub values: Vec<T>,
    /// The DC coefficient of the log of total occlusion (a point inside a sphere).
    pub inside_dc: T,
}

impl SphereLogTable<f64> {
    /// Builds the table at `order` (f64).
    pub fn build(order: usize) -> Self {
        let values: Vec<f64> = (0..=THETA_INTERVALS)
            .into_par_iter()
            .flat_map_iter(|k| {
                let theta = FRAC_PI_2 * k as f64 / THETA_INTERVALS as f64;
                log_zonal(order, &cap_visibility(order, theta))
            })
            .collect();
        Self {
            order,
            values,
            inside_dc: Self::build_inside_dc(order),
        }
    }

    /// The DC log of total occlusion at `order` (the floored log of zero visibility).
    pub fn build_inside_dc(order: usize) -> f64 {
        log_zonal(order, &vec![0.0; order])[0]
    }
}

impl<T: Real> SphereLogTable<T> {
    /// Linear interpolation at `theta_s` (clamped to `[0, pi/2]`) into `out[..order]`.
    #[inline]
    pub fn lookup(&self, theta: T, out: &mut [T]) {
        let x = (theta * T::from_f64(THETA_INTERVALS as f64 / FRAC_PI_2)).max(T::ZERO);
        let x = x.min(T::from_f64(THETA_INTERVALS as f64));
        let k = (x.to_f64() as usize).min(THETA_INTERVALS - 1);
        let t = x - T::from_f64(k as f64);
        let (lo, hi) = (
            &self.values[k * self.order..],
            &self.values[(k + 1) * self.order..],
        );
        for l in 0..self.order {
            out[l] = lo[l] + t * (hi[l] - lo[l]);
        }
    }

    /// The table in another precision.
    pub fn cast<U: Real>(&self) -> SphereLogTable<U> {
        SphereLogTable {
            order: self.order,
            values: self
                .values
                .iter()
                .map(|v| U::from_f64(v.to_f64()))
                .collect(),
            inside_dc: U::from_f64(self.inside_dc.to_f64()),
        }
    }
}

/// The optimal-linear approximation `exp(f^) ~ a(|f^|) 1 + b(|f^|) f^`, tabulated.
#[derive(Clone, Debug)]
pub struct OlTable<T> {
    /// SH order.
    pub order: usize,
    /// `OL_ENTRIES` values at `|f^| = k OL_MAX_NORM / (OL_ENTRIES - 1)`.
    pub a: Vec<T>,
    /// The `b` entries at the same norms.
    pub b: Vec<T>,
    /// How many fitting samples fell in range (for reports).
    pub samples: usize,
}

/// How the OL fit draws its representative sphere configurations (seeded, deterministic):
/// `OL_FIT_CONFIGURATIONS` configurations; each has `k = round(2^(6u))` spheres (`u` uniform,
/// so 1 to 64 spheres, log-uniform), each sphere at a uniform direction with `sin(theta_s)`
/// uniform in `[0.02, 0.98]`; `f` is the sum of their tabulated logs, `f^` its non-DC part.
pub const OL_FIT_CONFIGURATIONS: usize = 20000;

impl OlTable<f64> {
    /// Fits the table at `order` (seeded, f64).
    pub fn build(order: usize, spheres: &SphereLogTable<f64>) -> Self {
        let n = num_coeffs(order);
        // Each sample: (|f^|, f^ . e, |f^|^2, e_0) with e = exp(f^) by the accurate method.
        let samples: Vec<(f64, f64, f64, f64)> = (0..OL_FIT_CONFIGURATIONS)
            .into_par_iter()
            .filter_map(|s| {
                let mut rng = SplitMix64::new(0x00A1_1F17 ^ ((order as u64) << 32) ^ s as u64);
                let count = (2f64.powf(6.0 * rng.uniform())).round().max(1.0) as usize;
                let mut f = vec![0.0; n];
                let mut zonal = vec![0.0; order];
                let mut rotated = vec![0.0; n];
                for _ in 0..count {
                    let theta = rng.range(0.02, 0.98).asin();
                    spheres.lookup(theta, &mut zonal);
                    sh_core::zonal::rotate_zonal_to(order, &zonal, rng.direction(), &mut rotated);
                    f.iter_mut().zip(&rotated).for_each(|(a, b)| *a += b);
                }
                f[0] = 0.0;
                let norm2: f64 = f.iter().map(|v| v * v).sum();
                let norm = norm2.sqrt();
                if norm > OL_MAX_NORM || norm == 0.0 {
                    return None;
                }
                let e = exp_accurate(order, &f);
                let dot: f64 = f.iter().zip(&e).map(|(a, b)| a * b).sum();
                Some((norm, dot, norm2, e[0]))
            })
            .collect();
        // Least squares per entry with tent weights over |f^|. Since 1 . f^ = 0 the normal
        // equations decouple: a = sum w e_0 / (sqrt(4 pi) sum w), b = sum w f^.e / sum w |f^|^2.
        let step = OL_MAX_NORM / (OL_ENTRIES - 1) as f64;
        let mut acc = vec![[0.0f64; 4]; OL_ENTRIES];
        for &(norm, dot, norm2, e0) in &samples {
            let x = norm / step;
            let k = (x as usize).min(OL_ENTRIES - 2);
            let t = x - k as f64;
            for (entry, w) in [(k, 1.0 - t), (k + 1, t)] {
                acc[entry][0] += w * e0;
                acc[entry][1] += w;
                acc[entry][2] += w * dot;
                acc[entry][3] += w * norm2;
            }
        }
        let mut a = vec![f64::NAN; OL_ENTRIES];
        let mut b = vec![f64::NAN; OL_ENTRIES];
        // exp(f^) -> 1 + f^ as |f^| -> 0.
        a[0] = 1.0;
        b[0] = 1.0;
        for k in 1..OL_ENTRIES {
            if acc[k][1] > 1e-9 && acc[k][3] > 0.0 {
                a[k] = acc[k][0] / (SQRT_4PI * acc[k][1]);
                b[k] = acc[k][2] / acc[k][3];
            }
        }
        // Entries no sample reached: interpolate between fitted neighbours, or hold the last.
        fill_gaps(&mut a);
        fill_gaps(&mut b);
        Self {
            order,
            a,
            b,
            samples: samples.len(),
        }
    }
}

fn fill_gaps(values: &mut [f64]) {
    let known: Vec<usize> = (0..values.len())
        .filter(|&k| values[k].is_finite())
        .collect();
    for k in 0..values.len() {
        if values[k].is_finite() {
            continue;
        }
        let below = known.iter().rev().find(|&&j| j < k).copied();
        let above = known.iter().find(|&&j| j > k).copied();
        values[k] = match (below, above) {
            (Some(lo), Some(hi)) => {
                let t = (k - lo) as f64 / (hi - lo) as f64;
                values[lo] + t * (values[hi] - values[lo])
            }
            (Some(lo), None) => values[lo],
            (None, Some(hi)) => values[hi],
            (None, None) => 1.0,
        };
    }
}

impl<T: Real> OlTable<T> {
    /// `(a, b)` at `|f^| = norm`, clamped to the table's range.
    #[inline]
    pub fn lookup(&self, norm: T) -> (T, T) {
        let x = (norm * T::from_f64((OL_ENTRIES - 1) as f64 / OL_MAX_NORM)).max(T::ZERO);
        let x = x.min(T::from_f64((OL_ENTRIES - 1) as f64));
        let k = (x.to_f64() as usize).min(OL_ENTRIES - 2);
        let t = x - T::from_f64(k as f64);
        (
            self.a[k] + t * (self.a[k + 1] - self.a[k]),
            self.b[k] + t * (self.b[k + 1] - self.b[k]),
        )
    }

    /// The table in another precision.
    pub fn cast<U: Real>(&self) -> OlTable<U> {
        let cast = |v: &[T]| v.iter().map(|x| U::from_f64(x.to_f64())).collect();
        OlTable {
            order: self.order,
            a: cast(&self.a),
            b: cast(&self.b),
            samples: self.samples,
        }
    }
}

/// Both tables of one order.
#[derive(Clone, Debug)]
pub struct ExpTables<T> {
    /// The sphere log table.
    pub spheres: SphereLogTable<T>,
    /// The OL table.
    pub ol: OlTable<T>,
}

/// Scalars with per-process cached tables (`f32`, `f64`).
pub trait HasTables: Real {
    /// The tables of `order` (`2..=8`), built on first use.
    fn tables(order: usize) -> &'static ExpTables<Self>;
}

type Cache<T> = [OnceLock<ExpTables<T>>; MAX_ORDER + 1];

fn tables_f64(order: usize) -> &'static ExpTables<f64> {
    static CACHE: Cache<f64> = [const { OnceLock::new() }; MAX_ORDER + 1];
    CACHE[order].get_or_init(|| {
        let spheres = SphereLogTable::build(order);
        let ol = OlTable::build(order, &spheres);
        ExpTables { spheres, ol }
    })
}

impl HasTables for f64 {
    fn tables(order: usize) -> &'static ExpTables<f64> {
        tables_f64(order)
    }
}

impl HasTables for f32 {
    fn tables(order: usize) -> &'static ExpTables<f32> {
        static CACHE: Cache<f32> = [const { OnceLock::new() }; MAX_ORDER + 1];
        CACHE[order].get_or_init(|| {
            let t = tables_f64(order);
            ExpTables {
                spheres: t.spheres.cast(),
                ol: t.ol.cast(),
            }
        })
    }
}
