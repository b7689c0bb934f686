//! Test bodies of the PSF stage (rigid blockers with occlusion fields), generic over the
//! backend.

use runtime::reference::{compare, reference_frame, Lights};
use runtime::{Backend, FramePipeline, VertexData};
use scene::Scene;

use crate::scenes::{parse, parse_lit, slab, Edit, BALL, GROUND, LAMP};

fn frame<B: Backend>(backend: &B, scene: &Scene) -> (FramePipeline<B>, VertexData) {
    let pipeline = FramePipeline::new(backend, scene).expect("pipeline");
    pipeline.render(backend, scene, 0).expect("frame");
    let vertices = pipeline.vertices(backend).expect("readback");
    (pipeline, vertices)
}

/// Holds `v` (frame 0 of `scene`) to the slab bounds against a 2048-ray reference.
fn assert_within_slab_bounds(scene: &Scene, v: &VertexData, seed: u64) {
    let reference = reference_frame(scene, 0, 2048, seed, Lights::Projected);
    let stats = compare(&v.radiance, &reference);
    let (rmse, max) = (
        stats.rmse / stats.mean_reference,
        stats.max / stats.mean_reference,
    );
    assert!(
        rmse < SLAB_RMSE_BOUND && max < SLAB_MAX_BOUND,
        "relative rmse {rmse:.4}, max {max:.4} ({stats:?})"
    );
}

/// Bounds of the box test at order 4, relative to the mean reference radiance.
pub const SLAB_RMSE_BOUND: f64 = 0.03;
/// The slab case's bound on the max error, relative to the peak.
pub const SLAB_MAX_BOUND: f64 = 0.15;

/// A rigid box above a plane at order 4 against the ray-traced reference (2048 rays per
/// vertex against the box's mesh); the plan runs the field stage and no sphere stage.
pub fn rigid_box_above_plane_matches_reference<B: Backend>(backend: &B) {
    let scene = parse("order = 4\nframes = 1", &format!("{GROUND}{}", slab(0.0)));
    let (pipeline, v) = frame(backend, &scene);
    assert!(
        pipeline.plan.fields && !pipeline.plan.spheres,
        "{:?}",
        pipeline.plan
    );
    assert_within_slab_bounds(&scene, &v, 11);
}

