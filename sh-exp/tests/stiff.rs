//! Stiff and extreme cases of SHEXP, every method at orders 2..=6, in f32 and f64.
//!
//! Each case states what it checks and why its bounds are what they are; `prt report exp`
//! prints the same cases with their measured values. Errors are L2 norms of the coefficient
//! difference (the L2 error of the visibility function over the sphere); the constant
//! visibility 1 has norm `sqrt(4 pi) = 3.54`.

use sh_exp::stiff::{l2_distance, value_range};
use sh_exp::truth::union_visibility;
use sh_exp::{accumulate_log, exp, ExpMethod, Overlap, SQRT_4PI};

/// Every case, every method, order and precision: the visibility's mean (DC over
/// `sqrt(4 pi)`) within `[-0.05, 1.05]`, as a visibility must be up to ringing.
const DC_RANGE: [f64; 2] = [-0.05, 1.05];

/// What a stiff case's reconstructed visibility must satisfy.
pub struct Bounds {
    /// Reconstructed visibility must lie in `[low, high]` on a 32 x 64 direction grid.
    low: f64,
    high: f64,
    /// L2 error against the ground truth for accurate, PS and HYB.
    error: f64,
    /// L2 error against the ground truth for OL (which clamps beyond `|f^| = 8`).
    ol_error: f64,
}

fn check(name: &str, spheres: &[[f64; 4]], overlap: Overlap, bounds: Bounds) {
    let mut failures = Vec::new();
    // Measured extremes over every order and method: low, high, error, OL error, f32 gap,
    // lowest and highest mean.
    let mut seen = [f64::MAX, f64::MIN, 0.0, 0.0, 0.0f64, f64::MAX, f64::MIN];
    for order in 2..=6 {
        let n = order * order;
        let truth = union_visibility(order, [0.0; 3], spheres);
        let mut f64_log = vec![0.0; n];
        accumulate_log(order, [0.0; 3], spheres, overlap, &mut f64_log);
        let spheres32: Vec<[f32; 4]> = spheres.iter().map(|s| s.map(|v| v as f32)).collect();
        let mut f32_log = vec![0f32; n];
        accumulate_log(order, [0.0f32; 3], &spheres32, overlap, &mut f32_log);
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
            for (precision, dc) in [("f64", g[0]), ("f32", g32[0] as f64)] {
                let mean = dc / SQRT_4PI;
                if !(DC_RANGE[0]..=DC_RANGE[1]).contains(&mean) {
                    failures.push(format!("{what} ({precision}): mean visibility {mean:.3}"));
                }
                seen[5] = seen[5].min(mean);
                seen[6] = seen[6].max(mean);
            }
            let (low, high) = value_range(order, &g);
            if low < bounds.low || high > bounds.high {
                failures.push(format!("{what}: visibility in [{low:.3}, {high:.3}]"));
            }
            let error = l2_distance(&g, &truth);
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
            seen[0] = seen[0].min(low);
            seen[1] = seen[1].max(high);
            seen[4] = seen[4].max(diff / scale);
            seen[slot] = seen[slot].max(error);
        }
    }
    println!(
        "{name}: visibility in [{:.3}, {:.3}], mean in [{:.3}, {:.3}], error {:.2e} (OL {:.2e}), f32 gap {:.1e}",
        seen[0], seen[1], seen[5], seen[6], seen[2], seen[3], seen[4]
    );
    assert!(failures.is_empty(), "{name}:\n{}", failures.join("\n"));
}

fn case(name: &str, bounds: Bounds) {
    let case = sh_exp::stiff::stiff_cases()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap();
    check(case.what, &case.spheres, Overlap::DEFAULT, bounds);
}

fn bounds(low: f64, high: f64, error: f64, ol_error: f64) -> Bounds {
    Bounds {
        low,
        high,
        error,
        ol_error,
    }
}

/// theta_s = 90 degrees: the sphere covers the upper hemisphere exactly. The truncated
/// hemisphere rings (Gibbs) by up to 25%, and PS's squarings at order 3 overshoot to 1.67;
/// OL is beyond its table (|f^| up to 12) and undershoots to -0.62 at order 3.
#[test]
fn point_on_a_sphere_surface() {
    case("on_surface", bounds(-0.7, 1.75, 0.8, 2.5));
}

/// A point inside a sphere is totally occluded: the floored log gives visibility 1e-4.
#[test]
fn point_inside_a_sphere() {
    case("inside", bounds(-1e-3, 1e-3, 1e-3, 1e-3));
}

