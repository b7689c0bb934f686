//! SH log and exp by eigen-decomposition: round trips, the eigenvalue floor, zonal logs and the tables.

use sh_core::zonal::{cap_visibility, rotate_zonal_to, zonal_to_full};
use sh_exp::logexp::{exp_accurate, log, log_zonal, EIGEN_FLOOR, SQRT_4PI};
use sh_exp::tables::{HasTables, OL_ENTRIES, THETA_INTERVALS};
use sh_exp::truth::union_visibility;
use sh_exp::{exp, sphere_visibility, ExpMethod, Overlap};

fn l2(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn random(order: usize, seed: u64, scale: f64) -> Vec<f64> {
    let mut rng = sh_core::sampling::SplitMix64::new(seed);
    (0..order * order)
        .map(|_| rng.range(-scale, scale))
        .collect()
}

#[test]
fn exp_of_log_gives_back_a_visibility() {
    for order in 2..=6 {
        // A cap's visibility, rotated off-axis. Its truncation rings above 1, and log clamps
        // those eigenvalues to 1, so the round trip is close, not exact.
        let zonal = cap_visibility(order, 0.6);
        let mut g = vec![0.0; order * order];
        rotate_zonal_to(order, &zonal, [0.6, 0.0, 0.8], &mut g);
        let e = exp_accurate(order, &log(order, &g));
        assert!(l2(&e, &g) < 0.05, "order {order}: {}", l2(&e, &g));
    }
}

#[test]
fn log_of_exp_gives_back_small_functions() {
    for order in 2..=6 {
        // Mean below 0 keeps every eigenvalue of exp(f) under 1 (no clamping). The product
        // matrix of a truncated exp(f) only nearly shares f's eigenvectors, so the round trip
        // is exact to second order in f^ (here ~1e-8), not to rounding.
        let mut f = random(order, order as u64, 0.05);
        f[0] = -1.0;
        let back = log(order, &exp_accurate(order, &f));
        assert!(l2(&back, &f) < 1e-6, "order {order}: {}", l2(&back, &f));
    }
}

#[test]
fn accurate_exp_matches_the_series_and_the_dc_factor() {
    for order in 2..=6 {
        let mut f = random(order, 10 + order as u64, 0.2);
        f[0] = -1.7;
        let accurate = exp_accurate(order, &f);
        let mut ps = vec![0.0; order * order];
        exp(order, &f, ExpMethod::Ps { terms: 20 }, &mut ps);
        assert!(
            l2(&accurate, &ps) < 1e-10,
            "order {order}: {}",
            l2(&accurate, &ps)
        );
        // DC isolation: exp(c 1) = e^c 1 with c = f_0 / sqrt(4 pi), not sqrt(4/pi) anything.
        let mut constant = vec![0.0; order * order];
        constant[0] = -2.0 * SQRT_4PI;
        let e = exp_accurate(order, &constant);
        assert!((e[0] - (-2.0f64).exp() * SQRT_4PI).abs() < 1e-14);
    }
}

#[test]
fn zonal_log_equals_the_full_log() {
    for order in 2..=6 {
        let g = cap_visibility(order, 0.9);
        let full = log(order, &zonal_to_full(order, &g));
        let zonal = zonal_to_full(order, &log_zonal(order, &g));
        assert!(l2(&full, &zonal) < 1e-12, "order {order}");
    }
}

#[test]
fn total_occlusion_has_a_finite_bounded_log() {
    for order in 2..=6 {
        let f = log(order, &vec![0.0; order * order]);
        assert!(f.iter().all(|v| v.is_finite()));
        assert!(
            (f[0] - EIGEN_FLOOR.ln() / (EIGEN_FLOOR - 1.0) * -SQRT_4PI).abs() < 1e-9,
            "{f:?}"
        );
        let g = exp_accurate(order, &f);
        // e^(ln(floor) / (1 - floor)): the floor itself, to 1e-4 relative.
        assert!(
            (g[0] / SQRT_4PI - EIGEN_FLOOR).abs() < 1e-7,
            "{}",
            g[0] / SQRT_4PI
        );
    }
}

#[test]
fn tables_have_their_stated_shape_and_limits() {
    for order in 2..=6 {
        let t = <f64 as HasTables>::tables(order);
        assert_eq!(t.spheres.values.len(), (THETA_INTERVALS + 1) * order);
        assert!(
            t.spheres.values[..order].iter().all(|v| v.abs() < 1e-12),
            "theta_s = 0 blocks nothing"
        );
        assert_eq!((t.ol.a.len(), t.ol.b.len()), (OL_ENTRIES, OL_ENTRIES));
        assert_eq!((t.ol.a[0], t.ol.b[0]), (1.0, 1.0));
        assert!(
            t.ol.samples > 1000,
            "order {order}: {} fitting samples",
            t.ol.samples
        );
        assert!(t.ol.a.iter().chain(&t.ol.b).all(|v| v.is_finite()));
    }
}

/// One sphere: the accurate method is the truncated cap itself (log and exp are inverse),
/// and every fast method stays close where |f^| is small.
#[test]
fn one_sphere_matches_the_ground_truth() {
    let spheres = [[0.5, -0.3, 2.0, 0.7]];
    for order in 2..=6 {
        let truth = union_visibility(order, [0.0; 3], &spheres);
        for method in ExpMethod::ALL {
            let (_, g) = sphere_visibility(order, [0.0; 3], &spheres, Overlap::DEFAULT, method);
            let bound = if method == ExpMethod::Ol { 0.05 } else { 0.01 };
            assert!(
                l2(&g, &truth) < bound,
                "order {order} {}: {}",
                method.name(),
                l2(&g, &truth)
            );
        }
    }
}
