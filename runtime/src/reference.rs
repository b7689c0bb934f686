//! Ray-traced ground truth for a frame: the same receiver vertices, posed in f64, shaded by
//! field-bake's reference (rays against the blockers' true meshes, not their spheres) under
//! the same SH light (and the radiance the separated sun took from the image, traced beside
//! it), so the error measures visibility alone; and, on request
//! ([`Lights::ProjectedAndFull`]), under the environment image itself, so the error also
//! holds the SH truncation of the light: what the user sees.
//!
//! Blocking geometry is every object with a blocker (spheres or a field); objects without one cast no shadow in
//! the pipeline and none here. Non-receivers get the closed-form unshadowed value (under the
//! full light: the traced unoccluded value). Receiver vertices buried inside a blocker's
//! closed mesh (where a character's parts overlap) are invisible and totally occluded for
//! rays, so error statistics leave them out and count them.
//!
//! Local lights: each ray from a receiver that first hits a light's mesh (blockers and
//! lights traced together) adds that light's radiance; for non-receivers only the lights are
//! traced (they are unshadowed in the pipeline too). Lights' own vertices show their emission.
//!
//! Standard errors are the spread of [`field_bake::reference::GROUPS`] independent groups of
//! rays (see field-bake's reference), honest for the stratified direction sets.

use std::time::Instant;

use field_bake::rays::{fibonacci_sphere, RayScene};
use field_bake::reference::{
    group_estimate, shade_unoccluded, ImageLight, ReferenceLight, ReferenceScene, Shading, GROUPS,
};
use glam::{DMat3, DQuat, DVec3};
use rayon::prelude::*;
use scene::Scene;
use sh_core::sampling::SplitMix64;
use sphere_fit::SurfaceQuery;

/// Which lights a reference traces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lights {
    /// The SH-projected light only (visibility error alone).
    Projected,
    /// Also the environment image (twice the rays' cost).
    ProjectedAndFull,
}

/// Traced radiance per vertex under one light, with its standard error.
pub struct Traced {
    /// Outgoing radiance per vertex.
    pub radiance: Vec<[f64; 3]>,
    /// One standard error per channel of the ray estimate.
    pub standard_error: Vec<[f64; 3]>,
}

/// Reference radiance per vertex (all objects, object order).
pub struct ReferenceFrame {
    /// Traced outgoing radiance per vertex under the SH-projected light.
    pub radiance: Vec<[f64; 3]>,
    /// One standard error per channel of the ray estimate.
    pub standard_error: Vec<[f64; 3]>,
    /// The same under the full environment image, when asked for.
    pub full: Option<Traced>,
    /// Whether each vertex receives shadows.
    pub receiver: Vec<bool>,
    /// Whether each vertex lies inside another object (no light reaches it; left out of errors).
    pub buried: Vec<bool>,
    /// Wall-clock seconds of the ray tracing.
    pub seconds: f64,
}

