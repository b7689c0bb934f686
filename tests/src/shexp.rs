//! Test bodies of the SHEXP pipeline, generic over the backend.

use field_bake::transfer::unshadowed_closed_form;
use glam::DVec3;
use runtime::reference::{compare, compare_full, reference_frame, Lights};
use runtime::{Backend, BackendError, FramePipeline, Kernel, RuntimeError, VertexData};
use scene::Scene;
use sh_exp::methods::ExpMethod;
use sh_exp::Overlap;

use crate::scenes::{parse, parse_with_sharp_sun, parse_with_sun, slab, Edit, BALL, GROUND};

fn render<B: Backend>(backend: &B, scene: &Scene, frame: usize) -> (FramePipeline<B>, VertexData) {
    let pipeline = FramePipeline::new(backend, scene).expect("pipeline");
    pipeline.render(backend, scene, frame).expect("frame");
    let vertices = pipeline.vertices(backend).expect("readback");
    (pipeline, vertices)
}

/// Closed-form unshadowed radiance at a vertex: `albedo (L . T(n) + E max(0, n . s) / pi)`,
/// the last term for a separated sun.
fn unshadowed(scene: &Scene, normal: [f32; 3], albedo: [f32; 3]) -> [f64; 3] {
    let n = DVec3::new(normal[0] as f64, normal[1] as f64, normal[2] as f64);
    let transfer = unshadowed_closed_form(scene.order, n);
    let light = scene.light.coeffs(scene.order);
    let sun = scene.light.sun.map_or([0.0; 3], |sun| {
        sun.irradiance_on(n.to_array())
            .map(|e| e / std::f64::consts::PI)
    });
    [0, 1, 2].map(|c| {
        albedo[c] as f64
            * (light
                .iter()
                .zip(&transfer)
                .map(|(l, t)| l[c] * t)
                .sum::<f64>()
                + sun[c])
    })
}

/// With its only blocker below the horizon of every ground vertex, the ground is shaded
/// exactly as unshadowed transfer, by every exp method and order; every pair is culled.
pub fn unoccluded_receiver_is_unshadowed<B: Backend>(backend: &B) {
    let below = BALL.edit(
        "translate = [0.0, 0.0, 1.0]",
        "translate = [0.0, 0.0, -2.0]",
    );
    for order in [2, 4, 6, 8] {
        for method in ["ol", "hyb", "ps", "accurate"] {
            let header = format!("order = {order}\nmethod = \"{method}\"\nframes = 1");
            let scene = parse(&header, &format!("{GROUND}{below}"));
            let exp = Kernel::Exp {
                order: order as u32,
                method: scene.method,
            };
            if !backend.supports(&exp) {
                // What a backend says it cannot do, it refuses with a clear error.
                let refused = FramePipeline::new(backend, &scene).err();
                assert!(
                    matches!(
                        refused,
                        Some(RuntimeError::Backend(BackendError::Unsupported { .. }))
                    ),
                    "order {order} {method}: unsupported yet not refused"
                );
                continue;
            }
            let pipeline = FramePipeline::new(backend, &scene).unwrap();
            let result = pipeline.render(backend, &scene, 0).unwrap();
            let v = pipeline.vertices(backend).unwrap();
            let ground = scene.objects[0].mesh.positions.len();
            assert_eq!(result.pairs.accumulated, 0, "order {order} {method}");
            assert_eq!(result.pairs.culled, ground as u64);
            for k in 0..ground {
                let expected = unshadowed(&scene, v.normals[k], v.albedo[k]);
                for (got, expected) in v.radiance[k].iter().zip(expected) {
                    let got = *got as f64;
                    assert!(
                        (got - expected).abs() <= 2e-5 * expected.abs().max(1.0),
                        "order {order} {method} vertex {k}: {got} vs {expected}"
                    );
                }
            }
        }
    }
}