/// theta_s -> 0: visibility 1 to within the caps' solid angle (the table's linear
/// interpolation near theta_s = 0 bounds the error).
#[test]
fn tiny_and_distant_spheres() {
    case("tiny_and_distant", bounds(0.999, 1.001, 1e-4, 1e-4));
}

/// 300 nearly coincident spheres: summing their logs raises the ringing of one sphere to the
/// 300th power (visibility DC up to 25 at order 6, see the next test). The overlap list keeps
/// the union's few bounding caps instead: measured error at most 0.08, visibility in
/// [0.23, 1.09].
#[test]
fn hundreds_of_overlapping_spheres() {
    case("overlapping_300", bounds(0.0, 1.2, 0.15, 0.15));
}

/// The 400 scattered spheres of issue 16 (Ren et al.'s sum of logs gives a visibility DC of
/// 121 with HYB at order 4). Merged, the error is at most 1.24 (order 2; 0.37 at order 4) and
/// the mean stays in [0.45, 0.99] (the truth: 0.87).
#[test]
fn hundreds_of_scattered_spheres() {
    case("scattered_400", bounds(-1.2, 1.9, 1.4, 1.8));
}

/// Why the overlap list exists: with every log summed (`Overlap::Sum`), the crowds above
/// leave the range a visibility can have, at orders 2 to 6, for HYB.
#[test]
fn summed_logs_blow_up_on_crowds() {
    for name in ["overlapping_300", "scattered_400"] {
        let spheres = sh_exp::stiff::stiff_cases()
            .into_iter()
            .find(|c| c.name == name)
            .unwrap()
            .spheres;
        for order in 2..=6 {
            let n = order * order;
            let (mut log, mut g) = (vec![0.0; n], vec![0.0; n]);
            accumulate_log(order, [0.0; 3], &spheres, Overlap::Sum, &mut log);
            exp(order, &log, ExpMethod::HYB, &mut g);
            let mean = g[0] / SQRT_4PI;
            assert!(mean > 1.5, "{name}, order {order}: summed mean {mean}");
        }
    }
}

/// A sphere of radius 100 at distance 101: theta_s = 82 degrees. OL, clamped beyond its
/// table, undershoots to -0.9.
#[test]
fn one_sphere_covering_a_hemisphere() {
    case("hemisphere", bounds(-1.0, 1.5, 0.8, 2.5));
}

/// 200 spheres around the point cover every direction: g ~ 0, f_0 ~ -120 at order 6.
#[test]
fn near_total_occlusion() {
    case("near_total", bounds(-1e-3, 1e-3, 1e-3, 1e-3));
}

/// A wall of 40 spheres overhead, `|f^|` beyond what OL fits well: HYB's scaling keeps it
/// close to the accurate method where OL is not.
#[test]
fn f_hat_beyond_the_ol_table() {
    case("beyond_ol", bounds(-0.5, 1.8, 1.2, 1.2));
    let spheres = sh_exp::stiff::stiff_cases()
        .into_iter()
        .find(|c| c.name == "beyond_ol")
        .unwrap()
        .spheres;
    for order in [4, 6] {
        let n = order * order;
        let mut log = vec![0.0; n];
        accumulate_log(order, [0.0; 3], &spheres, Overlap::DEFAULT, &mut log);
        let (mut accurate, mut hyb, mut ol) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        exp(order, &log, ExpMethod::Accurate, &mut accurate);
        exp(order, &log, ExpMethod::HYB, &mut hyb);
        exp(order, &log, ExpMethod::Ol, &mut ol);
        let (hyb_gap, ol_gap) = (l2_distance(&accurate, &hyb), l2_distance(&accurate, &ol));
        assert!(
            hyb_gap < 0.1 && hyb_gap < ol_gap,
            "order {order}: HYB {hyb_gap}, OL {ol_gap}"
        );
    }
}

/// Two identical spheres: the union is one sphere, and the overlap list keeps one (summed,
/// SHEXP would compute the truncated `g * g != g`). What is left is one sphere's error:
/// measured 4.6e-3 (OL 0.12).
#[test]
fn coincident_spheres() {
    case("coincident", bounds(-0.6, 1.2, 0.01, 0.2));
}

/// Radius 0 blocks nothing: exactly the constant 1.
#[test]
fn zero_radius() {
    case("zero_radius", bounds(1.0 - 1e-6, 1.0 + 1e-6, 1e-6, 1e-6));
}
