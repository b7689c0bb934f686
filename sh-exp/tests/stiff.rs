//! Stiff and extreme cases of SHEXP, every method at orders 2..=6, in f32 and f64.
//!
//! Each case states what it checks and why its bounds are what they are; `prt report exp`
//! prints the same cases with their measured values. Errors are L2 norms of the coefficient
//! difference (the L2 error of the visibility function over the sphere); the constant
//! visibility 1 has norm `sqrt(4 pi) = 3.54`.

use sh_core::quadrature::SphereQuadrature;
use sh_exp::truth::union_visibility;
use sh_exp::{accumulate_log, exp, ExpMethod};

pub struct Bounds {
    /// Reconstructed visibility must lie in `[low, high]` on a 32 x 64 direction grid.
    low: f64,
    high: f64,
    /// L2 error against the ground truth for accurate, PS and HYB.
    error: f64,
    /// L2 error against the ground truth for OL (which clamps beyond `|f^| = 8`).
    ol_error: f64,
}

fn check(name: &str, spheres: &[[f64; 4]], bounds: Bounds) {
    let q = SphereQuadrature::gauss_product(32, 64);
    let mut failures = Vec::new();
    // Measured extremes over every order and method: low, high, error, OL error, f32 gap.
    let mut seen = [f64::MAX, f64::MIN, 0.0, 0.0, 0.0f64];
    for order in 2..=6 {
        let n = order * order;
        let truth = union_visibility(order, [0.0; 3], spheres);
        let mut f64_log = vec![0.0; n];
        accumulate_log(order, [0.0; 3], spheres, &mut f64_log);
        let spheres32: Vec<[f32; 4]> = spheres.iter().map(|s| s.map(|v| v as f32)).collect();
        let mut f32_log = vec![0f32; n];
        accumulate_log(order, [0.0f32; 3], &spheres32, &mut f32_log);
        for method in ExpMethod::ALL {
            let what = format!("{name}, order {order}, {}", method.name());
            let mut g = vec![0.0; n];
            exp(order, &f64_log, method, &mut g);
            let mut g32 = vec![0f32; n];
            exp(order, &f32_log, method, &mut g32);
            if !g.iter().all(|v| v.is_finite()) || !g32.iter().all(|v| v.is_finite()) {
                failures.push(format!("{what}: not finite: {g:?} / {g32:?}"));
                continue;
            }
            let mut y = vec![0.0; n];
            let (mut low, mut high) = (f64::MAX, f64::MIN);
            for d in &q.directions {
                sh_core::eval(order, *d, &mut y);
                let v: f64 = y.iter().zip(&g).map(|(a, b)| a * b).sum();
                low = low.min(v);
                high = high.max(v);
            }
            if low < bounds.low || high > bounds.high {
                failures.push(format!("{what}: visibility in [{low:.3}, {high:.3}]"));
            }
            let error = g
                .iter()
                .zip(&truth)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            let limit = if method == ExpMethod::Ol {
                bounds.ol_error
            } else {
                bounds.error
            };
            if error > limit {
                failures.push(format!("{what}: error {error:.4} > {limit}"));
            }
            // f32 and f64 agree to 1e-3 relative to the size of the result.
            let scale = g.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let diff = g
                .iter()
                .zip(&g32)
                .map(|(a, b)| (a - *b as f64).abs())
                .fold(0.0, f64::max);
            if diff > 1e-3 * scale {
                failures.push(format!("{what}: f32 and f64 differ by {diff:e}"));
            }
            let slot = if method == ExpMethod::Ol { 3 } else { 2 };
            seen = [
                seen[0].min(low),
                seen[1].max(high),
                seen[2],
                seen[3],
                seen[4].max(diff / scale),
            ];
            seen[slot] = seen[slot].max(error);
        }
    }
    println!(
        "{name}: visibility in [{:.3}, {:.3}], error {:.2e} (OL {:.2e}), f32 gap {:.1e}",
        seen[0], seen[1], seen[2], seen[3], seen[4]
    );
    assert!(failures.is_empty(), "{name}:\n{}", failures.join("\n"));
}

fn seeded(seed: u64) -> sh_core::sampling::SplitMix64 {
    sh_core::sampling::SplitMix64::new(seed)
}

/// theta_s = 90 degrees: the sphere covers the upper hemisphere exactly. The truncated
/// hemisphere rings (Gibbs) by up to 25%, and PS's squarings at order 3 overshoot to 1.67;
/// OL is beyond its table (|f^| up to 12) and undershoots to -0.62 at order 3.
#[test]
fn point_on_a_sphere_surface() {
    check(
        "on surface",
        &[[0.0, 0.0, 1.0, 1.0]],
        Bounds {
            low: -0.7,
            high: 1.75,
            error: 0.8,
            ol_error: 2.5,
        },
    );
}

