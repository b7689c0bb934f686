//! `prt sh ...` end to end: JSON in, JSON out, exit code 2 on bad input.

mod common;

/// `prt` with JSON on stdin: (exit code, stdout parsed as JSON or null, stderr).
fn prt(args: &[&str], stdin: &str) -> (i32, serde_json::Value, String) {
    let (code, stdout, stderr) = common::prt_with_stdin(args, stdin);
    (
        code,
        serde_json::from_str(&stdout).unwrap_or(serde_json::Value::Null),
        stderr,
    )
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn eval_normalises_and_uses_the_directx_convention() {
    let (code, out, _) = prt(&["sh", "eval"], r#"{"order":2,"dirs":[[3,0,0],[0,1,0]]}"#);
    assert_eq!(code, 0);
    let v = &out["values"];
    assert!((floats(&v[0])[3] + 0.4886025119029199).abs() < 1e-15);
    assert!((floats(&v[1])[1] + 0.4886025119029199).abs() < 1e-15);
}

#[test]
fn rotate_product_square_and_convert() {
    let (code, out, _) = prt(
        &["sh", "rotate"],
        r#"{"order":2,"coeffs":[0,0,0,1],"matrix":[[0,-1,0],[1,0,0],[0,0,1]]}"#,
    );
    assert_eq!(code, 0);
    // A lobe along +x (coefficient of y_11 = -c x) moves to +y: y_1-1 = -c y.
    let c = floats(&out["coeffs"]);
    assert!((c[1] - 1.0).abs() < 1e-15 && c[3].abs() < 1e-15, "{c:?}");

    let (code, out, _) = prt(
        &["sh", "product"],
        r#"{"order":2,"a":[1,0.2,-0.1,0.3],"b":[0.5,-0.3,0.2,0.1]}"#,
    );
    assert_eq!(code, 0);
    assert!((floats(&out["coeffs"])[0] - 0.1269426562982451).abs() < 1e-15);

    let (code, square, _) = prt(
        &["sh", "square"],
        r#"{"order":2,"coeffs":[1,0.2,-0.1,0.3]}"#,
    );
    let (_, product, _) = prt(
        &["sh", "product"],
        r#"{"order":2,"a":[1,0.2,-0.1,0.3],"b":[1,0.2,-0.1,0.3]}"#,
    );
    assert_eq!(code, 0);
    assert_eq!(square, product);

    let (code, out, _) = prt(
        &["sh", "convert", "--to", "no-cs"],
        r#"{"coeffs":[1,2,3,4]}"#,
    );
    assert_eq!(code, 0);
    assert_eq!(floats(&out["coeffs"]), vec![1.0, -2.0, 3.0, -4.0]);
    let (_, back, _) = prt(&["sh", "convert", "--to", "cs"], &out.to_string());
    assert_eq!(floats(&back["coeffs"]), vec![1.0, 2.0, 3.0, 4.0]);
}

#[test]
fn bad_input_exits_with_2_and_says_why() {
    let cases = [
        (vec!["sh", "eval"], "not json", "bad JSON"),
        (
            vec!["sh", "eval"],
            r#"{"order":2,"dirs":[[0,0,0]]}"#,
            "not a finite non-zero",
        ),
        (
            vec!["sh", "eval"],
            r#"{"order":12,"dirs":[[0,0,1]]}"#,
            "not supported",
        ),
        (
            vec!["sh", "product"],
            r#"{"order":2,"a":[1],"b":[1,2,3,4]}"#,
            "a has 1 coefficients",
        ),
        (
            vec!["sh", "rotate"],
            r#"{"order":2,"coeffs":[1,0,0,0],"matrix":[[2,0,0],[0,1,0],[0,0,1]]}"#,
            "not a rotation",
        ),
        (
            vec!["sh", "square"],
            r#"{"order":2,"coeffs":[1,2,3,4],"extra":1}"#,
            "unknown field",
        ),
        (
            vec!["sh", "convert", "--to", "cs"],
            r#"{"coeffs":[1,2,3]}"#,
            "not n*n",
        ),
        (
            vec!["sh", "square"],
            r#"{"order":1,"coeffs":[1e200]}"#,
            "overflowed",
        ),
        (
            vec!["sh", "project-env", "/nonexistent/env.hdr"],
            "",
            "/nonexistent/env.hdr",
        ),
    ];
    for (args, stdin, message) in cases {
        let (code, _, stderr) = prt(&args, stdin);
        assert_eq!(code, 2, "{args:?} {stdin}: {stderr}");
        assert!(stderr.contains(message), "{args:?}: {stderr}");
    }
}

#[test]
fn project_env_of_a_constant_image() {
    let dir = common::temp_dir("sh");
    let path = dir.join("white.pfm");
    let image = sh_core::env::LatLongImage::from_fn(32, 16, |_| [1.0, 2.0, 0.5]);
    image.save(&path).unwrap();
    let back = dir.join("back.exr");
    let (code, out, stderr) = prt(
        &[
            "sh",
            "project-env",
            path.to_str().unwrap(),
            "--order",
            "3",
            "--window",
            "hanning",
            "--reconstruct",
            back.to_str().unwrap(),
        ],
        "",
    );
    assert_eq!(code, 0, "{stderr}");
    let c = &out["coeffs"];
    let dc = floats(&c[0]);
    let s = (4.0 * std::f64::consts::PI).sqrt();
    assert!(
        (dc[0] - s).abs() < 1e-5
            && (dc[1] - 2.0 * s).abs() < 1e-5
            && (dc[2] - 0.5 * s).abs() < 1e-5,
        "{dc:?}"
    );
    assert!(floats(&c[4]).iter().all(|v| v.abs() < 1e-5));
    let reconstructed = sh_core::env::LatLongImage::load(&back).unwrap();
    // Pixel-midpoint sampling in theta leaks O(1/H^2) into y_20 at 16 rows: about 1e-3.
    assert!(floats(&c[6]).iter().all(|v| v.abs() < 1e-2));
    assert!(
        (reconstructed.pixels[100][1] - 2.0).abs() < 1e-2,
        "{:?}",
        reconstructed.pixels[100]
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn info_lists_every_order() {
    let (code, out, _) = prt(&["sh", "info"], "");
    assert_eq!(code, 0);
    assert_eq!(out["orders"].as_array().unwrap().len(), 8);
    assert_eq!(out["orders"][2]["gaunt_unique_nonzero"], 25);
}

#[test]
fn exp_log_and_spheres() {
    let (code, out, _) = prt(
        &["sh", "exp"],
        r#"{"order":2,"coeffs":[-3.544907701811032,0,0,0],"method":"accurate"}"#,
    );
    assert_eq!(code, 0);
    // exp of the constant -1 is the constant 1/e.
    assert!((floats(&out["coeffs"])[0] - 3.544907701811032 / std::f64::consts::E).abs() < 1e-12);
    let (code, log, _) = prt(
        &["sh", "log"],
        &format!(r#"{{"order":2,"coeffs":{}}}"#, out["coeffs"]),
    );
    assert_eq!(code, 0);
    assert!((floats(&log["coeffs"])[0] + 3.544907701811032).abs() < 1e-9);

    let (code, out, stderr) = prt(
        &["sh", "spheres"],
        r#"{"order":4,"point":[0,0,0],"spheres":[[0,0,2,1]],"method":"hyb"}"#,
    );
    assert_eq!(code, 0, "{stderr}");
    let (vis, truth) = (floats(&out["visibility"]), floats(&out["ground_truth"]));
    // The shared reference's "one sphere overhead": 3.3074439 in the DC term.
    assert!((truth[0] - 3.307443912825338).abs() < 1e-9);
    assert!((vis[0] - truth[0]).abs() < 0.01, "{vis:?}");
}

/// A reconstruction path of an unknown image type is bad input (exit 2), refused before any
/// work; so is an order outside SH math's range.
#[test]
fn project_env_refuses_bad_arguments_with_2() {
    let dir = common::temp_dir("sh-bad-env");
    let path = dir.join("grey.pfm");
    sh_core::env::LatLongImage::from_fn(8, 4, |_| [0.5; 3])
        .save(&path)
        .unwrap();
    let png = dir.join("back.png");
    for (args, expected) in [
        (
            vec!["--reconstruct", png.to_str().unwrap()],
            "written as .hdr, .exr or .pfm",
        ),
        (vec!["--order", "9"], "order 9 is outside 1..=8"),
    ] {
        let mut all = vec!["sh", "project-env", path.to_str().unwrap()];
        all.extend(args);
        let output = std::process::Command::new(env!("CARGO_BIN_EXE_prt"))
            .args(&all)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{all:?}: {stderr}");
        assert!(stderr.contains(expected), "wanted '{expected}' in {stderr}");
    }
    assert!(!png.exists());
}
