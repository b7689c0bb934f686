//! Cross-backend test bodies: every case rendered on the backend and on the CPU reference
//! (see [`crate::compare`]). Instantiated for the GPU backends only.

use runtime::Backend;
use scene::Scene;

use crate::compare::{compare_with_cpu, CaseReport, RADIANCE, STIFF_RADIANCE};
use crate::scenes::{parse, parse_lit, slab, BALL, GROUND, LAMP};

fn check(reports: &[CaseReport]) {
    eprintln!(
        "case                              values-out  worst/tol  max-px  p99.9-px  within-2  beyond-8 (allowed)"
    );
    for r in reports {
        eprintln!(
            "{:<34} {:>6}/{:<6} {:>7.3} {:>7} {:>9} {:>9.5} {:>9} ({})",
            r.case,
            r.vertices_outside,
            r.vertex_values,
            r.worst_vertex,
            r.max_pixel,
            r.p999_pixel,
            r.within_near,
            r.beyond_far,
            r.allowance
        );
    }
    let failed: Vec<&str> = reports
        .iter()
        .filter(|r| !r.passed())
        .map(|r| r.case.as_str())
        .collect();
    assert!(failed.is_empty(), "cases beyond tolerance: {failed:?}");
}

/// A 2 cm receiver plane at the origin facing +z with `spheres` as exact sphere blockers.
fn stiff_scene(spheres: &[[f64; 4]], method: &str) -> Scene {
    let mut objects = String::from(
        "[[object]]\nname = \"receiver\"\nmesh = \"plane\"\nsize = [0.02, 0.02]\ncells = 2\n",
    );
    for (k, s) in spheres.iter().enumerate() {
        objects.push_str(&format!(
            "[[object]]\nname = \"s{k}\"\nmesh = \"sphere\"\nradius = {}\nreceiver = false\n\
             blocker = \"spheres\"\nspheres = 1\nfit = \"exact\"\n[[object.key]]\ntime = 0.0\n\
             translate = [{}, {}, {}]\n",
            s[3], s[0], s[1], s[2]
        ));
    }
    parse(
        &format!("order = 4\nmethod = \"{method}\"\nframes = 1"),
        &objects,
    )
}

/// Every stiff case of sh-exp (receiver at the origin) with OL, HYB and PS. The radius-0
/// case has no scene form: a scene sphere of radius 0 is a scene error.
pub fn stiff_cases_match_cpu<B: Backend>(backend: &B) {
    let mut reports = Vec::new();
    for case in sh_exp::stiff::stiff_cases() {
        if case.spheres.iter().any(|s| s[3] <= 0.0) {
            continue;
        }
        for method in ["ol", "hyb", "ps"] {
            let scene = stiff_scene(&case.spheres, method);
            let name = format!("stiff_{}_{method}", case.name);
            reports.push(compare_with_cpu(
                backend,
                &name,
                &scene,
                &[0],
                STIFF_RADIANCE,
            ));
        }
    }
    check(&reports);
}

/// One sphere over a plane, every GPU exp method at orders 2..=6.
pub fn methods_and_orders_match_cpu<B: Backend>(backend: &B) {
    let mut reports = Vec::new();
    for order in 2..=6 {
        for method in ["ol", "hyb", "ps"] {
            let scene = parse(
                &format!("order = {order}\nmethod = \"{method}\"\nframes = 1"),
                &format!("{GROUND}{BALL}"),
            );
            let name = format!("ball_{method}_order{order}");
            reports.push(compare_with_cpu(backend, &name, &scene, &[0], RADIANCE));
        }
    }
    check(&reports);
}

/// PSF with three field blockers; a mixed scene (sphere, field, local light, baked transfer).
pub fn psf_and_mixed_match_cpu<B: Backend>(backend: &B) {
    let tile = |name: &str, x: f64, z: f64, turn: f64| {
        slab(turn)
            .replace("name = \"slab\"", &format!("name = \"{name}\""))
            .replace(
                "translate = [0.0, 0.0, 0.9]",
                &format!("translate = [{x}, 0.0, {z}]"),
            )
    };
    let fields = format!(
        "{GROUND}{}{}{}",
        tile("a", -0.5, 0.9, 0.0),
        tile("b", 0.4, 1.3, 30.0),
        tile("c", 0.0, 0.6, 75.0)
    );
    let ring = "[[object]]\nname = \"ring\"\nmesh = \"torus\"\nmajor_radius = 0.3\nradius = 0.08\n\
                blocker = \"field\"\nfield_face = 8\nfield_rays = 256\nself_shadow = true\n\
                [[object.key]]\ntime = 0.0\ntranslate = [-0.6, 0.5, 0.7]\nrotate = [1, 0, 0, 60]\n";
    let mixed = format!("{GROUND}{BALL}{}{LAMP}{ring}", tile("a", 0.6, 0.8, 20.0));
    let reports = vec![
        compare_with_cpu(
            backend,
            "psf_three_fields",
            &parse("order = 4\nframes = 1", &fields),
            &[0],
            RADIANCE,
        ),
        compare_with_cpu(
            backend,
            "mixed",
            &parse_lit("order = 4\nframes = 1", 0.5, &mixed),
            &[0],
            RADIANCE,
        ),
    ];
    check(&reports);
}

/// The default scene at three frames of its animation.
pub fn default_scene_matches_cpu<B: Backend>(backend: &B) {
    let scene = scene::default_scene();
    check(&[compare_with_cpu(
        backend,
        "default_scene",
        &scene,
        &[0, 23, 51],
        RADIANCE,
    )]);
}
