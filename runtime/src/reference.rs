//! Ray-traced ground truth for a frame: the same receiver vertices, posed in f64, shaded by
//! field-bake's reference (rays against the blockers' true meshes, not their spheres) under
//! the same SH light, so the error measures visibility alone.
//!
//! Blocking geometry is every object with a blocker (spheres or a field); objects without one cast no shadow in
//! the pipeline and none here. Non-receivers get the closed-form unshadowed value. Receiver
//! vertices buried inside a blocker's closed mesh (where a character's parts overlap) are
//! invisible and totally occluded for rays, so error statistics leave them out and count them.
//!
//! Local lights: each ray from a receiver that first hits a light's mesh (blockers and
//! lights traced together) adds that light's radiance; for non-receivers only the lights are
//! traced (they are unshadowed in the pipeline too). Lights' own vertices show their emission.

use std::time::Instant;

use field_bake::rays::{fibonacci_sphere, RayScene};
use glam::{DMat3, DQuat, DVec3};
use rayon::prelude::*;
use scene::Scene;
use sh_core::sampling::SplitMix64;
use sphere_fit::SurfaceQuery;

/// Reference radiance per vertex (all objects, object order).
pub struct ReferenceFrame {
    /// Traced outgoing radiance per vertex.
    pub radiance: Vec<[f64; 3]>,
    /// One standard error per channel of the ray estimate.
    pub standard_error: Vec<[f64; 3]>,
    /// Whether each vertex receives shadows.
    pub receiver: Vec<bool>,
    /// Whether each vertex lies inside another object (no light reaches it; left out of errors).
    pub buried: Vec<bool>,
    /// Wall-clock seconds of the ray tracing.
    pub seconds: f64,
}