/// A point inside a sphere is totally occluded: the floored log gives visibility 1e-4.
#[test]
fn point_inside_a_sphere() {
    check(
        "inside",
        &[[0.0, 0.0, 0.5, 1.0]],
        Bounds {
            low: -1e-3,
            high: 1e-3,
            error: 1e-3,
            ol_error: 1e-3,
        },
    );
}

/// theta_s -> 0: visibility 1 to within the caps' solid angle (the table's linear
/// interpolation near theta_s = 0 bounds the error).
#[test]
fn tiny_and_distant_spheres() {
    let spheres = [
        [0.0, 0.0, 1.0, 1e-4],
        [0.0, 1e4, 0.0, 1.0],
        [1e-3, 0.0, -1e5, 1e-2],
    ];
    check(
        "tiny and distant",
        &spheres,
        Bounds {
            low: 0.999,
            high: 1.001,
            error: 1e-4,
            ol_error: 1e-4,
        },
    );
}

/// 300 nearly coincident spheres: SHEXP multiplies their truncated visibilities, so the
/// ringing of one sphere is raised to the 300th power; this case measures that limit of the
/// method (the union is one small cap). OL stays bounded because it clamps beyond its table.
#[test]
fn hundreds_of_overlapping_spheres() {
    let mut rng = seeded(3);
    let spheres: Vec<[f64; 4]> = (0..300)
        .map(|_| {
            [
                rng.range(-0.3, 0.3),
                rng.range(-0.3, 0.3),
                3.0 + rng.range(-0.3, 0.3),
                0.5,
            ]
        })
        .collect();
    check(
        "300 overlapping",
        &spheres,
        Bounds {
            low: -15.0,
            high: 45.0,
            error: 60.0,
            ol_error: 6.0,
        },
    );
}

/// A sphere of radius 100 at distance 101: theta_s = 82 degrees. OL, clamped beyond its
/// table, undershoots to -0.8 at order 3.
#[test]
fn one_sphere_covering_a_hemisphere() {
    check(
        "hemisphere",
        &[[0.0, 0.0, 101.0, 100.0]],
        Bounds {
            low: -1.0,
            high: 1.5,
            error: 0.8,
            ol_error: 2.5,
        },
    );
}

/// 200 spheres around the point cover every direction: g ~ 0, f_0 ~ -120 at order 6.
#[test]
fn near_total_occlusion() {
    let mut rng = seeded(4);
    let spheres: Vec<[f64; 4]> = (0..200)
        .map(|_| {
            let d = rng.direction();
            [d[0] * 1.2, d[1] * 1.2, d[2] * 1.2, 0.6]
        })
        .collect();
    check(
        "near total",
        &spheres,
        Bounds {
            low: -1e-3,
            high: 1e-3,
            error: 1e-3,
            ol_error: 1e-3,
        },
    );
}

/// A wall of 40 spheres overhead with `|f^|` well beyond the OL table at high orders:
/// HYB's scaling must keep it as accurate as the accurate method.
#[test]
fn f_hat_beyond_the_ol_table() {
    let spheres: Vec<[f64; 4]> = (0..40)
        .map(|i| [(i as f64 - 20.0) * 0.15, 0.0, 1.5, 0.4])
        .collect();
    check(
        "beyond OL",
        &spheres,
        Bounds {
            low: -0.5,
            high: 1.8,
            error: 1.2,
            ol_error: 1.2,
        },
    );
    // HYB against the accurate method: close, where OL is not.
    for order in [4, 6] {
        let n = order * order;
        let mut log = vec![0.0; n];
        accumulate_log(order, [0.0; 3], &spheres, &mut log);
        let (mut accurate, mut hyb) = (vec![0.0; n], vec![0.0; n]);
        exp(order, &log, ExpMethod::Accurate, &mut accurate);
        exp(order, &log, ExpMethod::HYB, &mut hyb);
        let diff = accurate
            .iter()
            .zip(&hyb)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        assert!(
            diff < 0.1,
            "order {order}: HYB differs from accurate by {diff}"
        );
    }
}

/// Two identical spheres: the union is one sphere but SHEXP computes g * g, so the error is
/// the truncated self-product's (g^2 != g); bounded by that.
#[test]
fn coincident_spheres() {
    let spheres = [[0.0, 0.0, 2.0, 1.0], [0.0, 0.0, 2.0, 1.0]];
    check(
        "coincident",
        &spheres,
        Bounds {
            low: -0.9,
            high: 1.3,
            error: 0.5,
            ol_error: 0.6,
        },
    );
}

/// Radius 0 blocks nothing: exactly the constant 1.
#[test]
fn zero_radius() {
    check(
        "zero radius",
        &[[0.0, 0.0, 2.0, 0.0]],
        Bounds {
            low: 1.0 - 1e-6,
            high: 1.0 + 1e-6,
            error: 1e-6,
            ol_error: 1e-6,
        },
    );
}
