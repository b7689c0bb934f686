//! SH products: generated straight-line code against the sparse Gaunt loop and quadrature.

mod common;

use common::*;
use sh_core::gaunt::{real_gaunt, unique_entries, wigner_3j};
use sh_core::quadrature::SphereQuadrature;
use sh_core::{eval, num_coeffs, product, product_matrix, product_sparse, square, MAX_ORDER};

#[test]
fn wigner_3j_known_values() {
    // (1 1 0; 0 0 0) = -1/sqrt(3); (1 1 2; 1 -1 0) = 1/sqrt(30); (2 2 2; 0 0 0) = -sqrt(2/35).
    assert!((wigner_3j(1, 1, 0, 0, 0, 0) + 1.0 / 3f64.sqrt()).abs() < 1e-15);
    assert!((wigner_3j(1, 1, 2, 1, -1, 0) - 1.0 / 30f64.sqrt()).abs() < 1e-15);
    assert!((wigner_3j(2, 2, 2, 0, 0, 0) + (2.0 / 35f64).sqrt()).abs() < 1e-15);
    assert_eq!(wigner_3j(1, 1, 3, 0, 0, 0), 0.0);
}

#[test]
fn gaunt_tensor_matches_quadrature_to_1e_12() {
    let n = num_coeffs(MAX_ORDER);
    // Degree 3*(8-1) = 21 polynomials: exact for this rule.
    let q = SphereQuadrature::exact_for_degree(21);
    let basis: Vec<Vec<f64>> = q
        .directions
        .iter()
        .map(|d| {
            let mut y = vec![0.0; n];
            eval(MAX_ORDER, *d, &mut y);
            y
        })
        .collect();
    let mut worst = 0.0f64;
    for i in 0..n {
        for j in i..n {
            for k in j..n {
                let quad: f64 = basis
                    .iter()
                    .zip(&q.weights)
                    .map(|(y, w)| w * y[i] * y[j] * y[k])
                    .sum();
                worst = worst.max((quad - real_gaunt(i, j, k)).abs());
            }
        }
    }
    assert!(worst < 1e-12, "worst Gaunt error {worst:e}");
}

#[test]
fn unique_nonzero_counts() {
    let counts: Vec<usize> = (3..=7).map(|n| unique_entries(n).len()).collect();
    assert_eq!(counts, vec![25, 77, 238, 549, 1196]);
}

#[test]
fn product_is_projection_of_pointwise_product() {
    let mut rng = Rng::new(20);
    for order in 1..=MAX_ORDER {
        let n = num_coeffs(order);
        let (a, b) = (rng.coeffs(n), rng.coeffs(n));
        let q = SphereQuadrature::exact_for_degree(3 * (order - 1));
        let expected = q.project(order, |d| evaluate(order, &a, d) * evaluate(order, &b, d));
        let mut out = vec![0.0; n];
        product(order, &a, &b, &mut out);
        assert!(max_abs_diff(&out, &expected) < 1e-12, "order {order}");
    }
}

#[test]
fn generated_products_and_squares_match_the_sparse_tensor() {
    let mut rng = Rng::new(21);
    for order in 1..=MAX_ORDER {
        let n = num_coeffs(order);
        for _ in 0..20 {
            let (a, b) = (rng.coeffs(n), rng.coeffs(n));
            let (mut fast, mut sparse) = (vec![0.0; n], vec![0.0; n]);
            product(order, &a, &b, &mut fast);
            product_sparse(order, &a, &b, &mut sparse);
            assert!(
                max_abs_diff(&fast, &sparse) < 1e-13,
                "product order {order}"
            );
            square(order, &a, &mut fast);
            product_sparse(order, &a, &a, &mut sparse);
            assert!(max_abs_diff(&fast, &sparse) < 1e-13, "square order {order}");
            // f32 instantiation agrees to single precision.
            let a32: Vec<f32> = a.iter().map(|&v| v as f32).collect();
            let b32: Vec<f32> = b.iter().map(|&v| v as f32).collect();
            let mut out32 = vec![0f32; n];
            product(order, &a32, &b32, &mut out32);
            product_sparse(order, &a, &b, &mut sparse);
            let out32: Vec<f64> = out32.iter().map(|&v| v as f64).collect();
            assert!(max_abs_diff(&out32, &sparse) < 1e-4, "f32 order {order}");
        }
    }
}