/// Bounds of the one-sphere test at order 4, relative to the mean reference radiance.
pub const BALL_RMSE_BOUND: f64 = 0.02;
/// The ball case's bound on the max error, relative to the peak.
pub const BALL_MAX_BOUND: f64 = 0.12;

/// One sphere above a plane at order 4 against the ray-traced reference (2048 rays per
/// vertex against the sphere's mesh) for OL and HYB: the order-4 band limit of a sphere's
/// shadow is what remains.
pub fn sphere_above_plane_matches_reference<B: Backend>(backend: &B) {
    for method in [ExpMethod::Ol, ExpMethod::HYB] {
        let header = format!("order = 4\nmethod = \"{}\"\nframes = 1", method.name());
        let scene = parse(&header, &format!("{GROUND}{BALL}"));
        let (_, v) = render(backend, &scene, 0);
        let reference = reference_frame(&scene, 0, 2048, 7, Lights::Projected);
        let stats = compare(&v.radiance, &reference);
        let (rmse, max) = (
            stats.rmse / stats.mean_reference,
            stats.max / stats.mean_reference,
        );
        assert!(
            rmse < BALL_RMSE_BOUND && max < BALL_MAX_BOUND,
            "{}: relative rmse {rmse:.4}, max {max:.4} ({stats:?})",
            method.name()
        );
        // The shadow is there: some ground vertices lose over a quarter of their light.
        let darkest = (0..v.radiance.len())
            .filter(|&k| reference.receiver[k])
            .map(|k| v.radiance[k][0] as f64 / unshadowed(&scene, v.normals[k], v.albedo[k])[0])
            .fold(f64::INFINITY, f64::min);
        assert!(darkest < 0.75, "darkest ratio {darkest}");
    }
}

/// With the sky's sun separated, the ball's shadow on the ground matches the ray-traced
/// reference under the same light (the rest of the sky by SH, the sun as the radiance it took
/// from the image), the error against the sky image itself is lower than with the whole sky
/// projected, the shadow is darker, and at most a twentieth as many vertices are clamped
/// (measured: relative RMSE 0.014, against the full light 0.022 against 0.052, 0 clamped
/// against 409; 0.033 and 0.042 with the sun's shadows read from SH).
pub fn separated_sun_matches_reference<B: Backend>(backend: &B) {
    let header = "order = 4\nmethod = \"hyb\"\nframes = 1";
    let scene = parse_with_sun(header, &format!("{GROUND}{BALL}"));
    let whole = parse(header, &format!("{GROUND}{BALL}"));
    let (_, v) = render(backend, &scene, 0);
    let reference = reference_frame(&scene, 0, 2048, 7, Lights::ProjectedAndFull);
    let stats = compare(&v.radiance, &reference);
    let (rmse, max) = (
        stats.rmse / stats.mean_reference,
        stats.max / stats.mean_reference,
    );
    let (_, w) = render(backend, &whole, 0);
    let full = |radiance: &[[f32; 3]]| {
        let stats = compare_full(radiance, &reference).expect("a full-light reference");
        stats.rmse / stats.mean_reference
    };
    let (full_sun, full_whole) = (full(&v.radiance), full(&w.radiance));
    assert!(
        rmse < SUN_RMSE_BOUND && max < SUN_MAX_BOUND,
        "relative rmse {rmse:.4}, max {max:.4} ({stats:?})"
    );
    let darkest = |scene: &Scene, v: &VertexData| {
        (0..scene.objects[0].mesh.positions.len())
            .map(|k| v.radiance[k][0] as f64 / unshadowed(scene, v.normals[k], v.albedo[k])[0])
            .fold(f64::INFINITY, f64::min)
    };
    let (with_sun, without) = (darkest(&scene, &v), darkest(&whole, &w));
    assert!(
        with_sun < 0.6 && with_sun < without,
        "darkest ratio {with_sun:.3} with the sun separated, {without:.3} without"
    );
    let clamped = |scene: &Scene| {
        let pipeline = FramePipeline::new(backend, scene).unwrap();
        pipeline.render(backend, scene, 0).unwrap().pairs.clamped
    };
    let (sun_clamped, whole_clamped) = (clamped(&scene), clamped(&whole));
    eprintln!(
        "separated sun: relative rmse {rmse:.4}, max {max:.4}; against the full light \
         {full_sun:.4} ({full_whole:.4} without); darkest ratio {with_sun:.3} ({without:.3} \
         without); clamped {sun_clamped} ({whole_clamped} without)"
    );
    assert!(
        full_sun < 0.9 * full_whole,
        "against the full light: relative rmse {full_sun:.4} with the sun separated, \
         {full_whole:.4} without"
    );
    assert!(
        sun_clamped * 20 <= whole_clamped,
        "clamped vertices: {sun_clamped} with the sun separated, {whole_clamped} without"
    );
}

