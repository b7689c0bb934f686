//! SH rotation: generated band matrices against the looped recurrence, against evaluation at rotated directions, and non-rotations refused.

mod common;

use common::*;
use sh_core::{num_coeffs, rotate_z, Rotation, MAX_ORDER};

fn rotate(order: usize, m: [[f64; 3]; 3], f: &[f64]) -> Vec<f64> {
    let r = Rotation::from_matrix(order, m).unwrap();
    let mut out = vec![0.0; num_coeffs(order)];
    r.apply(f, &mut out);
    out
}

#[test]
fn rotated_function_evaluated_at_r_w_equals_original_at_w() {
    let mut rng = Rng::new(10);
    for order in 1..=MAX_ORDER {
        for _ in 0..10 {
            let m = rng.rotation();
            let f = rng.coeffs(num_coeffs(order));
            let g = rotate(order, m, &f);
            for _ in 0..10 {
                let w = rng.direction();
                let lhs = evaluate(order, &g, mat_vec(&m, w));
                let rhs = evaluate(order, &f, w);
                assert!((lhs - rhs).abs() < 1e-11, "order {order}: {lhs} vs {rhs}");
            }
        }
    }
}

#[test]
fn composition_and_inverse() {
    let mut rng = Rng::new(11);
    for order in 1..=MAX_ORDER {
        let (a, b) = (rng.rotation(), rng.rotation());
        let f = rng.coeffs(num_coeffs(order));
        let two_steps = rotate(order, a, &rotate(order, b, &f));
        let composed = rotate(order, mat_mul(&a, &b), &f);
        assert!(max_abs_diff(&two_steps, &composed) < 1e-11, "order {order}");
        let back = rotate(order, transpose(&a), &rotate(order, a, &f));
        assert!(max_abs_diff(&back, &f) < 1e-11, "order {order}");
    }
}

#[test]
fn band_blocks_are_orthogonal() {
    let mut rng = Rng::new(12);
    let r = Rotation::from_matrix(8, rng.rotation()).unwrap();
    for l in 0..8 {
        let size = 2 * l + 1;
        let b = r.band(l);
        for i in 0..size {
            for j in 0..size {
                let dot: f64 = (0..size).map(|k| b[k * size + i] * b[k * size + j]).sum();
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((dot - expected).abs() < 1e-12, "band {l}");
            }
        }
    }
}

#[test]
fn matches_externally_computed_rotation() {
    let reference = reference();
    let r = &reference["rotate"];
    let order = r["order"].as_u64().unwrap() as usize;
    let rows: Vec<Vec<f64>> = r["matrix"].as_array().unwrap().iter().map(floats).collect();
    let m = [0, 1, 2].map(|i| [rows[i][0], rows[i][1], rows[i][2]]);
    let out = rotate(order, m, &floats(&r["coeffs"]));
    assert!(max_abs_diff(&out, &floats(&r["result"])) < 1e-14, "{out:?}");
}

#[test]
fn z_rotation_matches_general_rotation() {
    let mut rng = Rng::new(13);
    for order in 1..=MAX_ORDER {
        let angle = rng.range(-3.0, 3.0);
        let (c, s) = (angle.cos(), angle.sin());
        let m = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let f = rng.coeffs(num_coeffs(order));
        let mut fast = vec![0.0; num_coeffs(order)];
        rotate_z(order, angle, &f, &mut fast);
        assert!(
            max_abs_diff(&fast, &rotate(order, m, &f)) < 1e-12,
            "order {order}"
        );
    }
}

#[test]
fn quaternion_matches_matrix_and_f32_matches_f64() {
    let mut rng = Rng::new(14);
    for order in 1..=MAX_ORDER {
        let q = rng.quaternion();
        let f = rng.coeffs(num_coeffs(order));
        let from_q = Rotation::from_quaternion(order, q).unwrap();
        let mut a = vec![0.0; num_coeffs(order)];
        from_q.apply(&f, &mut a);
        assert!(max_abs_diff(&a, &rotate(order, quaternion_matrix(q), &f)) < 1e-12);
        let single = Rotation::<f32>::from_quaternion(order, q.map(|v| v as f32)).unwrap();
        let f32s: Vec<f32> = f.iter().map(|&v| v as f32).collect();
        let mut b = vec![0f32; num_coeffs(order)];
        single.apply(&f32s, &mut b);
        let b: Vec<f64> = b.iter().map(|&v| v as f64).collect();
        assert!(max_abs_diff(&a, &b) < 1e-4, "order {order}");
    }
}

