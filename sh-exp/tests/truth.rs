//! The exact union-of-caps ground truth against sampled visibility.

use sh_exp::truth::{union_projection, union_visibility};
use std::f64::consts::PI;

fn reference() -> serde_json::Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/sphere_visibility.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn matches_externally_computed_union_visibility_and_transfer() {
    let reference = reference();
    let mut worst: f64 = 0.0;
    for case in reference["cases"].as_array().unwrap() {
        let order = case["order"].as_u64().unwrap() as usize;
        let spheres: Vec<[f64; 4]> = case["spheres"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                let v = floats(s);
                [v[0], v[1], v[2], v[3]]
            })
            .collect();
        let ours = union_visibility(order, [0.0; 3], &spheres);
        let transfer = union_projection(order, [0.0; 3], &spheres, |z| z.max(0.0) / PI);
        for (a, b) in ours
            .iter()
            .zip(floats(&case["visibility"]))
            .chain(transfer.iter().zip(floats(&case["transfer"])))
        {
            worst = worst.max((a - b).abs());
        }
        let name = case["name"].as_str().unwrap();
        let err = ours
            .iter()
            .zip(floats(&case["visibility"]))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-8, "{name} order {order}: {err:e}");
    }
    println!("worst deviation from the reference: {worst:e}");
    assert!(worst < 1e-8, "transfer deviates by {worst:e}");
}

#[test]
fn no_spheres_is_the_constant_one_and_inside_is_zero() {
    let free = union_visibility(4, [0.0; 3], &[]);
    assert!(
        (free[0] - (4.0 * PI).sqrt()).abs() < 1e-13 && free[1..].iter().all(|v| v.abs() < 1e-13)
    );
    let inside = union_visibility(4, [0.0; 3], &[[0.1, 0.0, 0.0, 1.0]]);
    assert!(inside.iter().all(|v| *v == 0.0));
    let zero_radius = union_visibility(4, [0.0; 3], &[[0.0, 0.0, 2.0, 0.0]]);
    assert_eq!(zero_radius, free);
}

#[test]
fn a_single_sphere_matches_the_closed_form_cap() {
    // One sphere along a tilted axis: the rotated closed-form cap visibility.
    let axis = [0.6, 0.0, 0.8];
    let (d, r) = (3.0, 1.2);
    let truth = union_visibility(6, [0.0; 3], &[[axis[0] * d, axis[1] * d, axis[2] * d, r]]);
    let zonal = sh_core::zonal::cap_visibility(6, (r / d).asin());
    let mut expected = vec![0.0; 36];
    sh_core::zonal::rotate_zonal_to(6, &zonal, axis, &mut expected);
    let err = truth
        .iter()
        .zip(&expected)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-9, "{err:e}");
}