/// Under a sharp sun (the default sky's), a ball (sphere blocker) and a slab (field blocker)
/// cast their shadows on the ground as the ray-traced reference does only when the sun's
/// visibility comes from the blockers' spheres (`sun_shadows = "spheres"`, the default):
/// read from the order-4 SH visibility the umbrae are faint. Against the full light, relative
/// RMSE and the darkest ground vertex (radiance over unshadowed) with each (measured: RMSE
/// 0.030 by the spheres against 0.166 by SH; darkest 0.122 and 0.534, the reference 0.120).
pub fn sharp_sun_shadows_come_from_the_spheres<B: Backend>(backend: &B) {
    let header = "order = 4\nmethod = \"hyb\"\nframes = 1";
    let objects = format!(
        "{GROUND}{}{}",
        BALL.edit(
            "translate = [0.0, 0.0, 1.0]",
            "translate = [-0.8, 0.6, 1.0]"
        ),
        slab(30.0)
    );
    let spheres = parse_with_sharp_sun(header, &objects);
    let mut sh = spheres.clone();
    sh.shading.sun_shadows = scene::SunShadows::Sh;
    let reference = reference_frame(&spheres, 0, 2048, 5, Lights::ProjectedAndFull);
    let ground = spheres.objects[0].mesh.positions.len();
    let measure = |scene: &Scene| {
        let (pipeline, v) = render(backend, scene, 0);
        let stats = compare_full(&v.radiance, &reference).expect("a full-light reference");
        let darkest = (0..ground)
            .map(|k| v.radiance[k][0] as f64 / unshadowed(scene, v.normals[k], v.albedo[k])[0])
            .fold(f64::INFINITY, f64::min);
        (
            pipeline.plan.sun,
            stats.rmse / stats.mean_reference,
            darkest,
        )
    };
    let (traced, rmse, darkest) = measure(&spheres);
    let (traced_sh, rmse_sh, darkest_sh) = measure(&sh);
    let darkest_reference = (0..ground)
        .map(|k| {
            let n = spheres.objects[0].normals[k];
            let normal = [n.x as f32, n.y as f32, n.z as f32];
            reference.radiance[k][0] / unshadowed(&spheres, normal, [0.7; 3])[0]
        })
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "sharp sun: relative rmse against the full light {rmse:.4} by the spheres, {rmse_sh:.4} \
         by SH; darkest ground ratio {darkest:.3} and {darkest_sh:.3} (reference \
         {darkest_reference:.3})"
    );
    assert!(traced && !traced_sh, "the plans: {traced}, {traced_sh}");
    assert!(
        rmse < SHARP_SUN_RMSE_BOUND && rmse < 0.3 * rmse_sh,
        "relative rmse {rmse:.4} by the spheres, {rmse_sh:.4} by SH"
    );
    assert!(
        (darkest - darkest_reference).abs() < 0.05 && darkest_sh > darkest + 0.3,
        "darkest ratio {darkest:.3} by the spheres, {darkest_sh:.3} by SH, reference \
         {darkest_reference:.3}"
    );
}