#[test]
fn product_matrix_applies_the_product_and_is_symmetric() {
    let mut rng = Rng::new(22);
    for order in 1..=MAX_ORDER {
        let n = num_coeffs(order);
        let (f, g) = (rng.coeffs(n), rng.coeffs(n));
        let m = product_matrix(order, &f);
        let mg: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| m[i * n + j] * g[j]).sum())
            .collect();
        let mut fg = vec![0.0; n];
        product(order, &f, &g, &mut fg);
        assert!(max_abs_diff(&mg, &fg) < 1e-13);
        for i in 0..n {
            for j in 0..n {
                assert_eq!(m[i * n + j], m[j * n + i]);
            }
        }
    }
}

#[test]
fn constant_one_is_the_identity_and_product_commutes() {
    let mut rng = Rng::new(23);
    for order in 1..=MAX_ORDER {
        let n = num_coeffs(order);
        let mut one = vec![0.0; n];
        one[0] = (4.0 * std::f64::consts::PI).sqrt();
        let (f, g) = (rng.coeffs(n), rng.coeffs(n));
        let mut out = vec![0.0; n];
        product(order, &one, &f, &mut out);
        assert!(max_abs_diff(&out, &f) < 1e-14);
        let mut gf = vec![0.0; n];
        product(order, &f, &g, &mut out);
        product(order, &g, &f, &mut gf);
        assert!(max_abs_diff(&out, &gf) < 1e-14);
    }
}

#[test]
fn matches_externally_computed_product() {
    let reference = reference();
    let p = &reference["product"];
    let order = p["order"].as_u64().unwrap() as usize;
    let mut out = vec![0.0; num_coeffs(order)];
    product(order, &floats(&p["a"]), &floats(&p["b"]), &mut out);
    assert!(max_abs_diff(&out, &floats(&p["result"])) < 1e-14, "{out:?}");
}

#[test]
fn the_single_call_f32_product_is_the_product_to_f32_rounding_on_every_set() {
    let mut rng = Rng::new(23);
    for isa in sh_core::lanes::Isa::ALL
        .into_iter()
        .filter(|isa| isa.available())
    {
        for order in 1..=MAX_ORDER {
            let n = num_coeffs(order);
            let (mut worst, mut worst_generated) = (0.0f64, 0.0f64);
            for _ in 0..50 {
                let (a, b) = (rng.coeffs(n), rng.coeffs(n));
                let mut want = vec![0.0; n];
                product_sparse(order, &a, &b, &mut want);
                let (a32, b32): (Vec<f32>, Vec<f32>) = (
                    a.iter().map(|&v| v as f32).collect(),
                    b.iter().map(|&v| v as f32).collect(),
                );
                let mut got = vec![f32::NAN; n];
                sh_core::single::product_f32_on(isa, order, &a32, &b32, &mut got);
                let got: Vec<f64> = got.iter().map(|&v| v as f64).collect();
                worst = worst.max(max_abs_diff(&got, &want));
                let mut generated = vec![0f32; n];
                product(order, &a32, &b32, &mut generated);
                if order < sh_core::single::QUADRATURE_FROM_ORDER {
                    // The generated code itself, also where it is compiled for AVX2.
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    let mut again = vec![f32::NAN; n];
                    sh_core::single::product_f32_on(isa, order, &a32, &b32, &mut again);
                    assert_eq!(
                        bits(&again),
                        bits(&generated),
                        "{} order {order}",
                        isa.name()
                    );
                }
                let generated: Vec<f64> = generated.iter().map(|&v| v as f64).collect();
                worst_generated = worst_generated.max(max_abs_diff(&generated, &want));
            }
            eprintln!(
                "{} order {order}: {worst:e} (generated {worst_generated:e})",
                isa.name()
            );
            assert!(worst < 4e-6, "{} order {order}: {worst:e}", isa.name());
        }
    }
}
