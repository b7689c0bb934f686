//! Ringing windows: per-band factors that damp high bands before reconstruction.

use std::f64::consts::PI;

/// A windowing function over bands with width `h` (bands `l >= h` are zeroed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Window {
    /// `(1 + cos(pi l / h)) / 2`.
    Hanning,
    /// `sinc(pi l / h)`.
    Lanczos,
    /// `cos(pi l / (2h))`, the window used with SH exponentiation (Ren et al. 2006).
    Cosine,
}

impl Window {
    /// Factor for band `l` with width `h > 0`.
    pub fn factor(self, l: usize, h: f64) -> f64 {
        let x = l as f64 / h;
        if x >= 1.0 {
            return 0.0;
        }
        match self {
            Window::Hanning => 0.5 * (1.0 + (PI * x).cos()),
            Window::Lanczos => {
                if l == 0 {
                    1.0
                } else {
                    (PI * x).sin() / (PI * x)
                }
            }
            Window::Cosine => (0.5 * PI * x).cos(),
        }
    }

    /// The name [`std::str::FromStr`] takes (`hanning`, `lanczos`, `cosine`).
    pub fn name(self) -> &'static str {
        match self {
            Window::Hanning => "hanning",
            Window::Lanczos => "lanczos",
            Window::Cosine => "cosine",
        }
    }

    /// Factors for bands `0..order`.
    pub fn band_factors(self, order: usize, h: f64) -> Vec<f64> {
        (0..order).map(|l| self.factor(l, h)).collect()
    }

    /// Scales each band of `coeffs` (of order `order`) in place.
    pub fn apply<T: crate::Real>(self, order: usize, h: f64, coeffs: &mut [T]) {
        for l in 0..order {
            let f = T::from_f64(self.factor(l, h));
            for c in &mut coeffs[l * l..(l + 1) * (l + 1)] {
                *c *= f;
            }
        }
    }
}

impl std::str::FromStr for Window {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "hanning" => Ok(Window::Hanning),
            "lanczos" => Ok(Window::Lanczos),
            "cosine" => Ok(Window::Cosine),
            other => Err(format!(
                "unknown window '{other}' (hanning, lanczos, cosine)"
            )),
        }
    }
}
