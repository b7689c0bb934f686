//! The stiff and extreme configurations of SHEXP, shared by the test suite (which holds them
//! to stated bounds) and `prt report exp` (which prints what they measure). The receiver is at
//! the origin.

use sh_core::quadrature::SphereQuadrature;
use sh_core::sampling::SplitMix64;

/// One named configuration of sphere blockers.
pub struct StiffCase {
    /// Short name (a scene and report key).
    pub name: &'static str,
    /// What the case stresses.
    pub what: &'static str,
    /// Spheres as `[x, y, z, r]` about a receiver at the origin.
    pub spheres: Vec<[f64; 4]>,
}

/// Every stiff case, in a fixed order.
pub fn stiff_cases() -> Vec<StiffCase> {
    let mut rng = SplitMix64::new(3);
    let overlapping = (0..300)
        .map(|_| {
            [
                rng.range(-0.3, 0.3),
                rng.range(-0.3, 0.3),
                3.0 + rng.range(-0.3, 0.3),
                0.5,
            ]
        })
        .collect();
    let mut rng = SplitMix64::new(400);
    let scattered = (0..400)
        .map(|_| {
            let mut normal = || gaussian(&mut rng);
            [0.3 * normal(), 0.3 * normal(), 2.0 + 0.3 * normal(), 0.5]
        })
        .collect();
    let mut rng = SplitMix64::new(4);
    let shell = (0..200)
        .map(|_| {
            let d = rng.direction();
            [d[0] * 1.2, d[1] * 1.2, d[2] * 1.2, 0.6]
        })
        .collect();
    let wall = (0..40)
        .map(|i| [(i as f64 - 20.0) * 0.15, 0.0, 1.5, 0.4])
        .collect();
    vec![
        StiffCase {
            name: "on_surface",
            what: "point on a sphere's surface (theta_s = 90 deg)",
            spheres: vec![[0.0, 0.0, 1.0, 1.0]],
        },
        StiffCase {
            name: "inside",
            what: "point inside a sphere",
            spheres: vec![[0.0, 0.0, 0.5, 1.0]],
        },
        StiffCase {
            name: "tiny_and_distant",
            what: "tiny or distant spheres (theta_s -> 0)",
            spheres: vec![
                [0.0, 0.0, 1.0, 1e-4],
                [0.0, 1e4, 0.0, 1.0],
                [1e-3, 0.0, -1e5, 1e-2],
            ],
        },
        StiffCase {
            name: "overlapping_300",
            what: "300 nearly coincident spheres (f_0 far below zero)",
            spheres: overlapping,
        },
        StiffCase {
            name: "scattered_400",
            what: "400 spheres of radius 0.5 scattered (sigma 0.3) about (0, 0, 2)",
            spheres: scattered,
        },
        StiffCase {
            name: "hemisphere",
            what: "one sphere covering a hemisphere (theta_s = 82 deg)",
            spheres: vec![[0.0, 0.0, 101.0, 100.0]],
        },
        StiffCase {
            name: "near_total",
            what: "200 spheres all around (g ~ 0)",
            spheres: shell,
        },
        StiffCase {
            name: "beyond_ol",
            what: "a wall of 40 spheres, |f^| beyond the OL table",
            spheres: wall,
        },
        StiffCase {
            name: "coincident",
            what: "two coincident spheres",
            spheres: vec![[0.0, 0.0, 2.0, 1.0], [0.0, 0.0, 2.0, 1.0]],
        },
        StiffCase {
            name: "zero_radius",
            what: "a sphere of radius 0",
            spheres: vec![[0.0, 0.0, 2.0, 0.0]],
        },
    ]
}

/// A standard normal sample (Box-Muller).
fn gaussian(rng: &mut SplitMix64) -> f64 {
    let u = rng.uniform().max(1e-300);
    let v = rng.uniform();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// The L2 distance of two SH vectors: the L2 norm of the difference of the functions over the
/// sphere (the constant 1 has norm `sqrt(4 pi) = 3.545`).
pub fn l2_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// The smallest and largest value of the SH function `coeffs` on a 32 x 64 Gauss grid of
/// directions: how far a reconstructed visibility leaves `[0, 1]`.
pub fn value_range(order: usize, coeffs: &[f64]) -> (f64, f64) {
    let q = SphereQuadrature::gauss_product(32, 64);
    let mut y = vec![0.0; order * order];
    let (mut low, mut high) = (f64::MAX, f64::MIN);
    for d in &q.directions {
        sh_core::eval(order, *d, &mut y);
        let v: f64 = y.iter().zip(coeffs).map(|(a, b)| a * b).sum();
        low = low.min(v);
        high = high.max(v);
    }
    (low, high)
}