/// Bound of the sharp sun's RMSE on the ground against the full light, relative to its mean
/// reference radiance.
pub const SHARP_SUN_RMSE_BOUND: f64 = 0.05;

/// Bound of the separated sun's RMSE on the ground, relative to its mean reference radiance.
pub const SUN_RMSE_BOUND: f64 = 0.05;
/// Bound of its largest error, relative to the mean reference radiance.
pub const SUN_MAX_BOUND: f64 = 0.3;

/// A scene with the humanoid standing still, its left arm turned about x by `degrees`
/// at t = 1 (frame 1).
fn arm_scene(degrees: f64) -> Scene {
    let walker = format!(
        r#"
[[object]]
name = "walker"
mesh = "humanoid"
receiver = false
rig = "humanoid"
blocker = "spheres"
spheres = 32
[[object.pose]]
time = 0.0
bone = "arm.l"
[[object.pose]]
time = 1.0
bone = "arm.l"
rotate = [1, 0, 0, {degrees}]
"#
    );
    parse(
        "order = 4\nmethod = \"hyb\"\nframes = 2\nfps = 1",
        &format!("{GROUND}{walker}"),
    )
}

/// Where the ground got darker from frame 0 to frame 1: the deficit-weighted mean `y`.
fn darkening_centroid_y<B: Backend>(backend: &B, scene: &Scene) -> (f64, f64) {
    let pipeline = FramePipeline::new(backend, scene).unwrap();
    let mut frames = Vec::new();
    for frame in 0..2 {
        pipeline.render(backend, scene, frame).unwrap();
        frames.push(pipeline.vertices(backend).unwrap());
    }
    let ground = scene.objects[0].mesh.positions.len();
    let (mut weight, mut moment) = (0.0, 0.0);
    for k in 0..ground {
        let deficit = (frames[0].radiance[k][1] - frames[1].radiance[k][1]).max(0.0) as f64;
        weight += deficit;
        moment += deficit * frames[1].positions[k][1] as f64;
    }
    (moment / weight.max(1e-300), weight)
}

/// Raising the left arm forward (+y) or back (-y) moves the new shadow on the ground the
/// same way, and the arm's spheres follow the bone.
pub fn skinned_limb_shadow_follows_its_bone<B: Backend>(backend: &B) {
    let (forward, back) = (arm_scene(90.0), arm_scene(-90.0));
    let walker = &forward.objects[1];
    let (rest, raised) = (walker.posed_spheres(0.0), walker.posed_spheres(1.0));
    let moved = rest
        .iter()
        .zip(&raised)
        .map(|(a, b)| b.center.y - a.center.y)
        .fold(0.0, f64::max);
    assert!(moved > 0.25, "the arm's spheres moved {moved} m forward");
    let (y_forward, w_forward) = darkening_centroid_y(backend, &forward);
    let (y_back, w_back) = darkening_centroid_y(backend, &back);
    assert!(
        w_forward > 0.5 && w_back > 0.5,
        "deficits {w_forward}, {w_back}"
    );
    assert!(
        y_forward - y_back > 0.5,
        "shadow centroids: forward {y_forward}, back {y_back}"
    );
}

