//! `prt fit` end to end.

mod common;

use common::prt;

fn temp(name: &str) -> std::path::PathBuf {
    common::temp_dir("fit").join(name)
}

/// A closed cube as OBJ text (quads).
const CUBE: &str =
    "v -1 -1 -1\nv 1 -1 -1\nv -1 1 -1\nv 1 1 -1\nv -1 -1 1\nv 1 -1 1\nv -1 1 1\nv 1 1 1\n\
f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";

#[test]
fn fits_a_cube_and_writes_versioned_json() {
    let mesh = temp("cube.obj");
    std::fs::write(&mesh, CUBE).unwrap();
    let out = temp("cube.json");
    // Bone 0 for z < 0, bone 1 above.
    let weights = temp("weights.json");
    let per_vertex: Vec<String> = (0..8)
        .map(|v| {
            if v < 4 {
                "[[0, 1.0]]".to_string()
            } else {
                "[[1, 1.0]]".to_string()
            }
        })
        .collect();
    std::fs::write(
        &weights,
        format!("{{\"weights\": [{}]}}", per_vertex.join(",")),
    )
    .unwrap();
    let (code, stdout, stderr) = prt(&[
        "fit",
        mesh.to_str().unwrap(),
        "--spheres",
        "8",
        "--out",
        out.to_str().unwrap(),
        "--report",
        "--weights",
        weights.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("outside"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(json["format"], "prt-spheres");
    assert_eq!(json["version"], 1);
    assert_eq!(json["spheres"].as_array().unwrap().len(), 8);
    assert!(json["metrics"]["outside"].as_f64().unwrap() < 0.5);
    assert_eq!(json["source"]["fnv1a64"].as_str().unwrap().len(), 16);
    assert_eq!(json["tree"].as_array().unwrap().len(), 15);
    let bindings = json["bindings"].as_array().unwrap();
    assert_eq!(bindings.len(), 8);
    for (sphere, binding) in json["spheres"].as_array().unwrap().iter().zip(bindings) {
        let z = sphere[2].as_f64().unwrap();
        let top = binding
            .as_array()
            .unwrap()
            .iter()
            .find(|b| b[0] == 1)
            .map_or(0.0, |b| b[1].as_f64().unwrap());
        assert!(
            if z > 0.3 {
                top > 0.5
            } else if z < -0.3 {
                top < 0.5
            } else {
                true
            },
            "{sphere} {binding}"
        );
    }
}

#[test]
fn bad_input_exits_with_2() {
    let nan = temp("nan.obj");
    std::fs::write(&nan, "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n").unwrap();
    let out = temp("never.json");
    for args in [
        vec![
            "fit",
            nan.to_str().unwrap(),
            "--spheres",
            "4",
            "--out",
            out.to_str().unwrap(),
        ],
        vec![
            "fit",
            "/nonexistent.obj",
            "--spheres",
            "4",
            "--out",
            out.to_str().unwrap(),
        ],
        vec![
            "fit",
            nan.to_str().unwrap(),
            "--spheres",
            "0",
            "--out",
            out.to_str().unwrap(),
        ],
        vec![
            "fit",
            nan.to_str().unwrap(),
            "--spheres",
            "4",
            "--method",
            "magic",
            "--out",
            out.to_str().unwrap(),
        ],
    ] {
        let (code, _, stderr) = prt(&args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stderr.contains("error"), "{stderr}");
    }
    assert!(!out.exists());
}

/// A mesh that cannot hold spheres (flat: no inside) is refused naming the file.
#[test]
fn a_degenerate_mesh_is_named() {
    let flat = temp("flat-square.obj");
    std::fs::write(
        &flat,
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n",
    )
    .unwrap();
    let out = temp("flat-never.json");
    let (code, _, stderr) = prt(&[
        "fit",
        flat.to_str().unwrap(),
        "--spheres",
        "4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("error: ") && stderr.contains("flat-square.obj: only 0 interior samples"),
        "{stderr}"
    );
    assert!(!out.exists());
}
