//! The SH basis against values computed outside the project (DirectXMath's convention) and the Legendre recurrence.

mod common;

use common::*;
use sh_core::lanes::Isa;
use sh_core::quadrature::SphereQuadrature;
use sh_core::{eval, eval_direction, eval_recurrence, num_coeffs, MAX_ORDER};

#[test]
fn closed_forms_of_the_first_bands() {
    let d = [0.48, -0.6, 0.64];
    let mut y = [0.0; 9];
    eval(3, d, &mut y);
    let [x, yy, z] = d;
    let expected = [
        0.28209479177387814,
        -0.4886025119029199 * yy,
        0.4886025119029199 * z,
        -0.4886025119029199 * x,
        1.0925484305920792 * x * yy,
        -1.0925484305920792 * yy * z,
        0.31539156525252005 * (3.0 * z * z - 1.0),
        -1.0925484305920792 * x * z,
        0.5462742152960396 * (x * x - yy * yy),
    ];
    assert!(max_abs_diff(&y, &expected) < 1e-15, "{y:?}");
}

#[test]
fn matches_externally_computed_values() {
    let reference = reference();
    let eval_ref = &reference["eval"];
    let order = eval_ref["order"].as_u64().unwrap() as usize;
    for (dir, values) in eval_ref["dirs"]
        .as_array()
        .unwrap()
        .iter()
        .zip(eval_ref["values"].as_array().unwrap())
    {
        let d = floats(dir);
        let mut y = vec![0.0; num_coeffs(order)];
        eval(order, [d[0], d[1], d[2]], &mut y);
        assert!(max_abs_diff(&y, &floats(values)) < 1e-14, "direction {d:?}");
    }
}

#[test]
fn generated_polynomials_match_the_recurrence_at_every_order() {
    let mut rng = Rng::new(1);
    for order in 1..=MAX_ORDER {
        let n = num_coeffs(order);
        for _ in 0..200 {
            let d = rng.direction();
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
            eval(order, d, &mut a);
            eval_recurrence(order, d, &mut b);
            assert!(max_abs_diff(&a, &b) < 1e-13, "order {order}");
            // f32 agrees with f64 to single precision.
            let mut c = vec![0f32; n];
            eval(order, d.map(|v| v as f32), &mut c);
            let c: Vec<f64> = c.iter().map(|&v| v as f64).collect();
            assert!(max_abs_diff(&a, &c) < 2e-5, "order {order} f32");
        }
    }
}

#[test]
fn basis_is_orthonormal_at_every_order() {
    for order in 1..=MAX_ORDER {
        let n = num_coeffs(order);
        let q = SphereQuadrature::exact_for_degree(2 * (order - 1));
        let mut gram = vec![0.0; n * n];
        let mut y = vec![0.0; n];
        for (d, w) in q.directions.iter().zip(&q.weights) {
            eval(order, *d, &mut y);
            for i in 0..n {
                for j in 0..n {
                    gram[i * n + j] += w * y[i] * y[j];
                }
            }
        }
        for i in 0..n {
            for j in 0..n {
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!(
                    (gram[i * n + j] - expected).abs() < 1e-13,
                    "order {order} <{i},{j}> = {}",
                    gram[i * n + j]
                );
            }
        }
    }
}

#[test]
fn checked_evaluation_normalises_and_rejects_bad_directions() {
    let a = eval_direction(4, [0.0, 0.0, 5.0]).unwrap();
    let b = eval_direction(4, [0.0, 0.0, 1.0]).unwrap();
    assert_eq!(a, b);
    assert!(eval_direction(4, [0.0, 0.0, 0.0]).is_err());
    assert!(eval_direction(4, [f64::NAN, 0.0, 1.0]).is_err());
    assert!(eval_direction(9, [0.0, 0.0, 1.0]).is_err());
}

#[test]
fn batch_evaluation_matches_single() {
    let mut rng = Rng::new(2);
    let dirs: Vec<[f32; 3]> = (0..17).map(|_| rng.direction().map(|v| v as f32)).collect();
    let mut out = vec![0f32; 17 * 25];
    sh_core::eval_batch(5, &dirs, &mut out);
    for (d, row) in dirs.iter().zip(out.chunks(25)) {
        let mut single = [0f32; 25];
        eval(5, *d, &mut single);
        assert_eq!(row, single);
    }
}

#[test]
fn lanes_batch_evaluation_is_the_scalar_batch_bit_for_bit() {
    let mut rng = Rng::new(4);
    // 8 full groups of lanes and a remainder of 5.
    let dirs: Vec<[f32; 3]> = (0..69).map(|_| rng.direction().map(|v| v as f32)).collect();
    let best = Isa::detected();
    assert!(
        best != Isa::Scalar,
        "this CPU has no AVX2: the lanes batch cannot be compared"
    );
    for isa in [Isa::Scalar, best] {
        for order in 1..=MAX_ORDER {
            let n = num_coeffs(order);
            let (mut lanes, mut scalar) = (vec![0f32; dirs.len() * n], vec![0f32; dirs.len() * n]);
            sh_core::eval_batch_f32(isa, order, &dirs, &mut lanes);
            sh_core::eval_batch(order, &dirs, &mut scalar);
            assert_eq!(lanes, scalar, "{} at order {order}", isa.name());
        }
    }
}

#[test]
fn condon_shortley_toggle_flips_odd_m_and_is_an_involution() {
    let mut rng = Rng::new(3);
    let original = rng.coeffs(16);
    let mut c = original.clone();
    sh_core::toggle_condon_shortley(4, &mut c);
    // Without the phase, y_11 = +0.4886 x: the coefficient of a lobe along +x flips sign.
    assert_eq!(c[3], -original[3]);
    assert_eq!(c[1], -original[1]);
    assert_eq!(c[8], original[8]);
    assert_eq!(c[2], original[2]);
    sh_core::toggle_condon_shortley(4, &mut c);
    assert_eq!(c, original);
}