/// The core of the ground's shadow (deficit against the unoccluded ground above half its
/// peak): its second moments in x and y.
fn shadow_spread<B: Backend>(backend: &B, scene: &Scene) -> (f64, f64) {
    let open = parse("order = 4\nframes = 1", GROUND);
    let (_, lit) = frame(backend, &open);
    let (_, shadowed) = frame(backend, scene);
    let ground = open.objects[0].mesh.positions.len();
    let deficit = |k: usize| (lit.radiance[k][1] - shadowed.radiance[k][1]).max(0.0) as f64;
    let peak = (0..ground).map(deficit).fold(0.0, f64::max);
    let (mut w, mut mx, mut my, mut xx, mut yy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..ground {
        // The core of the shadow: the soft skirt of sky occlusion is nearly round.
        let d = deficit(k);
        if d < 0.5 * peak {
            continue;
        }
        let [x, y, _] = shadowed.positions[k].map(|c| c as f64);
        w += d;
        mx += d * x;
        my += d * y;
        xx += d * x * x;
        yy += d * y * y;
    }
    let (mx, my) = (mx / w, my / w);
    (xx / w - mx * mx, yy / w - my * my)
}

/// Turning the box a quarter about z turns its shadow: the long axis of the shadow moves
/// from x to y.
pub fn rotating_a_blocker_rotates_its_shadow<B: Backend>(backend: &B) {
    let header = "order = 4\nframes = 1";
    let straight = shadow_spread(backend, &parse(header, &format!("{GROUND}{}", slab(0.0))));
    let turned = shadow_spread(backend, &parse(header, &format!("{GROUND}{}", slab(90.0))));
    assert!(
        straight.0 > 1.1 * straight.1,
        "unturned spread {straight:?}"
    );
    assert!(turned.1 > 1.1 * turned.0, "turned spread {turned:?}");
}

/// A sphere blocker and a field blocker together: SHEXP's exp times the field, against a
/// ray-traced reference of both meshes; the plan runs both stages.
pub fn sphere_and_field_blockers_multiply<B: Backend>(backend: &B) {
    let ball = BALL.edit("translate = [0.0, 0.0, 1.0]", "translate = [0.3, 0.2, 1.6]");
    let scene = parse(
        "order = 4\nframes = 1",
        &format!("{GROUND}{}{ball}", slab(30.0)),
    );
    let (pipeline, v) = frame(backend, &scene);
    assert!(
        pipeline.plan.fields && pipeline.plan.spheres,
        "{:?}",
        pipeline.plan
    );
    assert_within_slab_bounds(&scene, &v, 13);
}

/// A scene with only sphere blockers plans no field stage, and one with no blockers plans
/// neither; a convex receiver asking for self-shadowing gets no self-shadow term (decided
/// from the plan, not from timing).
pub fn plan_leaves_out_unneeded_stages<B: Backend>(backend: &B) {
    let convex = slab(0.0).edit("receiver = false", "self_shadow = true");
    let scene = parse("order = 4\nframes = 1", &format!("{GROUND}{convex}"));
    let pipeline = FramePipeline::new(backend, &scene).unwrap();
    assert!(pipeline.plan.fields && !pipeline.plan.transfer && !pipeline.plan.sources);
    assert!(pipeline.plan.self_shadowed.is_empty());
    assert_eq!(pipeline.plan.self_shadow_left_out, vec!["slab".to_string()]);
    let spheres_only = parse("order = 4\nframes = 1", &format!("{GROUND}{BALL}"));
    let pipeline = FramePipeline::new(backend, &spheres_only).unwrap();
    assert!(pipeline.plan.spheres && !pipeline.plan.fields);
    assert!(pipeline.fields().is_none());
    assert!(!pipeline.plan.sources);
    let empty = parse("order = 4\nframes = 1", GROUND);
    let pipeline = FramePipeline::new(backend, &empty).unwrap();
    assert!(!pipeline.plan.spheres && !pipeline.plan.fields);
    let result = pipeline.render(backend, &empty, 0).unwrap();
    assert_eq!(result.pairs.accumulated + result.pairs.culled, 0);
}

/// Bounds of the local-light test, relative to the brightest reference vertex of the
/// unshadowed case (the lit spot is small, so the mean over the ground says little): the
/// unshadowed lamp at order 4, and the lamp shadowed by a tile at order 6 (the highest the
/// GPU kernels are built for). A small light seen past a near blocker is the hard case of SH
/// shadowing (the product of two truncated functions): the shadowed case's max error is 57%
/// of the peak at order 4, 25% at order 8.
pub const LAMP_BOUNDS: [(usize, f64, f64); 2] = [(4, 0.03, 0.15), (6, 0.05, 0.40)];

/// A local light's source radiance field lights the ground as ray tracing does (no sky), and
/// a tile between them shadows it: both against ray-traced local-light references.
pub fn local_light_matches_reference<B: Backend>(backend: &B) {
    // The tile's receivers lie outside its bounding sphere, where a field is meant for.
    let tile = slab(0.0)
        .edit("size = [0.8, 0.4, 0.2]", "size = [0.3, 0.3, 0.06]")
        .edit(
            "translate = [0.0, 0.0, 0.9]",
            "translate = [0.3, 0.0, 0.35]",
        );
    let cases = [format!("{GROUND}{LAMP}"), format!("{GROUND}{LAMP}{tile}")];
    let (mut open_peak, mut peaks) = (0.0, Vec::new());
    for (objects, (order, rmse_bound, max_bound)) in cases.iter().zip(LAMP_BOUNDS) {
        let scene = parse_lit(&format!("order = {order}\nframes = 1"), 0.0, objects);
        let (pipeline, v) = frame(backend, &scene);
        assert!(pipeline.plan.sources, "{:?}", pipeline.plan);
        let reference = reference_frame(&scene, 0, 4096, 17, Lights::Projected);
        let stats = compare(&v.radiance, &reference);
        let ground = scene.objects[0].mesh.positions.len();
        let peak = reference.radiance[..ground]
            .iter()
            .map(|c| c[1])
            .fold(0.0, f64::max);
        if peaks.is_empty() {
            open_peak = peak;
        }
        let (rmse, max) = (stats.rmse / open_peak, stats.max / open_peak);
        assert!(
            rmse < rmse_bound && max < max_bound,
            "order {order}, relative to the peak {open_peak:.4}: rmse {rmse:.4}, max {max:.4} \
             ({stats:?})"
        );
        // The lamp's own vertices show its emission.
        assert_eq!(v.radiance[ground], [6.0; 3]);
        peaks.push(
            v.radiance[..ground]
                .iter()
                .map(|c| c[1])
                .fold(0.0, f32::max),
        );
    }
    // The tile takes the brightest spot away.
    assert!(peaks[1] < 0.8 * peaks[0], "peaks {peaks:?}");
}

/// A standing ring (torus) as a rigid receiver: with `self_shadow` its baked transfer
/// darkens its inner side as ray tracing does; without it, the inside is lit as if open.
pub fn rigid_receiver_self_shadows_by_baked_transfer<B: Backend>(backend: &B) {
    let ring = |self_shadow: bool| {
        format!(
            r#"
[[object]]
name = "ring"
mesh = "torus"
major_radius = 0.4
radius = 0.12
blocker = "field"
field_face = 8
field_rays = 256
self_shadow = {self_shadow}
[[object.key]]
time = 0.0
translate = [0.0, 0.0, 0.8]
rotate = [1, 0, 0, 90]
"#
        )
    };
    let mut errors = Vec::new();
    for self_shadow in [true, false] {
        let scene = parse(
            "order = 4\nframes = 1",
            &format!("{GROUND}{}", ring(self_shadow)),
        );
        let (pipeline, v) = frame(backend, &scene);
        assert_eq!(pipeline.plan.transfer, self_shadow);
        let reference = reference_frame(&scene, 0, 2048, 19, Lights::Projected);
        let ground = scene.objects[0].mesh.positions.len();
        let (mut sum2, mut sum_ref, mut count) = (0.0, 0.0, 0);
        for k in ground..v.radiance.len() {
            for c in 0..3 {
                let e = v.radiance[k][c] as f64 - reference.radiance[k][c];
                sum2 += e * e;
                sum_ref += reference.radiance[k][c];
                count += 1;
            }
        }
        errors.push(((sum2 / count as f64).sqrt(), sum_ref / count as f64));
    }
    let ((with, mean), (without, _)) = (errors[0], errors[1]);
    assert!(
        with < 0.5 * without && with < RING_RMSE_BOUND * mean,
        "ring rmse with transfer {with:.4}, without {without:.4}, mean radiance {mean:.4}"
    );
}

/// Bound of the ring's RMSE with baked transfer, relative to its mean reference radiance.
pub const RING_RMSE_BOUND: f64 = 0.05;

/// Two rigid blockers whose shadows overlap (two tiles at different heights, offset) multiply
/// as ray tracing of both meshes says, and the overlap is darker than either alone.
pub fn overlapping_field_blockers_multiply<B: Backend>(backend: &B) {
    let tile = |name: &str, x: f64, z: f64| {
        slab(0.0)
            .edit("name = \"slab\"", &format!("name = \"{name}\""))
            .edit("size = [0.8, 0.4, 0.2]", "size = [0.7, 0.7, 0.08]")
            .edit(
                "translate = [0.0, 0.0, 0.9]",
                &format!("translate = [{x}, 0.0, {z}]"),
            )
    };
    let (low, high) = (tile("low", -0.25, 0.9), tile("high", 0.25, 1.4));
    let header = "order = 4\nframes = 1";
    let both = parse(header, &format!("{GROUND}{low}{high}"));
    let (pipeline, v) = frame(backend, &both);
    assert_eq!(pipeline.fields().map(|f| f.len()), Some(2));
    assert_within_slab_bounds(&both, &v, 23);
    let darkest = |scene: &Scene| {
        let (_, v) = frame(backend, scene);
        let ground = scene.objects[0].mesh.positions.len();
        v.radiance[..ground]
            .iter()
            .map(|c| c[1])
            .fold(f32::INFINITY, f32::min)
    };
    let alone = darkest(&parse(header, &format!("{GROUND}{low}")))
        .min(darkest(&parse(header, &format!("{GROUND}{high}"))));
    let together = darkest(&both);
    assert!(
        together < 0.95 * alone,
        "darkest: together {together}, alone {alone}"
    );
}
