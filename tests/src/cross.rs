//! Cross-backend test bodies: every case rendered on the backend and on the CPU reference
//! (see [`crate::compare`]). Instantiated for the GPU backends only.

use runtime::{Backend, BackendError};
use sh_exp::methods::ExpMethod;

/// The exp methods the GPU kernels run (accurate is the CPU's alone).
const GPU_EXP_METHODS: [ExpMethod; 3] = [ExpMethod::Ol, ExpMethod::HYB, ExpMethod::PS];

use crate::compare::{compare_with_cpu, CaseReport, RADIANCE, STIFF_RADIANCE};
use crate::scenes::{parse, parse_lit, parse_with_sun, slab_at, BALL, GROUND, LAMP};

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

/// Every stiff case of sh-exp (receiver at the origin) with OL, HYB and PS, and the crowded
/// ones with lists of 4 caps (HYB). The radius-0 case has no scene form: a scene sphere of
/// radius 0 is a scene error.
pub fn stiff_cases_match_cpu<B: Backend>(backend: &B) {
    let mut reports = Vec::new();
    for case in sh_exp::stiff::stiff_cases() {
        if case.spheres.iter().any(|s| s[3] <= 0.0) {
            continue;
        }
        for method in GPU_EXP_METHODS {
            let mut scene =
                scene::stiff::stiff_scene(case.name, &case.spheres).expect("a stiff scene");
            scene.method = method;
            let name = format!("stiff_{}_{}", case.name, method.name());
            reports.push(compare_with_cpu(
                backend,
                &name,
                &scene,
                &[0],
                STIFF_RADIANCE,
            ));
        }
        // Lists that fill (a capacity below the case's caps): the caps past them unmerged.
        if case.spheres.len() >= 100 {
            let mut scene =
                scene::stiff::stiff_scene(case.name, &case.spheres).expect("a stiff scene");
            scene.method = ExpMethod::HYB;
            scene.culling.list_slots = 4;
            reports.push(compare_with_cpu(
                backend,
                &format!("stiff_{}_4_slots", case.name),
                &scene,
                &[0],
                STIFF_RADIANCE,
            ));
        }
    }
    check(&reports);
}

/// One sphere over a plane, every GPU exp method at every GPU order.
pub fn methods_and_orders_match_cpu<B: Backend>(backend: &B) {
    let mut reports = Vec::new();
    for order in runtime::kernels::GPU_ORDERS {
        for method in GPU_EXP_METHODS.map(|m| m.name()) {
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

/// PSF with three field blockers; a mixed scene (sphere, field, local light, baked transfer),
/// also with the sky's sun separated, and so at order 6 with a visibility window.
pub fn psf_and_mixed_match_cpu<B: Backend>(backend: &B) {
    let tile = slab_at;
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
    // A visibility window at order 6: every band factor the GPU kernels read (1..=5).
    let mut windowed_order_6 = parse_with_sun("order = 6\nframes = 1", &mixed);
    windowed_order_6.shading.visibility_window =
        scene::WindowChoice::Fixed(Some(scene::VisibilityWindow {
            window: sh_core::window::Window::Lanczos,
            margin: 1.5,
        }));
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
        compare_with_cpu(
            backend,
            "mixed_separated_sun",
            &parse_with_sun("order = 4\nframes = 1", &mixed),
            &[0],
            RADIANCE,
        ),
        compare_with_cpu(
            backend,
            "mixed_separated_sun_windowed_order_6",
            &windowed_order_6,
            &[0],
            RADIANCE,
        ),
    ];
    // Orders whose field samples are padded to the four-word stride (9 -> 12, 25 -> 28
    // words a texel): the kernels' last, partial read of a sample.
    let padded: Vec<_> = [3, 5]
        .into_iter()
        .map(|order| {
            compare_with_cpu(
                backend,
                &format!("mixed_order_{order}"),
                &parse_lit(&format!("order = {order}\nframes = 1"), 0.5, &mixed),
                &[0],
                RADIANCE,
            )
        })
        .collect();
    let reports: Vec<_> = reports.into_iter().chain(padded).collect();
    check(&reports);
}

/// The default scene at three frames of its animation (far clusters by their proxies), and
/// at one with culling and the level of detail off (every pair accumulated: the other
/// branch of the kernels' culling tests).
pub fn default_scene_matches_cpu<B: Backend>(backend: &B) {
    let scene = scene::default_scene();
    let mut unculled = scene.clone();
    unculled.culling.min_angle_deg = 0.0;
    unculled.culling.lod_angle_deg = 0.0;
    unculled.culling.horizon = false;
    // One sample per pixel: the raster pass without MSAA (the default is 4x).
    let mut one_sample = scene.clone();
    one_sample.camera.samples = 1;
    check(&[
        compare_with_cpu(backend, "default_scene", &scene, &[0, 23, 51], RADIANCE),
        compare_with_cpu(
            backend,
            "default_scene_no_culling",
            &unculled,
            &[0],
            RADIANCE,
        ),
        compare_with_cpu(
            backend,
            "default_scene_one_sample",
            &one_sample,
            &[23],
            RADIANCE,
        ),
    ]);
}

/// A buffer beyond the device's storage-binding limit is refused at creation, by name, not
/// left to fail at a dispatch (1 TiB is beyond every device's limit).
pub fn oversized_buffers_are_refused<B: Backend>(backend: &B) {
    match backend.create_buffer("huge", 1 << 38) {
        Err(BackendError::TooLarge {
            label,
            bytes,
            limit,
        }) => {
            assert_eq!((label, bytes), ("huge", 1 << 40));
            assert!(limit >= 1 << 27, "a storage binding limit of {limit} bytes");
        }
        Err(other) => panic!("a 1 TiB buffer: {other}"),
        Ok(_) => panic!("a 1 TiB buffer was created"),
    }
}
