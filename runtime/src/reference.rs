//! Ray-traced ground truth for a frame: the same receiver vertices, posed in f64, shaded by
//! field-bake's reference (rays against the blockers' true meshes, not their spheres) under
//! the same SH light, so the error measures visibility alone.
//!
//! Blocking geometry is every object with a blocker (spheres or a field); objects without one cast no shadow in
//! the pipeline and none here. Non-receivers get the closed-form unshadowed value. Receiver
//! vertices buried inside a blocker's closed mesh (where a character's parts overlap) are
//! invisible and totally occluded for rays, so error statistics leave them out and count them.

use std::time::Instant;

use glam::DVec3;
use scene::Scene;
use sphere_fit::SurfaceQuery;

/// Reference radiance per vertex (all objects, object order).
pub struct ReferenceFrame {
    pub radiance: Vec<[f64; 3]>,
    /// One standard error per channel of the ray estimate.
    pub standard_error: Vec<[f64; 3]>,
    pub receiver: Vec<bool>,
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
    for (r, a) in radiance.iter_mut().zip(&albedo) {
        *r = [r[0] * a[0], r[1] * a[1], r[2] * a[2]];
    }
    for (e, a) in standard_error.iter_mut().zip(&albedo) {
        *e = [e[0] * a[0], e[1] * a[1], e[2] * a[2]];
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
    pub rmse: f64,
    pub max: f64,
    /// Mean reference radiance over the same vertices and channels (for relative figures).
    pub mean_reference: f64,
    /// Mean standard error of the reference's ray estimate.
    pub mean_standard_error: f64,
    pub vertices: usize,
    pub buried: usize,
}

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
