//! The scene format: the default scene loads, and bad scenes give errors naming the key.

use std::path::Path;

use scene::{default_scene, parse};

const MINIMAL: &str = r#"
[camera]
eye = [0, -3, 1]
target = [0, 0, 0]
fov_deg = 45
width = 64
height = 48
[light]
sky = "default"
[[object]]
name = "ground"
mesh = "plane"
"#;

fn error_of(text: &str) -> String {
    match parse(text, "bad.toml", Path::new(".")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn default_scene_has_a_rigged_self_shadowing_walker_on_a_ground() {
    let scene = default_scene();
    assert!(scene.frames >= 60);
    let walker = scene.objects.iter().find(|o| o.name == "walker").unwrap();
    assert!(walker.rig.is_some() && walker.self_shadow);
    let blocker = walker.blocker.as_ref().unwrap();
    assert_eq!(blocker.spheres.len(), 32);
    // Skinning moves the spheres with the bones: the walk changes them between frames.
    let (a, b) = (walker.posed_spheres(0.0), walker.posed_spheres(0.3));
    assert!(a
        .iter()
        .zip(&b)
        .any(|(x, y)| (x.center - y.center).length() > 0.05));
    // The walker stays on the ground: its lowest vertex near z = 0 at every frame.
    for frame in 0..scene.frames {
        let (positions, _) = walker.posed(scene.time(frame));
        let lowest = positions.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        assert!(
            (-0.05..0.15).contains(&lowest),
            "frame {frame}: lowest z {lowest}"
        );
    }
}

#[test]
fn default_scene_has_moving_rigid_blockers_and_a_local_light() {
    let scene = default_scene();
    for name in ["crate", "ring"] {
        let object = scene.objects.iter().find(|o| o.name == name).unwrap();
        assert_eq!(object.kind, scene::BlockerKind::Field, "{name}");
        assert!(object.field.is_some() && object.rig.is_none());
        let (a, b) = (object.track.at(0.0), object.track.at(1.0));
        assert!((a.w_axis - b.w_axis).length() > 0.3, "{name} moves");
    }
    let lamp = scene.objects.iter().find(|o| o.name == "lamp").unwrap();
    assert!(lamp.emission.is_some() && !lamp.receiver && !lamp.blocks());
    // It circles at knee height.
    let p = lamp.track.at(0.7).w_axis;
    assert!((p.z - 0.45).abs() < 1e-9 && (p.truncate().truncate().length() - 1.3).abs() < 0.05);
}

#[test]
fn a_circle_walks_about_its_center_from_its_phase() {
    let text = format!(
        "frames = 48\nfps = 24\n{MINIMAL}circle = {{ radius = 2.0, center = [1.0, -3.0], phase_deg = 90.0 }}\n"
    );
    let scene = parse(&text, "circle.toml", Path::new(".")).unwrap();
    let track = &scene.objects[0].track;
    // At 0 s on +y of the centre, a quarter of the 2 s turn later on -x of it.
    let at = |t: f64| track.at(t).w_axis.truncate();
    assert!((at(0.0) - glam::DVec3::new(1.0, -1.0, 0.0)).length() < 1e-9);
    assert!((at(0.5) - glam::DVec3::new(-1.0, -3.0, 0.0)).length() < 0.05);
}

/// `text` with `from` replaced by `to`; fails when `from` does not occur.
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(
        text.contains(from),
        "fixture edit: {from:?} not in the fixture"
    );
    text.replace(from, to)
}

#[test]
fn minimal_scene_uses_defaults() {
    let scene = parse(MINIMAL, "minimal.toml", Path::new(".")).unwrap();
    assert_eq!(scene.order, 4);
    assert_eq!(scene.objects.len(), 1);
    assert!(scene.objects[0].blocker.is_none());
}

#[test]
fn bad_scenes_name_the_file_and_key() {
    let cases: Vec<(String, &str)> = vec![
        (
            edit(MINIMAL, "fov_deg = 45", "fov_deg = 200"),
            "camera.fov_deg",
        ),
        (format!("order = 12\n{MINIMAL}"), "order"),
        (
            edit(
                MINIMAL,
                "sky = \"default\"",
                "sky = \"default\"\nwindow = \"box\"",
            ),
            "light.window",
        ),
        (
            edit(
                MINIMAL,
                "sky = \"default\"",
                "sky = \"default\"\nwindow_width = 4.0",
            ),
            "light.window_width",
        ),
        (
            edit(
                MINIMAL,
                "sky = \"default\"",
                "sky = \"default\"\nwindow = \"hanning\"\nwindow_width = -1.0",
            ),
            "light.window_width",
        ),
        (
            edit(
                MINIMAL,
                "sky = \"default\"",
                "sky = \"default\"\nsun = \"disc\"",
            ),
            "light.sun",
        ),
        (
            format!("{MINIMAL}[shading]\nvisibility_window = \"box\"\n"),
            "shading.visibility_window",
        ),
        (
            format!("{MINIMAL}[shading]\nvisibility_window_margin = 2.0\n"),
            "shading.visibility_window_margin",
        ),
        (
            format!(
                "{MINIMAL}[shading]\nvisibility_window = \"auto\"\nvisibility_window_margin = 1.0\n"
            ),
            "shading.visibility_window_margin",
        ),
        (
            format!("{MINIMAL}[shading]\nsun_shadows = \"rays\"\n"),
            "shading.sun_shadows",
        ),
        (
            format!(
                "{MINIMAL}[shading]\nvisibility_window = \"hanning\"\nvisibility_window_margin = 0.1\n"
            ),
            "shading.visibility_window_margin",
        ),
        (
            edit(
                MINIMAL,
                "sky = \"default\"",
                "sky = \"default\"\nsun_threshold = 4.0",
            ),
            "light.sun_threshold",
        ),
        (
            edit(
                MINIMAL,
                "sky = \"default\"",
                "sky = \"default\"\nsun = \"separate\"\nsun_threshold = 0.5",
            ),
            "light.sun_threshold",
        ),
        (
            // No texel of the built-in sky is a million times its mean: no sun to separate.
            edit(
                MINIMAL,
                "sky = \"default\"",
                "sky = \"default\"\nsun = \"separate\"\nsun_threshold = 1e6",
            ),
            "light.sun",
        ),
        (
            format!("{MINIMAL}circle = {{ radius = 1.0, center = [0.0, nan] }}\n"),
            "circle.center",
        ),
        (
            format!("{MINIMAL}circle = {{ radius = 1.0, phase_deg = inf }}\n"),
            "circle.phase_deg",
        ),
        (
            format!("{MINIMAL}rig = \"humanoid\"\nclip = \"walk\"\nclip_offset = 0.5\n"),
            "clip_loop",
        ),
        (
            format!("{MINIMAL}[culling]\noverlap = \"union\"\n"),
            "culling.overlap",
        ),
        (
            format!("{MINIMAL}[culling]\nmerge_tolerance = 3.0\n"),
            "culling.overlap",
        ),
        (
            format!("{MINIMAL}[culling]\noverlap = \"sum\"\nmerge_tolerance = 0.2\n"),
            "culling.merge_tolerance",
        ),
        (
            format!("{MINIMAL}[culling]\nlod_angle_deg = 90.0\n"),
            "culling.lod_angle_deg",
        ),
        (
            format!("{MINIMAL}[culling]\nlist_slots = 0\n"),
            "culling.list_slots",
        ),
        (
            format!("{MINIMAL}[culling]\nlist_slots = 33\n"),
            "culling.list_slots",
        ),
        (
            format!("{MINIMAL}[culling]\noverlap = \"sum\"\nlist_slots = 8\n"),
            "culling.list_slots",
        ),
        (
            format!("{MINIMAL}[culling]\nlod_angle_deg = nan\n"),
            "culling.lod_angle_deg",
        ),
        (format!("method = \"fast\"\n{MINIMAL}"), "method"),
        (format!("frames = 0\n{MINIMAL}"), "frames"),
        (
            edit(MINIMAL, "sky = \"default\"", "sky = \"mars\""),
            "light.sky",
        ),
        (
            edit(MINIMAL, "sky = \"default\"", "file = \"missing.hdr\""),
            "light.file",
        ),
        (
            edit(MINIMAL, "mesh = \"plane\"", "mesh = \"teapot\""),
            "object[0] 'ground'.mesh",
        ),
        (
            edit(MINIMAL, "mesh = \"plane\"", "mesh = \"missing.obj\""),
            "missing.obj",
        ),
        (
            format!("{MINIMAL}albedo = [2, 0, 0]\n"),
            "object[0] 'ground'.albedo",
        ),
        (
            format!("{MINIMAL}self_shadow = true\n"),
            "object[0] 'ground'.self_shadow",
        ),
        (
            format!("{MINIMAL}clip = \"walk\"\n"),
            "object[0] 'ground'.rig",
        ),
        (
            format!("{MINIMAL}[[object]]\nname = \"ground\"\nmesh = \"sphere\"\n"),
            "used twice",
        ),
        (format!("{MINIMAL}colour = 3\n"), "line"),
        (
            edit(MINIMAL, "eye = [0, -3, 1]", "eye = [0, 0, 0]"),
            "camera.target",
        ),
        (
            format!("{MINIMAL}[[object.key]]\ntime = 1\n[[object.key]]\ntime = 0.5\n"),
            "key[1].time",
        ),
        (
            format!("{MINIMAL}[[object.key]]\ntime = 0\nrotate = [0, 0, 0, 90]\n"),
            "key[0].rotate",
        ),
    ];
    for (text, expected) in cases {
        let message = error_of(&text);
        assert!(message.starts_with("bad.toml: "), "{message}");
        assert!(
            message.contains(expected),
            "wanted '{expected}' in: {message}"
        );
    }
}

#[test]
fn overlap_defaults_to_merge_and_reads_its_keys() {
    let scene = parse(MINIMAL, "ok.toml", Path::new(".")).unwrap();
    assert_eq!(
        scene.culling.overlap,
        scene::Overlap::Merge { tolerance: 0.1 }
    );
    let text = format!("{MINIMAL}[culling]\noverlap = \"merge\"\nmerge_tolerance = 0.2\n");
    let scene = parse(&text, "ok.toml", Path::new(".")).unwrap();
    assert_eq!(
        scene.culling.overlap,
        scene::Overlap::Merge { tolerance: 0.2 }
    );
    let text = format!("{MINIMAL}[culling]\noverlap = \"contained\"\n");
    let scene = parse(&text, "ok.toml", Path::new(".")).unwrap();
    assert_eq!(scene.culling.overlap, scene::Overlap::Contained);
    assert_eq!(scene.culling.list_slots, sh_exp::overlap::MERGE_SLOTS);
    let text = format!("{MINIMAL}[culling]\nlist_slots = 16\n");
    let scene = parse(&text, "ok.toml", Path::new(".")).unwrap();
    assert_eq!(scene.culling.list_slots, 16);
}

#[test]
fn a_light_window_scales_each_band_once_at_load() {
    let plain = parse(MINIMAL, "ok.toml", Path::new(".")).unwrap();
    let text = edit(
        MINIMAL,
        "sky = \"default\"",
        "sky = \"default\"\nwindow = \"hanning\"",
    );
    let windowed = parse(&text, "ok.toml", Path::new(".")).unwrap();
    for order in [2, 4, 6] {
        let factors = sh_core::window::Window::Hanning.band_factors(order, order as f64);
        let (a, b) = (plain.light.coeffs(order), windowed.light.coeffs(order));
        assert_eq!(a.len(), order * order);
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            let band = (k as f64).sqrt() as usize;
            for c in 0..3 {
                assert!((y[c] - x[c] * factors[band]).abs() <= 1e-12 * x[c].abs().max(1.0));
            }
        }
    }
    // The window changes the SH light, never the image the full-light reference traces.
    assert_eq!(plain.light.image, windowed.light.image);
}