/// Traces `rays` directions per receiver vertex of frame `frame` at the scene's order.
pub fn reference_frame(scene: &Scene, frame: usize, rays: usize, seed: u64) -> ReferenceFrame {
    let start = Instant::now();
    let t = scene.time(frame);
    let order = scene.order;
    let light = scene.light.coeffs(order);
    let blockers: Vec<sphere_fit::Mesh> = scene
        .objects
        .iter()
        .filter(|o| o.blocks())
        .map(|o| o.posed_mesh(t))
        .collect();
    let (mut points, mut receiver, mut albedo) = (Vec::new(), Vec::new(), Vec::new());
    for object in &scene.objects {
        let (positions, normals) = object.posed(t);
        points.extend(positions.into_iter().zip(normals));
        receiver.extend(std::iter::repeat_n(
            object.receiver,
            object.mesh.positions.len(),
        ));
        albedo.extend(std::iter::repeat_n(
            object.albedo,
            object.mesh.positions.len(),
        ));
    }
    let unshadowed = |n: DVec3| -> [f64; 3] {
        let transfer = field_bake::transfer::unshadowed_closed_form(order, n);
        [0, 1, 2].map(|c| light.iter().zip(&transfer).map(|(l, t)| l[c] * t).sum())
    };
    let mut radiance: Vec<[f64; 3]> = points.iter().map(|(_, n)| unshadowed(*n)).collect();
    let local = local_lights(scene, t, &points, &receiver, rays, seed);
    let mut standard_error = vec![[0.0; 3]; points.len()];
    let mut buried = vec![false; points.len()];
    if !blockers.is_empty() {
        let parts: Vec<(&sphere_fit::Mesh, glam::DMat4)> = blockers
            .iter()
            .map(|m| (m, glam::DMat4::IDENTITY))
            .collect();
        let reference = field_bake::reference::ReferenceScene::new(&parts);
        let shaded_points: Vec<usize> = (0..points.len()).filter(|&k| receiver[k]).collect();
        let receivers: Vec<(DVec3, DVec3)> = shaded_points.iter().map(|&k| points[k]).collect();
        let shading = reference.shade(order, light, &receivers, rays, seed);
        let queries: Vec<SurfaceQuery> = blockers.iter().map(SurfaceQuery::new).collect();
        for (&k, s) in shaded_points.iter().zip(&shading) {
            radiance[k] = s.rgb;
            standard_error[k] = s.standard_error;
            let (p, n) = points[k];
            let probe = p + 1e-3 * n;
            buried[k] = queries.iter().any(|q| q.inside(probe));
        }
    }
    if let Some(local) = local {
        for ((r, e), (l, le)) in radiance.iter_mut().zip(&mut standard_error).zip(local) {
            for c in 0..3 {
                r[c] += l[c];
                e[c] = (e[c] * e[c] + le[c] * le[c]).sqrt();
            }
        }
    }
    for (r, a) in radiance.iter_mut().zip(&albedo) {
        *r = [r[0] * a[0], r[1] * a[1], r[2] * a[2]];
    }
    for (e, a) in standard_error.iter_mut().zip(&albedo) {
        *e = [e[0] * a[0], e[1] * a[1], e[2] * a[2]];
    }
    let mut k = 0;
    for object in &scene.objects {
        let count = object.mesh.positions.len();
        if let Some(emission) = object.emission {
            radiance[k..k + count].fill(emission);
            standard_error[k..k + count].fill([0.0; 3]);
        }
        k += count;
    }
    ReferenceFrame {
        radiance,
        standard_error,
        receiver,
        buried,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// Error of per-vertex radiance against a reference, over visible receiver vertices, all
/// channels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorStats {
    /// Root mean square error over the vertices and channels.
    pub rmse: f64,
    /// Largest absolute error.
    pub max: f64,
    /// Mean reference radiance over the same vertices and channels (for relative figures).
    pub mean_reference: f64,
    /// Mean standard error of the reference's ray estimate.
    pub mean_standard_error: f64,
    /// Vertices compared.
    pub vertices: usize,
    /// Receivers left out as buried inside another object.
    pub buried: usize,
}

/// The error of `radiance` against `reference` over its visible receivers.
pub fn compare(radiance: &[[f32; 3]], reference: &ReferenceFrame) -> ErrorStats {
    let (mut sum2, mut max, mut sum_ref, mut sum_se, mut count, mut buried) =
        (0.0, 0.0f64, 0.0, 0.0, 0usize, 0usize);
    for (k, (rgb, truth)) in radiance.iter().zip(&reference.radiance).enumerate() {
        if !reference.receiver[k] {
            continue;
        }
        if reference.buried[k] {
            buried += 1;
            continue;
        }
        count += 1;
        for ((value, truth), se) in rgb.iter().zip(truth).zip(&reference.standard_error[k]) {
            let e = *value as f64 - truth;
            sum2 += e * e;
            max = max.max(e.abs());
            sum_ref += truth;
            sum_se += se;
        }
    }
    let samples = (3 * count).max(1) as f64;
    ErrorStats {
        rmse: (sum2 / samples).sqrt(),
        max,
        mean_reference: sum_ref / samples,
        mean_standard_error: sum_se / samples,
        vertices: count,
        buried,
    }
}

/// Per vertex, the local lights' contribution `(1/pi) integral L_light V max(0, n.w) dw`
/// (before albedo) and its standard error; `None` without local lights.
fn local_lights(
    scene: &Scene,
    t: f64,
    points: &[(DVec3, DVec3)],
    receiver: &[bool],
    rays: usize,
    seed: u64,
) -> Option<Vec<([f64; 3], [f64; 3])>> {
    let lights: Vec<(&scene::Object, [f64; 3])> = scene
        .objects
        .iter()
        .filter_map(|o| o.emission.map(|e| (o, e)))
        .collect();
    if lights.is_empty() {
        return None;
    }
    // Lights first, so a triangle index below `light_triangles` is a light's.
    let mut merged = sphere_fit::Mesh::default();
    let mut owners: Vec<(usize, [f64; 3])> = Vec::new();
    let append = |merged: &mut sphere_fit::Mesh, mesh: sphere_fit::Mesh| {
        let base = merged.positions.len() as u32;
        merged.positions.extend(mesh.positions);
        merged
            .triangles
            .extend(mesh.triangles.iter().map(|tri| tri.map(|i| i + base)));
    };
    for (object, emission) in &lights {
        append(&mut merged, object.posed_mesh(t));
        owners.push((merged.triangles.len(), *emission));
    }
    let lights_only = RayScene::new(&merged);
    for object in scene.objects.iter().filter(|o| o.blocks()) {
        append(&mut merged, object.posed_mesh(t));
    }
    let with_blockers = RayScene::new(&merged);
    let diagonal = merged.bounds().map_or(1.0, |(lo, hi)| (hi - lo).length());
    let base = fibonacci_sphere(rays);
    let emission_of = |triangle: usize| owners.iter().find(|(end, _)| triangle < *end).map(|o| o.1);
    Some(
        points
            .par_iter()
            .enumerate()
            .map(|(k, (p, n))| {
                let traced = if receiver[k] {
                    &with_blockers
                } else {
                    &lights_only
                };
                let mut rng =
                    SplitMix64::new(seed ^ 0x11_6417 ^ (k as u64).wrapping_mul(0x9E37_79B9));
                let q = rng.quaternion();
                let turn = DMat3::from_quat(DQuat::from_xyzw(q[0], q[1], q[2], q[3]));
                let origin = *p + *n * (1e-4 * diagonal);
                let (mut sum, mut sum2) = ([0.0; 3], [0.0; 3]);
                for d in &base {
                    let w = turn * *d;
                    let cosine = n.dot(w);
                    if cosine <= 0.0 {
                        continue;
                    }
                    let Some(emission) = traced
                        .closest_hit(origin, w)
                        .and_then(|(_, tri)| emission_of(tri))
                    else {
                        continue;
                    };
                    for c in 0..3 {
                        let value = 4.0 * emission[c] * cosine;
                        sum[c] += value;
                        sum2[c] += value * value;
                    }
                }
                let count = rays as f64;
                let mean = sum.map(|s| s / count);
                let error = [0, 1, 2]
                    .map(|c| ((sum2[c] / count - mean[c] * mean[c]).max(0.0) / count).sqrt());
                (mean, error)
            })
            .collect(),
    )
}
