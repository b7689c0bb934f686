//! Ground truth for error reports: the shadowed diffuse shading of receiver points in a posed
//! scene (meshes with transforms) under an environment light given as SH coefficients, by
//! ray tracing `N` rays per point.
//!
//! The light is the SH expansion `L(w) = sum_i L_i y_i(w)` (per RGB channel), so the
//! reference differs from a PRT result only by visibility and integration, never by light
//! band-limiting. Shading is `(1/pi) integral L(w) V(w) max(0, n.w) dw` (radiance of a white
//! diffuse surface); each point reports the standard error of its estimate, computed as for
//! independent samples: the Fibonacci directions used are stratified, so the true error is
//! smaller than stated.

use glam::{DMat3, DMat4, DQuat, DVec3};
use rayon::prelude::*;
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

    /// Shading of each `(point, unit normal)` under `light` (`order^2` RGB coefficients) with
    /// `rays` directions over the sphere per point.
    pub fn shade(
        &self,
        order: usize,
        light: &[[f64; 3]],
        receivers: &[(DVec3, DVec3)],
        rays: usize,
        seed: u64,
    ) -> Vec<Shading> {
        let n = num_coeffs(order);
        assert_eq!(light.len(), n, "light coefficients of order {order}");
        let base = fibonacci_sphere(rays);
        let offset = 1e-4 * self.diagonal;
        receivers
            .par_iter()
            .enumerate()
            .map(|(k, (p, normal))| {
                let mut rng = SplitMix64::new(seed ^ (k as u64).wrapping_mul(0x2545_F491));
                let q = rng.quaternion();
                let turn = DMat3::from_quat(DQuat::from_xyzw(q[0], q[1], q[2], q[3]));
                let origin = *p + *normal * offset;
                let mut basis = vec![0.0; n];
                let (mut sum, mut sum2) = ([0.0; 3], [0.0; 3]);
                for d in &base {
                    let w = turn * *d;
                    let cosine = normal.dot(w);
                    if cosine <= 0.0 || self.scene.occluded(origin, w, f64::INFINITY) {
                        continue;
                    }
                    eval(order, [w.x, w.y, w.z], &mut basis);
                    for c in 0..3 {
                        let radiance: f64 = light.iter().zip(&basis).map(|(l, y)| l[c] * y).sum();
                        // Estimator of (1/pi) integral over the sphere: 4 pi / pi * f.
                        let value = 4.0 * radiance * cosine;
                        sum[c] += value;
                        sum2[c] += value * value;
                    }
                }
                let count = rays as f64;
                let rgb = sum.map(|s| s / count);
                let standard_error = [0, 1, 2]
                    .map(|c| ((sum2[c] / count - rgb[c] * rgb[c]).max(0.0) / count).sqrt());
                Shading {
                    rgb,
                    standard_error,
                }
            })
            .collect()
    }
}