/// Traces `rays` directions per receiver vertex of frame `frame` at the scene's order, under
/// `lights`.
pub fn reference_frame(
    scene: &Scene,
    frame: usize,
    rays: usize,
    seed: u64,
    lights: Lights,
) -> ReferenceFrame {
    let start = Instant::now();
    let t = scene.time(frame);
    let order = scene.order;
    let coeffs = scene.light.coeffs(order);
    let sun = scene.light.sun.as_ref();
    let sun_image = scene.light.sun_image().map(ImageLight::new);
    let projected = ReferenceLight::Projected {
        order,
        coeffs,
        sun: sun_image.as_ref(),
    };
    // Only a full-light reference needs the image's sampling table.
    let image = (lights == Lights::ProjectedAndFull).then(|| ImageLight::new(&scene.light.image));
    let full_light = image.as_ref().map(ReferenceLight::Image);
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
        albedo.extend((0..object.mesh.positions.len()).map(|v| object.albedo.at(v)));
    }
    let unshadowed = |n: DVec3| -> [f64; 3] {
        let transfer = field_bake::transfer::unshadowed_closed_form(order, n);
        let sun = sun.map_or([0.0; 3], |s| s.irradiance_on(n.to_array()));
        [0, 1, 2].map(|c| {
            let sky: f64 = coeffs.iter().zip(&transfer).map(|(l, t)| l[c] * t).sum();
            sky + sun[c] / std::f64::consts::PI
        })
    };
    let mut projected_traced = Traced {
        radiance: points.iter().map(|(_, n)| unshadowed(*n)).collect(),
        standard_error: vec![[0.0; 3]; points.len()],
    };
    let mut full_traced = full_light.as_ref().map(|full_light| {
        // Unoccluded under the image: every vertex the blockers do not shade below.
        let open: Vec<usize> = (0..points.len())
            .filter(|&k| !receiver[k] || blockers.is_empty())
            .collect();
        let open_points: Vec<(DVec3, DVec3)> = open.iter().map(|&k| points[k]).collect();
        let mut traced = Traced {
            radiance: vec![[0.0; 3]; points.len()],
            standard_error: vec![[0.0; 3]; points.len()],
        };
        for (&k, s) in open.iter().zip(shade_unoccluded(
            full_light,
            &open_points,
            rays,
            seed ^ 0xF011,
        )) {
            traced.radiance[k] = s.rgb;
            traced.standard_error[k] = s.standard_error;
        }
        traced
    });
    let local = local_lights(scene, t, &points, &receiver, rays, seed);
    let mut buried = vec![false; points.len()];
    if !blockers.is_empty() {
        let parts: Vec<(&sphere_fit::Mesh, glam::DMat4)> = blockers
            .iter()
            .map(|m| (m, glam::DMat4::IDENTITY))
            .collect();
        let reference = ReferenceScene::new(&parts);
        let shaded_points: Vec<usize> = (0..points.len()).filter(|&k| receiver[k]).collect();
        let receivers: Vec<(DVec3, DVec3)> = shaded_points.iter().map(|&k| points[k]).collect();
        let store = |traced: &mut Traced, shading: Vec<Shading>| {
            for (&k, s) in shaded_points.iter().zip(shading) {
                traced.radiance[k] = s.rgb;
                traced.standard_error[k] = s.standard_error;
            }
        };
        store(
            &mut projected_traced,
            reference.shade(&projected, &receivers, rays, seed),
        );
        if let (Some(full), Some(full_light)) = (&mut full_traced, &full_light) {
            store(
                full,
                reference.shade(full_light, &receivers, rays, seed ^ 0xF011),
            );
        }
        let queries: Vec<SurfaceQuery> = blockers.iter().map(SurfaceQuery::new).collect();
        for &k in &shaded_points {
            let (p, n) = points[k];
            let probe = p + 1e-3 * n;
            buried[k] = queries.iter().any(|q| q.inside(probe));
        }
    }
    for traced in std::iter::once(&mut projected_traced).chain(full_traced.as_mut()) {
        finish(traced, scene, local.as_deref(), &albedo);
    }
    ReferenceFrame {
        radiance: projected_traced.radiance,
        standard_error: projected_traced.standard_error,
        full: full_traced,
        receiver,
        buried,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// Adds the local lights, applies albedo, and gives lights' own vertices their emission.
fn finish(
    traced: &mut Traced,
    scene: &Scene,
    local: Option<&[([f64; 3], [f64; 3])]>,
    albedo: &[[f64; 3]],
) {
    if let Some(local) = local {
        for ((r, e), (l, le)) in traced
            .radiance
            .iter_mut()
            .zip(&mut traced.standard_error)
            .zip(local)
        {
            for c in 0..3 {
                r[c] += l[c];
                e[c] = (e[c] * e[c] + le[c] * le[c]).sqrt();
            }
        }
    }
    for ((r, e), a) in traced
        .radiance
        .iter_mut()
        .zip(&mut traced.standard_error)
        .zip(albedo)
    {
        *r = [r[0] * a[0], r[1] * a[1], r[2] * a[2]];
        *e = [e[0] * a[0], e[1] * a[1], e[2] * a[2]];
    }
    let mut k = 0;
    for object in &scene.objects {
        let count = object.mesh.positions.len();
        if let Some(emission) = object.emission {
            traced.radiance[k..k + count].fill(emission);
            traced.standard_error[k..k + count].fill([0.0; 3]);
        }
        k += count;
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
    /// The RMSE net of the reference's noise: `sqrt(max(0, mse - mean(se^2)))`. The
    /// reference's error is independent of the pipeline's, so its variance adds to the mean
    /// square error; subtracting the estimated variance leaves an unbiased estimate of the
    /// pipeline's own mean square error.
    pub rmse_net: f64,
    /// Vertices compared.
    pub vertices: usize,
    /// Receivers left out as buried inside another object.
    pub buried: usize,
}

/// The error of `radiance` against `reference` (under the projected light) over its visible
/// receivers.
pub fn compare(radiance: &[[f32; 3]], reference: &ReferenceFrame) -> ErrorStats {
    compare_traced(
        radiance,
        &reference.radiance,
        &reference.standard_error,
        reference,
    )
}

/// The error of `radiance` against `reference` under the full light, when it was traced.
pub fn compare_full(radiance: &[[f32; 3]], reference: &ReferenceFrame) -> Option<ErrorStats> {
    let full = reference.full.as_ref()?;
    Some(compare_traced(
        radiance,
        &full.radiance,
        &full.standard_error,
        reference,
    ))
}

fn compare_traced(
    radiance: &[[f32; 3]],
    truth: &[[f64; 3]],
    standard_error: &[[f64; 3]],
    reference: &ReferenceFrame,
) -> ErrorStats {
    let (mut sum2, mut max, mut sum_ref, mut sum_se, mut sum_var, mut count, mut buried) =
        (0.0, 0.0f64, 0.0, 0.0, 0.0, 0usize, 0usize);
    for (k, (rgb, truth)) in radiance.iter().zip(truth).enumerate() {
        if !reference.receiver[k] {
            continue;
        }
        if reference.buried[k] {
            buried += 1;
            continue;
        }
        count += 1;
        for ((value, truth), se) in rgb.iter().zip(truth).zip(&standard_error[k]) {
            let e = *value as f64 - truth;
            sum2 += e * e;
            max = max.max(e.abs());
            sum_ref += truth;
            sum_se += se;
            sum_var += se * se;
        }
    }
    let samples = (3 * count).max(1) as f64;
    ErrorStats {
        rmse: (sum2 / samples).sqrt(),
        rmse_net: ((sum2 - sum_var) / samples).max(0.0).sqrt(),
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
    let per_group = rays.div_ceil(GROUPS).max(1);
    let base = fibonacci_sphere(per_group);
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
                let origin = *p + *n * (1e-4 * diagonal);
                // Independently rotated groups: the error is the spread of their means.
                let means: Vec<[f64; 3]> = (0..GROUPS)
                    .map(|_| {
                        let q = rng.quaternion();
                        let turn = DMat3::from_quat(DQuat::from_xyzw(q[0], q[1], q[2], q[3]));
                        let mut sum = [0.0; 3];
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
                                sum[c] += 4.0 * emission[c] * cosine;
                            }
                        }
                        sum.map(|s| s / per_group as f64)
                    })
                    .collect();
                let estimate = group_estimate(&means);
                (estimate.rgb, estimate.standard_error)
            })
            .collect(),
    )
}
