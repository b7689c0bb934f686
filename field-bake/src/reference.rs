//! Ground truth for error reports: the shadowed diffuse shading of receiver points in a posed
//! scene (meshes with transforms) by ray tracing, under either light:
//!
//! - [`ReferenceLight::Projected`]: the SH expansion `L(w) = sum_i L_i y_i(w)` (per RGB
//!   channel) the runtime shades with, so the reference differs from a PRT result only by
//!   visibility and integration: what the method controls. Directions: Fibonacci sets; a sun
//!   separated from the light is traced beside them as the radiance it took from the image.
//! - [`ReferenceLight::Image`]: the environment image itself (piecewise constant per texel),
//!   sampled by importance over its texels (`max(r, g, b)` times the texel's solid angle), so a
//!   small bright sun is found by every receiver: what the user sees, SH truncation included.
//!
//! Shading is `(1/pi) integral L(w) V(w) max(0, n.w) dw` (radiance of a white diffuse
//! surface). Every estimate is the mean of [`GROUPS`] independent groups of rays (each
//! Fibonacci set under its own random rotation, or each group of importance samples from its
//! own seed), and its standard error is the spread of the group means,
//! `sqrt(sum (m_k - m)^2 / (K (K - 1)))`: honest for stratified sets too, where the formula for
//! independent samples overstates the noise (it came out larger than the RMSE it qualified).

use std::f64::consts::{PI, TAU};

use glam::{DMat3, DMat4, DQuat, DVec3};
use rayon::prelude::*;
use sh_core::env::LatLongImage;
use sh_core::sampling::SplitMix64;
use sh_core::{eval, num_coeffs};
use sphere_fit::Mesh;

use crate::rays::{fibonacci_sphere, RayScene};

/// One receiver's reference shading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Outgoing radiance per channel.
    pub rgb: [f64; 3],
    /// One standard error per channel.
    pub standard_error: [f64; 3],
}

/// The posed scene, merged into one ray scene.
pub struct ReferenceScene {
    scene: RayScene,
    diagonal: f64,
}

impl ReferenceScene {
    /// `parts`: meshes with their object-to-world transforms.
    pub fn new(parts: &[(&Mesh, DMat4)]) -> Self {
        let mut merged = Mesh::default();
        for (mesh, transform) in parts {
            let base = merged.positions.len() as u32;
            merged.positions.extend(
                mesh.positions
                    .iter()
                    .map(|p| transform.transform_point3(*p)),
            );
            merged
                .triangles
                .extend(mesh.triangles.iter().map(|t| t.map(|i| i + base)));
        }
        let diagonal = merged.bounds().map_or(1.0, |(lo, hi)| (hi - lo).length());
        Self {
            scene: RayScene::new(&merged),
            diagonal,
        }
    }

    /// Shading of each `(point, unit normal)` under `light` with `rays` rays per point
    /// (split into [`GROUPS`] groups; at least one ray per group).
    pub fn shade(
        &self,
        light: &ReferenceLight,
        receivers: &[(DVec3, DVec3)],
        rays: usize,
        seed: u64,
    ) -> Vec<Shading> {
        shade_points(Some(self), light, receivers, rays, seed, self.diagonal)
    }
}

/// Unoccluded shading of each `(point, unit normal)` under `light`: what a point receives with
/// nothing in the way, by the same estimator as [`ReferenceScene::shade`].
pub fn shade_unoccluded(
    light: &ReferenceLight,
    receivers: &[(DVec3, DVec3)],
    rays: usize,
    seed: u64,
) -> Vec<Shading> {
    shade_points(None, light, receivers, rays, seed, 1.0)
}

/// Independent groups every estimate is split into (its standard error is their spread).
pub const GROUPS: usize = 8;

/// The light a reference traces.
pub enum ReferenceLight<'a> {
    /// SH coefficients: `order^2` RGB vectors, and the sun separated from them if any.
    Projected {
        /// SH order.
        order: usize,
        /// The coefficients.
        coeffs: &'a [[f64; 3]],
        /// The sun separated from them, as the radiance it took from the image: sampled
        /// by importance over it, beside the SH light.
        sun: Option<&'a ImageLight<'a>>,
    },
    /// The environment image, sampled by importance.
    Image(&'a ImageLight<'a>),
}

/// An environment image ready for importance sampling: the cumulative weights of its texels.
pub struct ImageLight<'a> {
    image: &'a LatLongImage,
    /// Cumulative `max(r, g, b) * solid angle` over texels in row-major order.
    cumulative: Vec<f64>,
}

impl<'a> ImageLight<'a> {
    /// Prepares `image` (lat-long, z up; see sh-core's `env`).
    pub fn new(image: &'a LatLongImage) -> Self {
        let (w, h) = (image.width, image.height);
        let mut total = 0.0;
        let cumulative = (0..w * h)
            .map(|k| {
                let p = image.pixels[k];
                let brightest = p[0].max(p[1]).max(p[2]).max(0.0) as f64;
                total += brightest * image.texel_solid_angle(k / w);
                total
            })
            .collect();
        Self { image, cumulative }
    }