/// Visibility is never more than one: the mean visibility (DC / sqrt(4 pi)) of every
/// receiver vertex is at most 1, for the one-sphere scene with every method and for the
/// default scene's first frames with HYB and PS.
///
/// OL is left out of the default scene on purpose: where a character's spheres crowd a
/// vertex, `|f^|` leaves OL's fitted range and its mean visibility exceeds one (measured and
/// reported by `prt render --method ol --reference`); that is what HYB's scaling is for.
/// Pointwise, a truncated visibility rings above one near shadow edges, and so does the
/// shading it gives, by a few percent: band-limiting, not a fault of the pipeline.
pub fn visibility_never_exceeds_one<B: Backend>(backend: &B) {
    let ball = parse("order = 4\nframes = 1", &format!("{GROUND}{BALL}"));
    let mut walker = scene::default_scene();
    walker.frames = 3;
    let cases = [
        (ball, vec![ExpMethod::Ol, ExpMethod::HYB, ExpMethod::PS]),
        (walker, vec![ExpMethod::HYB, ExpMethod::PS]),
    ];
    for (base, methods) in cases {
        for method in methods {
            let mut scene = base.clone();
            scene.method = method;
            let pipeline = FramePipeline::new(backend, &scene).unwrap();
            let n = scene.order * scene.order;
            for frame in 0..scene.frames {
                pipeline.render(backend, &scene, frame).unwrap();
                let visibility = pipeline.visibility(backend).unwrap();
                for (k, receiver) in pipeline.receivers().iter().enumerate() {
                    let mean = visibility[n * k] as f64 / sh_exp::logexp::SQRT_4PI;
                    assert!(
                        !receiver || mean <= 1.0 + 1e-5,
                        "{} {} frame {frame} vertex {k}: mean visibility {mean}",
                        scene.source,
                        method.name()
                    );
                }
            }
        }
    }
}

/// Shading's safety net: radiance stays within `[0, unshadowed]` per channel however badly
/// SHEXP rings. 300 coincident spheres (sh-exp's `overlapping_300`) with every log summed
/// (`overlap = "sum"`, whose visibility rings to [-12, 37]; the default overlap list keeps
/// them bounded, see the next body) over a small receiver, every GPU exp method: every
/// vertex's radiance lies between 0 and the radiance of the same scene without blockers, and
/// the stats count the clamped vertices and how far they moved; the unoccluded scene clamps
/// none.
pub fn radiance_stays_within_unshadowed<B: Backend>(backend: &B) {
    let case = sh_exp::stiff::stiff_cases()
        .into_iter()
        .find(|c| c.name == "overlapping_300")
        .expect("the overlapping_300 stiff case");
    let mut open = scene::stiff::stiff_scene(case.name, &case.spheres).expect("a stiff scene");
    for object in &mut open.objects {
        object.kind = scene::BlockerKind::None;
    }
    let pipeline = FramePipeline::new(backend, &open).expect("pipeline");
    let result = pipeline.render(backend, &open, 0).expect("frame");
    assert_eq!(
        (
            result.pairs.clamped,
            result.pairs.clamped_largest_move,
            result.pairs.clamped_mean_move
        ),
        (0, 0.0, 0.0),
        "an unoccluded scene clamps nothing"
    );
    let unshadowed = pipeline.vertices(backend).expect("readback").radiance;
    for method in [ExpMethod::Ol, ExpMethod::HYB, ExpMethod::PS] {
        let mut scene = scene::stiff::stiff_scene(case.name, &case.spheres).expect("a stiff scene");
        scene.method = method;
        scene.culling.overlap = Overlap::Sum;
        let pipeline = FramePipeline::new(backend, &scene).expect("pipeline");
        let result = pipeline.render(backend, &scene, 0).expect("frame");
        let shaded = pipeline.vertices(backend).expect("readback").radiance;
        let receivers = pipeline.receivers();
        let mut checked = 0;
        for (k, (s, u)) in shaded.iter().zip(&unshadowed).enumerate() {
            if !receivers[k] {
                continue;
            }
            for c in 0..3 {
                assert!(
                    s[c] >= 0.0 && s[c] <= u[c].max(0.0) * (1.0 + 1e-4) + 1e-6,
                    "{}: vertex {k} channel {c}: {} outside [0, {}]",
                    method.name(),
                    s[c],
                    u[c]
                );
            }
            checked += 1;
        }
        assert!(checked > 0);
        assert!(
            result.pairs.clamped > 0,
            "{}: 300 coincident spheres ring, yet nothing was clamped",
            method.name()
        );
        // The moves: beyond the tolerance, the mean no larger than the largest.
        let p = result.pairs;
        assert!(
            p.clamped_mean_move > runtime::kernels::CLAMP_TOLERANCE
                && p.clamped_mean_move <= p.clamped_largest_move * (1.0 + 1e-6),
            "{}: moves {} on average, {} at most",
            method.name(),
            p.clamped_mean_move,
            p.clamped_largest_move
        );
    }
}

