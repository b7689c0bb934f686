//! `prt render` and `prt export` end to end on the embedded default scene.

mod common;

use common::{prt, temp_dir};

#[test]
fn render_writes_frames_and_a_stage_table() {
    let dir = temp_dir("render-frames");
    let (code, out, err) = prt(&["render", "--frames", "2", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    for k in 0..2 {
        let frame = image::open(dir.join(format!("frame_{k:04}.png"))).unwrap();
        assert_eq!((frame.width(), frame.height()), (640, 360));
    }
    assert!(!dir.join("frame_0002.png").exists());
    for stage in [
        "animate",
        "skin",
        "accumulate log",
        "exp",
        "sun",
        "shade",
        "raster",
        "total",
    ] {
        assert!(out.contains(stage), "no '{stage}' in:\n{out}");
    }
    // The walker's 32 spheres for SHEXP; for the sun, the crate's and ring's too.
    assert!(out.contains("shexp on (32 spheres"), "{out}");
    assert!(
        out.contains("sun visibility past every blocker's spheres (64 of them)"),
        "{out}"
    );
    assert!(
        out.contains("psf on (2 fields") && out.contains("srf on (1 local lights"),
        "{out}"
    );
    assert!(
        out.contains("fields (psf)") && out.contains("sources (srf)"),
        "{out}"
    );
    assert!(out.contains("culled"), "{out}");
}

#[test]
fn render_one_frame_to_a_file_with_reference_and_vertex_dump() {
    let dir = temp_dir("render-one");
    let png = dir.join("frame.png");
    let npz = dir.join("vertices.npz");
    let (code, out, err) = prt(&[
        "render",
        "--frame",
        "5",
        "--method",
        "ol",
        "--order",
        "3",
        "--reference",
        "--reference-rays",
        "64",
        "--out",
        png.to_str().unwrap(),
        "--dump-vertices",
        npz.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(png.exists());
    assert!(out.contains("order 3,"), "{out}");
    assert!(
        out.contains("walker spheres (ol), crate spheres (ol)"),
        "{out}"
    );
    assert!(dir.join("frame_reference.png").exists(), "{out}");
    assert!(out.contains("rmse"), "{out}");
    let mut archive = zip::ZipArchive::new(std::fs::File::open(&npz).unwrap()).unwrap();
    for name in ["positions", "normals", "albedo", "radiance"] {
        let mut entry = archive.by_name(&format!("{name}.npy")).unwrap();
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut entry, &mut bytes).unwrap();
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
        assert!(
            header.contains("'descr': '<f4'") && header.contains("(6153, 3)"),
            "{header}"
        );
        let data = &bytes[10 + header_len..];
        // Every vertex but the lamp's receives light.
        assert_eq!(data.len(), 6153 * 3 * 4);
        let values: Vec<f32> = data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        assert!(values.iter().all(|v| v.is_finite()), "{name}");
        if name == "normals" {
            for n in values.chunks_exact(3) {
                let length = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                assert!((length - 1.0).abs() < 1e-4);
            }
        }
    }
    let exr = dir.join("frame.exr");
    let (code, _, err) = prt(&["render", "--frame", "0", "--out", exr.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let linear = image::open(&exr).unwrap().to_rgb32f();
    assert!(linear.pixels().any(|p| p.0[0] > 0.0));
}

#[test]
fn render_rejects_bad_arguments_and_scenes_with_exit_code_2() {
    let dir = temp_dir("render-bad");
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "order = 4\n[camera]\neye = [0, -3, 1]\ntarget = [0, 0, 0]\nfov_deg = 45\nwidth = 64\n\
         height = 48\n[light]\nsky = \"default\"\n[[object]]\nname = \"g\"\nmesh = \"plane\"\n\
         albedo = [0.5, 0.5, 7]\n",
    )
    .unwrap();
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--scene", bad.to_str().unwrap()],
            "object[0] 'g'.albedo",
        ),
        (
            vec!["--scene", "/no/such/scene.toml"],
            "/no/such/scene.toml",
        ),
        (vec!["--backend", "metal"], "not compiled in"),
        (vec!["--order", "9"], "order 9 is outside 2..=8"),
        (
            vec!["--method", "magic"],
            "possible values: psf, ol, hyb, ps, accurate",
        ),
        (
            vec!["--frame", "0", "--out", "x.jpg"],
            ".jpg is not an image type",
        ),
        (vec!["--frame", "500"], "--frame 500"),
        (vec!["--frames", "3", "--out", "x.png"], "single frame"),
    ];
    for (args, expected) in cases {
        let mut all = vec!["render"];
        if !args.contains(&"--out") {
            all.extend(["--out", out]);
        }
        all.extend(&args);
        let (code, _, err) = prt(&all);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains(expected),
            "{args:?}: wanted '{expected}' in {err}"
        );
    }
}

#[test]
fn export_writes_geometry_light_camera_and_spheres() {
    let dir = temp_dir("export");
    let (code, _, err) = prt(&["export", "--frame", "7", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let obj = std::fs::read_to_string(dir.join("scene.obj")).unwrap();
    assert!(obj.contains("o ground") && obj.contains("o walker"));
    assert_eq!(obj.lines().filter(|l| l.starts_with("v ")).count(), 6515);
    assert!(obj.contains("o crate") && obj.contains("o ring") && obj.contains("o lamp"));
    let env = sh_core::env::LatLongImage::load(&dir.join("env.pfm")).unwrap();
    assert_eq!((env.width, env.height), (512, 256));
    // Row 0 is the zenith: the sky there is brighter than the ground at the bottom row.
    let luminance = |p: [f32; 3]| p[0] + p[1] + p[2];
    assert!(luminance(env.pixels[0]) > luminance(env.pixels[env.pixels.len() - 1]));
    let camera: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("camera.json")).unwrap()).unwrap();
    assert_eq!(camera["width"], 640);
    assert_eq!(camera["fov_deg"], 40.0);
    let spheres: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("spheres.json")).unwrap()).unwrap();
    let walker = spheres["objects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["object"] == "walker")
        .unwrap();
    assert_eq!(walker["spheres"].as_array().unwrap().len(), 32);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("export.json")).unwrap()).unwrap();
    assert_eq!(manifest["frame"], 7);
    assert!(manifest["environment"]["top_row"]
        .as_str()
        .unwrap()
        .contains("+z"));
    let (code, _, err) = prt(&["export", "--frame", "72", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
}

/// `prt render --backend NAME` renders the frame the CPU does, to 1% per channel on 99.9%
/// of pixels.
#[cfg(any(feature = "wgpu", feature = "vulkan"))]
fn render_matches_the_cpu_frame_closely(name: &str) {
    let dir = temp_dir(&format!("render-{name}"));
    let (cpu, gpu) = (dir.join("cpu.exr"), dir.join(format!("{name}.exr")));
    for (backend, path) in [("cpu", &cpu), (name, &gpu)] {
        let (code, out, err) = prt(&[
            "render",
            "--backend",
            backend,
            "--frame",
            "9",
            "--out",
            path.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{backend}: {err}");
        assert!(out.contains(&format!("backend {backend}")), "{out}");
    }
    let (a, b) = (
        image::open(&cpu).unwrap().to_rgb32f(),
        image::open(&gpu).unwrap().to_rgb32f(),
    );
    let close = a
        .pixels()
        .zip(b.pixels())
        .filter(|(x, y)| {
            x.0.iter()
                .zip(y.0)
                .all(|(p, q)| (p - q).abs() <= 1e-2 * (p + q).abs().max(1e-2))
        })
        .count();
    assert!(
        close as f64 >= 0.999 * (640.0 * 360.0),
        "{close} close pixels"
    );
}

/// `prt render --backend wgpu` (built with `--features wgpu`; `scripts/test-all.sh` runs it).
#[cfg(feature = "wgpu")]
#[test]
fn render_on_wgpu_matches_the_cpu_frame_closely() {
    render_matches_the_cpu_frame_closely("wgpu");
}

/// `prt render --backend vulkan` (built with `--features vulkan`; test-all runs it).
#[cfg(feature = "vulkan")]
#[test]
fn render_on_vulkan_matches_the_cpu_frame_closely() {
    render_matches_the_cpu_frame_closely("vulkan");
}

#[test]
fn error_budget_measures_candidates_and_picks_or_refuses() {
    let dir = temp_dir("render-budget");
    let png = dir.join("frame.png");
    let (code, out, err) = prt(&[
        "render",
        "--error-budget",
        "10",
        "--frame",
        "0",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    for method in ["psf", "ol", "hyb", "ps", "accurate"] {
        assert!(out.contains(method), "{method} not measured:\n{out}");
    }
    assert!(out.contains("picked") && png.exists(), "{out}");
    let (code, out, err) = prt(&[
        "render",
        "--error-budget",
        "1e-9",
        "--frame",
        "0",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("no method and order meets it") && err.contains("closest"),
        "{err}"
    );
    assert!(out.contains("order"), "{out}");
    let (code, _, err) = prt(&["render", "--error-budget", "0.1", "--method", "ol"]);
    assert_eq!(code, 2, "{err}");
}

/// A reader that goes away (`prt render | head -1`) ends prt quietly: no panic, no message.
#[test]
fn a_closed_pipe_ends_render_quietly() {
    use std::io::{BufRead, BufReader};
    let dir = temp_dir("render-pipe");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_prt"))
        .args(["render", "--frames", "2", "--out", dir.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("scene "), "{first}");
    // The reader is dropped here, as `head -1` exits.
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(!err.contains("Broken pipe"), "{err}");
    use std::os::unix::process::ExitStatusExt;
    assert!(
        out.status.success() || out.status.signal() == Some(13),
        "{:?}: {err}",
        out.status
    );
}

/// An unknown image type is refused before anything is written, and an early error (a
/// backend not compiled in) leaves no output folder behind.
#[test]
fn bad_outputs_leave_nothing_behind() {
    let dir = temp_dir("render-outputs");
    let jpg = dir.join("frame.jpg");
    let (code, _, err) = prt(&["render", "--frame", "0", "--out", jpg.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("not an image type prt writes (.png or .exr)"),
        "{err}"
    );
    assert!(!jpg.exists(), "{} was created", jpg.display());
    let folder = dir.join("frames");
    let (code, _, err) = prt(&[
        "render",
        "--frame",
        "0",
        "--backend",
        "metal",
        "--out",
        folder.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(!folder.exists(), "{} was created", folder.display());
}

/// `--list-slots` out of `1..=32`, or beside `--overlap sum`, is refused with exit code 2;
/// a valid one shows in the plan.
#[test]
fn list_slots_are_checked_and_shown() {
    let dir = temp_dir("render-list-slots");
    let png = dir.join("frame.png");
    for (args, says) in [
        (&["--list-slots", "0"][..], "--list-slots 0: not in 1..=32"),
        (
            &["--list-slots", "33"][..],
            "--list-slots 33: not in 1..=32",
        ),
        (
            &["--overlap", "sum", "--list-slots", "8"][..],
            "applies to overlap merge or contained, not sum",
        ),
    ] {
        let mut command = vec!["render", "--frame", "0", "--out", png.to_str().unwrap()];
        command.extend(args);
        let (code, _, err) = prt(&command);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!png.exists());
    }
    let (code, out, err) = prt(&[
        "render",
        "--frame",
        "0",
        "--list-slots",
        "8",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("overlap merge 0.1, 8 slots"), "{out}");
}

/// The visibility window shows in the header: `auto` (the default) windows the default
/// scene, whose sun is separated, and clamps fewer of its vertices than none (5 and 77 at
/// order 4, measured), and leaves the window off with the sun projected; a bad margin, or a
/// margin without a named window, is refused with exit code 2.
#[test]
fn the_visibility_window_is_checked_shown_and_clamps_fewer_vertices() {
    let dir = temp_dir("render-visibility-window");
    let png = dir.join("frame.png");
    let (code, auto, err) = render_frame_0(&png, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(
        auto.contains("shading: visibility window auto: hanning of width order + 1"),
        "{auto}"
    );
    let (code, none, err) = render_frame_0(&png, &["--visibility-window", "none"]);
    assert_eq!(code, 0, "{err}");
    assert!(none.contains("shading: visibility window none"), "{none}");
    let (code, windowed, err) = render_frame_0(&png, &["--visibility-window", "hanning"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        windowed.contains("visibility window hanning of width order + 2"),
        "{windowed}"
    );
    for (name, out) in [("auto", &auto), ("hanning", &windowed)] {
        let (with, without) = (clamped_per_frame(out), clamped_per_frame(&none));
        assert!(
            with * 3.0 < without,
            "clamped: {with} {name}, {without} none"
        );
    }
    let (code, projected, err) = render_frame_0(&png, &["--sun", "none"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        projected.contains("shading: visibility window auto: none"),
        "{projected}"
    );
    let margin = "--visibility-window-margin";
    each_is_refused(
        &png,
        &[
            (
                &["--visibility-window", "hanning", margin, "100"],
                "--visibility-window-margin 100 is not in [0.5, 16] bands",
            ),
            (&[margin, "3"], "the scene's visibility window is auto"),
            (
                &["--visibility-window", "auto", margin, "3"],
                "applies to a named window, not auto",
            ),
            (
                &["--visibility-window", "none", margin, "3"],
                "applies to a named window, not none",
            ),
        ],
    );
}

/// `--reference` with a single-file `--out` writes the reference image beside the frame, and
/// the header says what every blocker uses under `--method psf`.
#[test]
fn reference_beside_a_single_file_and_blockers_in_the_header() {
    let dir = temp_dir("render-reference-file");
    let exr = dir.join("shot.exr");
    let (code, out, err) = prt(&[
        "render",
        "--frame",
        "0",
        "--method",
        "psf",
        "--reference",
        "--reference-rays",
        "16",
        "--out",
        exr.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(exr.exists());
    assert!(dir.join("shot_reference.exr").exists(), "{out}");
    assert!(
        out.contains("blockers: walker spheres (hyb), crate field (psf), ring field (psf)"),
        "{out}"
    );
    assert!(!out.contains("method hyb"), "{out}");
}

/// A scene naming a missing or a binary OBJ says which file and what is wrong.
#[test]
fn bad_meshes_in_scenes_name_the_file_and_the_problem() {
    let dir = temp_dir("render-bad-mesh");
    std::fs::write(dir.join("binary.obj"), [0u8, 159, 146, 150, 255, 0, 1, 2]).unwrap();
    for (mesh, expected) in [
        (
            "missing.obj",
            "missing.obj: cannot read the OBJ: No such file",
        ),
        ("binary.obj", "binary.obj: not a text OBJ file"),
    ] {
        let scene = dir.join(format!("{mesh}.toml"));
        std::fs::write(
            &scene,
            format!(
                "[camera]\neye = [0, -3, 1]\ntarget = [0, 0, 0]\nfov_deg = 45\nwidth = 64\n\
                 height = 48\n[light]\nsky = \"default\"\n[[object]]\nname = \"g\"\n\
                 mesh = \"{mesh}\"\n"
            ),
        )
        .unwrap();
        let out = dir.join("out");
        let (code, _, err) = prt(&[
            "render",
            "--scene",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(expected), "wanted '{expected}' in {err}");
    }
}

/// The default scene separates its sky's sun (and says so); `--sun none` projects the whole
/// sky and clamps more vertices; bad `--sun` arguments exit with code 2.
#[test]
fn the_sun_is_separated_or_not_as_asked() {
    let dir = temp_dir("render-sun");
    let png = dir.join("frame.png");
    let (code, separated, err) = render_frame_0(&png, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(separated.contains("sun separated"), "{separated}");
    let (code, whole, err) = render_frame_0(&png, &["--sun", "none"]);
    assert_eq!(code, 0, "{err}");
    assert!(whole.contains("the whole image by SH"), "{whole}");
    let (apart, projected) = (clamped_per_frame(&separated), clamped_per_frame(&whole));
    assert!(
        apart * 3.0 < projected,
        "clamped: {apart} separated, {projected} whole"
    );
    each_is_refused(
        &png,
        &[
            (&["--sun-threshold", "2"], "--sun"),
            (
                &["--sun", "none", "--sun-threshold", "2"],
                "applies to --sun separate",
            ),
            (
                &["--sun", "separate", "--sun-threshold", "0.5"],
                "not in [1, 1e6]",
            ),
            (
                &["--sun", "separate", "--sun-threshold", "1e6"],
                "no sun to separate",
            ),
        ],
    );
}

/// `prt render --frame 0 --out PNG` with `extra` arguments.
fn render_frame_0(png: &std::path::Path, extra: &[&str]) -> (i32, String, String) {
    let mut command = vec!["render", "--frame", "0", "--out", png.to_str().unwrap()];
    command.extend(extra);
    prt(&command)
}

/// The clamped vertices per frame that `render` printed.
fn clamped_per_frame(out: &str) -> f64 {
    let line = out
        .lines()
        .find(|l| l.starts_with("vertices clamped"))
        .unwrap_or_else(|| panic!("no clamped count in:\n{out}"));
    let count = line.split("per frame: ").nth(1).unwrap();
    count.split_whitespace().next().unwrap().parse().unwrap()
}

/// Each of `cases` (arguments, what the error says) exits with code 2, says so and leaves no
/// image.
fn each_is_refused(png: &std::path::Path, cases: &[(&[&str], &str)]) {
    for (args, says) in cases {
        std::fs::remove_file(png).ok();
        let (code, _, err) = render_frame_0(png, args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!png.exists(), "{args:?}");
    }
}