#[test]
fn a_separated_sun_leaves_the_image_whole_and_takes_the_sky_s_peak() {
    let plain = parse(MINIMAL, "ok.toml", Path::new(".")).unwrap();
    let text = edit(
        MINIMAL,
        "sky = \"default\"",
        "sky = \"default\"\nsun = \"separate\"",
    );
    let separated = parse(&text, "ok.toml", Path::new(".")).unwrap();
    assert!(plain.light.sun.is_none());
    let sun = separated.light.sun.expect("the default sky's sun");
    // The built-in sun stands toward normalize(-0.7, 0.35, 0.62).
    let want = glam::DVec3::new(-0.7, 0.35, 0.62).normalize();
    assert!(
        glam::DVec3::from(sun.direction).dot(want) > 0.9999,
        "{sun:?}"
    );
    // It carries about two thirds of the lobe's 20 * 2 pi / 24 = 5.24 (red): the image keeps
    // up to 4 times its mean luminance over the 0.59 sr the sun is taken from.
    assert!((3.0..5.24).contains(&sun.irradiance[0]), "{sun:?}");
    // The image stays whole (the full light and the background); the SH light loses the
    // sun's DC, all of it.
    assert_eq!(plain.light.image, separated.light.image);
    let y00 = 0.5 / std::f64::consts::PI.sqrt();
    for c in 0..3 {
        let lost = plain.light.coeffs(4)[0][c] - separated.light.coeffs(4)[0][c];
        assert!((lost - sun.irradiance[c] * y00).abs() < 1e-5, "channel {c}");
    }
    // `set_sun(None)` puts it back.
    let mut merged = separated.light.clone();
    assert!(!merged.set_sun(None));
    assert_eq!(merged.coeffs(6), plain.light.coeffs(6));
}