#[test]
fn rejects_matrices_that_are_not_rotations() {
    let scale = [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mirror = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let nan = [[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for m in [scale, mirror, nan] {
        assert!(Rotation::from_matrix(4, m).is_err());
    }
    assert!(Rotation::from_quaternion(4, [0.0, 0.0, 0.0, 0.0]).is_err());
    assert!(Rotation::from_matrix(9, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).is_err());
}

#[test]
fn generated_band_matrices_match_the_recurrence() {
    let mut rng = Rng::new(15);
    for order in 1..=MAX_ORDER {
        let m = rng.rotation();
        let generated = Rotation::from_matrix_unchecked(order, m);
        let looped = Rotation::from_matrix_recurrence(order, m);
        assert!(
            max_abs_diff(generated.packed_blocks(), looped.packed_blocks()) < 1e-13,
            "order {order}"
        );
    }
}

/// Rotations about `z` by `angle`, then the pole-flipping half turn about `x` times one.
fn singular_poses() -> Vec<[[f64; 3]; 3]> {
    let z = |a: f64| {
        [
            [a.cos(), -a.sin(), 0.0],
            [a.sin(), a.cos(), 0.0],
            [0.0, 0.0, 1.0],
        ]
    };
    let flip = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
    let tilt = |b: f64| {
        [
            [b.cos(), 0.0, b.sin()],
            [0.0, 1.0, 0.0],
            [-b.sin(), 0.0, b.cos()],
        ]
    };
    let mut out = Vec::new();
    for a in [0.0, 0.3, -2.0, 3.1] {
        out.push(z(a));
        out.push(mat_mul(&z(a), &flip));
        // Within the threshold of the pole and just outside it.
        for b in [1e-7, 1e-5, 2e-4, std::f64::consts::PI - 1e-6] {
            out.push(mat_mul(&z(a), &mat_mul(&tilt(b), &z(0.7))));
        }
    }
    out
}

#[test]
fn one_shot_rotation_is_the_band_matrices_applied() {
    let mut rng = Rng::new(14);
    let mut poses: Vec<[[f64; 3]; 3]> = (0..40).map(|_| rng.rotation()).collect();
    poses.extend(singular_poses());
    for order in 1..=MAX_ORDER {
        let n = num_coeffs(order);
        for m in &poses {
            let f = rng.coeffs(n);
            let want = rotate(order, *m, &f);
            let mut got = vec![0.0; n];
            sh_core::rotate_once(order, *m, &f, &mut got);
            let err = max_abs_diff(&got, &want);
            assert!(err < 1e-9, "f64, order {order}: {err:e} for {m:?}");
            // f32, the runtime precision.
            let m32 = m.map(|row| row.map(|v| v as f32));
            let f32s: Vec<f32> = f.iter().map(|&v| v as f32).collect();
            let mut got32 = vec![0.0f32; n];
            sh_core::rotate_once(order, m32, &f32s, &mut got32);
            let got32: Vec<f64> = got32.iter().map(|&v| v as f64).collect();
            let err = max_abs_diff(&got32, &want);
            assert!(err < 2e-5, "f32, order {order}: {err:e} for {m:?}");
        }
    }
}

#[test]
fn batched_one_shot_rotation_is_the_one_shot_rotation_bit_for_bit() {
    let mut rng = Rng::new(15);
    // 43 rotations: five groups of 8 and a tail of 3, the singular poses among them.
    let mut poses: Vec<[[f32; 3]; 3]> = singular_poses()
        .into_iter()
        .chain((0..43).map(|_| rng.rotation()))
        .take(43)
        .map(|m| m.map(|row| row.map(|v| v as f32)))
        .collect();
    poses.rotate_left(5);
    for isa in sh_core::lanes::Isa::ALL
        .into_iter()
        .filter(|isa| isa.available())
    {
        for order in 1..=MAX_ORDER {
            let n = num_coeffs(order);
            let f: Vec<f32> = rng
                .coeffs(n * poses.len())
                .iter()
                .map(|&v| v as f32)
                .collect();
            let mut got = vec![f32::NAN; f.len()];
            sh_core::rotate_once_batch_f32(isa, order, &poses, &f, &mut got);
            for (i, m) in poses.iter().enumerate() {
                let mut want = vec![0.0f32; n];
                sh_core::rotate_once(order, *m, &f[i * n..(i + 1) * n], &mut want);
                assert_eq!(
                    &got[i * n..(i + 1) * n],
                    &want[..],
                    "{} order {order}, rotation {i}: {m:?}",
                    isa.name()
                );
            }
        }
    }
}

#[test]
fn the_single_call_f32_rotation_is_the_rotation_to_f32_rounding_on_every_set() {
    let mut rng = Rng::new(16);
    let mut poses: Vec<[[f64; 3]; 3]> = (0..40).map(|_| rng.rotation()).collect();
    poses.extend(singular_poses());
    for isa in sh_core::lanes::Isa::ALL
        .into_iter()
        .filter(|isa| isa.available())
    {
        for order in 1..=MAX_ORDER {
            let n = num_coeffs(order);
            let mut worst = 0.0f64;
            for m in &poses {
                let f = rng.coeffs(n);
                let want = rotate(order, *m, &f);
                let m32 = m.map(|row| row.map(|v| v as f32));
                let f32s: Vec<f32> = f.iter().map(|&v| v as f32).collect();
                let mut got = vec![f32::NAN; n];
                sh_core::single::rotate_once_f32_on(isa, order, m32, &f32s, &mut got);
                let got: Vec<f64> = got.iter().map(|&v| v as f64).collect();
                worst = worst.max(max_abs_diff(&got, &want));
            }
            eprintln!("{} order {order}: {worst:e}", isa.name());
            assert!(worst < 5e-6, "{} order {order}: {worst:e}", isa.name());
        }
    }
}
