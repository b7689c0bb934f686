//! Zonal harmonics: rotation to an axis, cap visibility and the clamped cosine against closed forms.

mod common;

use common::*;
use sh_core::quadrature::SphereQuadrature;
use sh_core::window::Window;
use sh_core::zonal::{
    cap_indicator, cap_visibility, clamped_cosine, convolve, rotate_zonal_to, zonal_to_full,
};
use sh_core::{num_coeffs, Rotation, MAX_ORDER};
use std::f64::consts::PI;

/// A quadrature fine enough for indicator functions with a curved edge (error ~1e-7).
fn fine() -> SphereQuadrature {
    SphereQuadrature::gauss_product(2000, 16)
}

#[test]
fn cap_closed_form_matches_quadrature_and_reference() {
    // Gauss-Legendre mapped onto z in [cos(half), 1] integrates the zonal basis over the cap
    // exactly (the integrand is a polynomial in z once phi is integrated out).
    let (nodes, weights) = sh_core::quadrature::gauss_legendre(16);
    for half in [0.1, 0.5, 1.0, PI / 2.0, 2.5] {
        let closed = cap_indicator(MAX_ORDER, half);
        let c = half.cos();
        let mut quad = vec![0.0; MAX_ORDER];
        for (t, w) in nodes.iter().zip(&weights) {
            let z = c + (1.0 - c) * (t + 1.0) / 2.0;
            let mut y = vec![0.0; num_coeffs(MAX_ORDER)];
            sh_core::eval(MAX_ORDER, [(1.0 - z * z).sqrt(), 0.0, z], &mut y);
            for (l, q) in quad.iter_mut().enumerate() {
                *q += 2.0 * PI * w * (1.0 - c) / 2.0 * y[l * (l + 1)];
            }
        }
        assert!(max_abs_diff(&closed, &quad) < 1e-13, "half-angle {half}");
    }
    let reference = reference();
    let cap = &reference["cap"];
    let order = cap["order"].as_u64().unwrap() as usize;
    let ours = zonal_to_full(
        order,
        &cap_indicator(order, cap["half_angle"].as_f64().unwrap()),
    );
    assert!(max_abs_diff(&ours, &floats(&cap["coeffs"])) < 1e-14);
}

#[test]
fn visibility_is_one_minus_cap() {
    let v = cap_visibility(4, 0.0);
    assert!((v[0] - (4.0 * PI).sqrt()).abs() < 1e-15 && v[1..].iter().all(|x| x.abs() < 1e-15));
    let full = cap_visibility(4, PI);
    assert!(full.iter().all(|x| x.abs() < 1e-14), "{full:?}");
}

#[test]
fn clamped_cosine_matches_quadrature() {
    // max(0, z) has a kink on the equator; the Gauss rule resolves it to ~1e-7.
    let q = fine();
    let quad = q.project(MAX_ORDER, |d| d[2].max(0.0));
    let closed = zonal_to_full(MAX_ORDER, &clamped_cosine(MAX_ORDER));
    assert!(max_abs_diff(&closed, &quad) < 1e-6, "{closed:?}\n{quad:?}");
    // Known values: sqrt(pi)/2, sqrt(pi/3), sqrt(5 pi)/8.
    let z = clamped_cosine(3);
    assert!((z[0] - PI.sqrt() / 2.0).abs() < 1e-15);
    assert!((z[1] - (PI / 3.0).sqrt()).abs() < 1e-15);
    assert!((z[2] - (5.0 * PI).sqrt() / 8.0).abs() < 1e-15);
}

#[test]
fn rotating_a_zonal_function_matches_the_general_rotation() {
    let mut rng = Rng::new(30);
    for order in 1..=MAX_ORDER {
        let zonal = rng.coeffs(order);
        let m = rng.rotation();
        let axis = mat_vec(&m, [0.0, 0.0, 1.0]);
        let mut fast = vec![0.0; num_coeffs(order)];
        rotate_zonal_to(order, &zonal, axis, &mut fast);
        let mut general = vec![0.0; num_coeffs(order)];
        Rotation::from_matrix(order, m)
            .unwrap()
            .apply(&zonal_to_full(order, &zonal), &mut general);
        assert!(max_abs_diff(&fast, &general) < 1e-12, "order {order}");
    }
}

#[test]
fn convolution_with_the_cosine_lobe_gives_irradiance() {
    // Irradiance at normal n of radiance f is integral f(w) max(0, n.w) dw. Check at random
    // normals against quadrature for a random band-limited f.
    let mut rng = Rng::new(31);
    let order = 5;
    let f = rng.coeffs(num_coeffs(order));
    let mut irradiance = vec![0.0; num_coeffs(order)];
    convolve(order, &clamped_cosine(order), &f, &mut irradiance);
    let q = SphereQuadrature::gauss_product(1000, 64);
    for _ in 0..5 {
        let n = rng.direction();
        let quad = q.integrate(|w| {
            evaluate(order, &f, w) * (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]).max(0.0)
        });
        // Bands >= order of the cosine lobe are dropped by the projection of f, so the
        // convolution is exact for band-limited f.
        assert!(
            (evaluate(order, &irradiance, n) - quad).abs() < 1e-4,
            "{} vs {quad}",
            evaluate(order, &irradiance, n)
        );
    }
}

#[test]
fn windows() {
    let h = 4.0;
    assert_eq!(
        Window::Hanning.band_factors(5, h),
        vec![
            1.0,
            0.5 * (1.0 + (PI / 4.0).cos()),
            0.5,
            0.5 * (1.0 + (3.0 * PI / 4.0).cos()),
            0.0
        ]
    );
    let lanczos = Window::Lanczos.band_factors(3, h);
    assert_eq!(lanczos[0], 1.0);
    assert!((lanczos[2] - 2.0 / PI).abs() < 1e-15);
    let cosine = Window::Cosine.band_factors(4, h);
    assert!((cosine[2] - (PI / 4.0).cos()).abs() < 1e-15);
    let mut c = vec![1.0f32; 9];
    Window::Cosine.apply(3, 3.0, &mut c);
    assert_eq!(c[0], 1.0);
    assert!((c[8] - (PI / 3.0).cos() as f32).abs() < 1e-7);
    assert!("lanczos".parse::<Window>().is_ok() && "box".parse::<Window>().is_err());
}

#[test]
fn zonal_to_full_constants_match_their_formula() {
    for (l, v) in sh_core::zonal::ZONAL_TO_FULL.iter().enumerate() {
        assert!((v - (4.0 * PI / (2 * l + 1) as f64).sqrt()).abs() < 1e-15);
    }
}