#[test]
fn shading_takes_a_visibility_window_and_by_default_windows_under_a_separated_sun() {
    let plain = parse(MINIMAL, "ok.toml", Path::new(".")).unwrap();
    assert_eq!(plain.shading.visibility_window, scene::WindowChoice::Auto);
    assert!(plain.light.sun.is_none());
    assert_eq!(plain.visibility_window(), None);
    assert_eq!(plain.visibility_factors(4), [1.0; 4]);
    let mut separated = plain.clone();
    assert!(separated.light.set_sun(Some(4.0)));
    assert_eq!(
        separated.visibility_window(),
        Some(scene::AUTO_VISIBILITY_WINDOW)
    );
    // Hanning of width 4 + 1: (1 + cos(pi l / 5)) / 2.
    let factors = separated.visibility_factors(4);
    let expected = [
        1.0,
        0.9045084971874737,
        0.6545084971874737,
        0.3454915028125263,
    ];
    for (f, e) in factors.iter().zip(expected) {
        assert!((f - e).abs() < 1e-12, "{factors:?}");
    }
    let off = parse(
        &format!("{MINIMAL}[shading]\nvisibility_window = \"none\"\n"),
        "ok.toml",
        Path::new("."),
    )
    .unwrap();
    let mut off_separated = off.clone();
    assert!(off_separated.light.set_sun(Some(4.0)));
    assert_eq!(off_separated.visibility_window(), None);
    let windowed = parse(
        &format!("{MINIMAL}[shading]\nvisibility_window = \"hanning\"\n"),
        "ok.toml",
        Path::new("."),
    )
    .unwrap();
    // Hanning of width 4 + 2: (1 + cos(pi l / 6)) / 2.
    let factors = windowed.visibility_factors(4);
    let expected = [1.0, 0.9330127018922194, 0.75, 0.5];
    for (f, e) in factors.iter().zip(expected) {
        assert!((f - e).abs() < 1e-12, "{factors:?}");
    }
}