    /// A direction drawn with density proportional to the texel weight (uniform in solid
    /// angle within the texel), and `L(w) / p(w)` per channel; `None` for a black image.
    fn sample(&self, rng: &mut SplitMix64) -> Option<(DVec3, [f64; 3])> {
        let total = *self.cumulative.last()?;
        if total <= 0.0 {
            return None;
        }
        let target = rng.uniform() * total;
        let k = self
            .cumulative
            .partition_point(|&c| c <= target)
            .min(self.cumulative.len() - 1);
        let (w, h) = (self.image.width, self.image.height);
        let (i, j) = (k % w, k / w);
        let top = (PI * j as f64 / h as f64).cos();
        let bottom = (PI * (j + 1) as f64 / h as f64).cos();
        let z = top + (bottom - top) * rng.uniform();
        let phi = TAU * (i as f64 + rng.uniform()) / w as f64;
        let r = (1.0 - z * z).max(0.0).sqrt();
        let p = self.image.pixels[k];
        let brightest = p[0].max(p[1]).max(p[2]) as f64;
        // p(w) = (brightest * solid angle / total) / solid angle.
        let scale = total / brightest;
        Some((
            DVec3::new(r * phi.cos(), r * phi.sin(), z),
            [0, 1, 2].map(|c| p[c].max(0.0) as f64 * scale),
        ))
    }
}

fn shade_points(
    scene: Option<&ReferenceScene>,
    light: &ReferenceLight,
    receivers: &[(DVec3, DVec3)],
    rays: usize,
    seed: u64,
    diagonal: f64,
) -> Vec<Shading> {
    let per_group = rays.div_ceil(GROUPS).max(1);
    let base = fibonacci_sphere(per_group);
    let offset = 1e-4 * diagonal;
    receivers
        .par_iter()
        .enumerate()
        .map(|(k, (p, normal))| {
            let mut rng = SplitMix64::new(seed ^ (k as u64).wrapping_mul(0x2545_F491));
            let origin = *p + *normal * offset;
            let visible =
                |w: DVec3| scene.is_none_or(|s| !s.scene.occluded(origin, w, f64::INFINITY));
            let means: Vec<[f64; 3]> = (0..GROUPS)
                .map(|_| match light {
                    ReferenceLight::Projected { order, coeffs, sun } => {
                        let mut mean =
                            projected_group(*order, coeffs, &base, *normal, &mut rng, &visible);
                        if let Some(sun) = sun {
                            let traced = image_group(sun, per_group, *normal, &mut rng, &visible);
                            for (m, t) in mean.iter_mut().zip(traced) {
                                *m += t;
                            }
                        }
                        mean
                    }
                    ReferenceLight::Image(image) => {
                        image_group(image, per_group, *normal, &mut rng, &visible)
                    }
                })
                .collect();
            group_estimate(&means)
        })
        .collect()
}

/// The estimate from independent group means: their mean, and its standard error
/// `sqrt(sum (m_k - m)^2 / (K (K - 1)))` per channel.
pub fn group_estimate(means: &[[f64; 3]]) -> Shading {
    let groups = means.len() as f64;
    let rgb = [0, 1, 2].map(|c| means.iter().map(|m| m[c]).sum::<f64>() / groups);
    let standard_error = [0, 1, 2].map(|c| {
        let spread: f64 = means.iter().map(|m| (m[c] - rgb[c]).powi(2)).sum();
        (spread / (groups * (groups - 1.0)).max(1.0)).sqrt()
    });
    Shading {
        rgb,
        standard_error,
    }
}

/// One group under the SH light: the Fibonacci set `base` under a random rotation.
fn projected_group(
    order: usize,
    coeffs: &[[f64; 3]],
    base: &[DVec3],
    normal: DVec3,
    rng: &mut SplitMix64,
    visible: &impl Fn(DVec3) -> bool,
) -> [f64; 3] {
    let n = num_coeffs(order);
    assert_eq!(coeffs.len(), n, "light coefficients of order {order}");
    let q = rng.quaternion();
    let turn = DMat3::from_quat(DQuat::from_xyzw(q[0], q[1], q[2], q[3]));
    let mut basis = vec![0.0; n];
    let mut sum = [0.0; 3];
    for d in base {
        let w = turn * *d;
        let cosine = normal.dot(w);
        if cosine <= 0.0 || !visible(w) {
            continue;
        }
        eval(order, [w.x, w.y, w.z], &mut basis);
        for c in 0..3 {
            let radiance: f64 = coeffs.iter().zip(&basis).map(|(l, y)| l[c] * y).sum();
            // Estimator of (1/pi) integral over the sphere: 4 pi / pi * f.
            sum[c] += 4.0 * radiance * cosine;
        }
    }
    sum.map(|s| s / base.len() as f64)
}

/// One group under the image: `count` importance samples.
fn image_group(
    image: &ImageLight,
    count: usize,
    normal: DVec3,
    rng: &mut SplitMix64,
    visible: &impl Fn(DVec3) -> bool,
) -> [f64; 3] {
    let mut sum = [0.0; 3];
    for _ in 0..count {
        let Some((w, weighted)) = image.sample(rng) else {
            return [0.0; 3];
        };
        let cosine = normal.dot(w);
        if cosine <= 0.0 || !visible(w) {
            continue;
        }
        for c in 0..3 {
            sum[c] += weighted[c] * cosine / PI;
        }
    }
    sum.map(|s| s / count as f64)
}