/// The crowds of issue 16 stay bounded with the default overlap list: 300 nearly coincident
/// and 400 scattered spheres over a small receiver, every exp method the backend runs, every
/// GPU order. Each receiver vertex's mean visibility (DC over `sqrt(4 pi)`) lies within
/// `[-0.05, 1.05]`, and the vertex at the origin is within the stiff suite's L2 bound (1.4)
/// of the exact union of caps (summed, they leave that range: sh-exp's stiff tests). OL
/// keeps only `|f^|` of the log's shape, so on the scattered crowd it gets its own bounds,
/// those of sh-exp's stiff suite: mean within `[-0.05, 1.3]`, L2 within 1.8.
pub fn crowds_keep_visibility_bounded<B: Backend>(backend: &B) {
    let mut failures = Vec::new();
    eprintln!("case             method    mean visibility over the receiver   L2 at the origin");
    for name in ["overlapping_300", "scattered_400"] {
        let case = sh_exp::stiff::stiff_cases()
            .into_iter()
            .find(|c| c.name == name)
            .expect("a stiff case");
        for method in ExpMethod::ALL {
            let (mean_range, l2_bound) = if method == ExpMethod::Ol {
                (-0.05..=1.3, 1.8)
            } else {
                (-0.05..=1.05, 1.4)
            };
            let mut seen = [f64::MAX, f64::MIN, 0.0f64];
            for order in runtime::kernels::GPU_ORDERS.map(|o| o as usize) {
                if !backend.supports(&Kernel::Exp {
                    order: order as u32,
                    method,
                }) {
                    continue;
                }
                let truth = sh_exp::union_visibility(order, [0.0; 3], &case.spheres);
                let mut scene =
                    scene::stiff::stiff_scene(case.name, &case.spheres).expect("a stiff scene");
                scene.order = order;
                scene.method = method;
                let pipeline = FramePipeline::new(backend, &scene).expect("pipeline");
                pipeline.render(backend, &scene, 0).expect("frame");
                let visibility = pipeline.visibility(backend).expect("readback");
                let positions = pipeline.vertices(backend).expect("readback").positions;
                let receivers = pipeline.receivers();
                let n = order * order;
                let what = format!("{name} order {order} {}", method.name());
                for (k, (v, p)) in visibility.chunks_exact(n).zip(&positions).enumerate() {
                    if !receivers[k] {
                        continue;
                    }
                    let mean = v[0] as f64 / sh_exp::SQRT_4PI;
                    if !mean_range.contains(&mean) {
                        failures.push(format!("{what} vertex {k}: mean visibility {mean:.3}"));
                    }
                    seen[0] = seen[0].min(mean);
                    seen[1] = seen[1].max(mean);
                    if p.iter().all(|c| c.abs() < 1e-6) {
                        let v: Vec<f64> = v.iter().map(|&c| c as f64).collect();
                        let error = sh_exp::stiff::l2_distance(&v, &truth);
                        seen[2] = seen[2].max(error);
                        if error > l2_bound {
                            failures.push(format!("{what}: L2 error {error:.3} at the origin"));
                        }
                    }
                }
            }
            if seen[0] <= seen[1] {
                eprintln!(
                    "{name:<16} {:<9} [{:.3}, {:.3}] {:>28.3}",
                    method.name(),
                    seen[0],
                    seen[1],
                    seen[2]
                );
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A capsule of 16 spheres (two clusters of 8) lying 0.6 m over the ground, scaled by 1.5
/// (the proxy follows its cluster's posed bound).
const CAPSULE: &str = r#"
[[object]]
name = "capsule"
mesh = "capsule"
radius = 0.1
length = 0.6
receiver = false
blocker = "spheres"
spheres = 16
[[object.key]]
time = 0.0
translate = [0.3, 0.2, 0.6]
rotate = [0, 1, 0, 90]
scale = 1.5
"#;

/// Level of detail: with the default `lod_angle_deg`, the ground vertices far from a
/// cluster see it by its proxy sphere (fewer pairs accumulated, the rest counted culled),
/// and the shading is no further from the ray-traced reference than the cluster's spheres':
/// the relative RMSE and the largest error within a tenth of theirs. (Closer, as it
/// happens: the proxy's disc has the area of the union's shadow, where the spheres' logs
/// count the parts of their caps that overlap but are not near enough to merge twice; on
/// this capsule the relative RMSE falls from 0.064 to 0.036, and the proxies move some
/// vertices by a fifth of their unshadowed radiance.)
pub fn far_clusters_by_proxy_keep_their_shadow<B: Backend>(backend: &B) {
    let header = "order = 4\nmethod = \"hyb\"\nframes = 1\n[culling]\ncluster_size = 8\n";
    let spheres = parse(
        &format!("{header}lod_angle_deg = 0.0\n"),
        &format!("{GROUND}{CAPSULE}"),
    );
    // The default level of detail.
    let proxies = parse(header, &format!("{GROUND}{CAPSULE}"));
    assert!(proxies.culling.lod_angle_deg > 0.0);
    let reference = reference_frame(&spheres, 0, 2048, 11, Lights::Projected);
    let render = |scene: &Scene| {
        let pipeline = FramePipeline::new(backend, scene).expect("pipeline");
        let frame = pipeline.render(backend, scene, 0).expect("frame");
        let vertices = pipeline.vertices(backend).expect("readback");
        let error = compare(&vertices.radiance, &reference);
        (frame.pairs, vertices, error)
    };
    let (pairs_spheres, v_spheres, e_spheres) = render(&spheres);
    let (pairs_proxies, v_proxies, e_proxies) = render(&proxies);
    eprintln!(
        "pairs accumulated / culled: spheres {} / {}, proxies {} / {}",
        pairs_spheres.accumulated,
        pairs_spheres.culled,
        pairs_proxies.accumulated,
        pairs_proxies.culled
    );
    assert_eq!(
        pairs_spheres.accumulated + pairs_spheres.culled,
        pairs_proxies.accumulated + pairs_proxies.culled,
        "every pair counted once"
    );
    assert!(
        pairs_proxies.accumulated * 2 < pairs_spheres.accumulated,
        "the proxies should stand for most of the far pairs"
    );
    let mut moved = 0.0f64;
    for (k, (a, b)) in v_spheres
        .radiance
        .iter()
        .zip(&v_proxies.radiance)
        .enumerate()
    {
        if !reference.receiver[k] {
            continue;
        }
        let open = unshadowed(&spheres, v_spheres.normals[k], v_spheres.albedo[k]);
        for c in 0..3 {
            moved = moved.max((a[c] - b[c]).abs() as f64 / open[c].max(1e-6));
        }
    }
    let relative =
        |e: &runtime::reference::ErrorStats| (e.rmse / e.mean_reference, e.max / e.mean_reference);
    let ((rmse_spheres, max_spheres), (rmse_proxies, max_proxies)) =
        (relative(&e_spheres), relative(&e_proxies));
    eprintln!(
        "against the reference, relative rmse / max: spheres {rmse_spheres:.5} / \
         {max_spheres:.4}, proxies {rmse_proxies:.5} / {max_proxies:.4}; the proxies moved a \
         vertex by {moved:.4} of its unshadowed radiance at most"
    );
    assert!(
        rmse_proxies < 1.1 * rmse_spheres && max_proxies < 1.1 * max_spheres,
        "proxies {rmse_proxies:.5} / {max_proxies:.4} against spheres {rmse_spheres:.5} / \
         {max_spheres:.4}"
    );
    assert!(moved > 0.0, "the proxies changed no vertex");
}
