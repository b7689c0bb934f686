//! Static PRT transfer per vertex (Sloan 2002):
//! `T_i = (1/pi) integral y_i(w) V(w) max(0, n.w) dw`, so a diffuse vertex shades as
//! `albedo * sum_i L_i T_i` under light coefficients `L`.
//!
//! Unshadowed, shadowed (visibility by ray casts against the mesh itself) and interreflected
//! (plus `k` diffuse bounces) transfer. The integral is a quasi-Monte-Carlo sum over a Fibonacci set of directions, turned by a
//! seeded random rotation per vertex so that neighbouring vertices do not share their
//! sampling pattern. Unshadowed transfer is computed the same way (V = 1), so comparing it
//! with the closed form (the clamped cosine lobe rotated to the normal) measures the
//! integration error of the bake: that is the error estimate stored in the file.

use std::time::Instant;

use glam::{DMat3, DQuat, DVec3};
use rayon::prelude::*;
use sh_core::sampling::SplitMix64;
use sh_core::zonal::{clamped_cosine, rotate_zonal_to};
use sh_core::{eval, num_coeffs};
use sphere_fit::Mesh;

use crate::format::{Array, BakeFile, Kind};
use crate::rays::{fibonacci_sphere, RayScene};

/// Which transfer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TransferKind {
    /// Cosine only, no visibility.
    Unshadowed,
    /// With visibility by ray casting against the mesh itself.
    Shadowed,
    /// Shadowed plus `bounces` diffuse interreflections off the mesh with `albedo`: each
    /// blocked direction brings the previous bounce's transfer, interpolated at the hit,
    /// times the albedo (Sloan 2002); back faces reflect nothing.
    Interreflected {
        /// Diffuse bounces.
        bounces: usize,
        /// Albedo of the mesh for the bounces.
        albedo: f64,
    },
}

/// A finished bake with its statistics.
pub struct TransferBake {
    /// SH order.
    pub order: usize,
    /// Unshadowed, shadowed or interreflected.
    pub kind: TransferKind,
    /// Directions integrated per vertex.
    pub directions: usize,
    /// Area-weighted vertex normals used.
    pub normals: Vec<DVec3>,
    /// `vertices x order^2`, row per vertex.
    pub transfer: Vec<f64>,
    /// RMS over vertices of the unshadowed estimate's L2 distance to the closed form.
    pub error_estimate: f64,
    /// Rays cast.
    pub rays: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// A blocked direction of a vertex: where it hit and its quadrature weight.
struct Hit {
    triangle: usize,
    bary: [f64; 3],
    weight: f64,
}

/// Barycentric coordinates of `p` (on or near the triangle's plane).
fn barycentric(p: DVec3, [a, b, c]: [DVec3; 3]) -> [f64; 3] {
    let (v0, v1, v2) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (v0.dot(v0), v0.dot(v1), v1.dot(v1));
    let (d20, d21) = (v2.dot(v0), v2.dot(v1));
    let denom = d00 * d11 - d01 * d01;
    if denom.abs() < f64::MIN_POSITIVE {
        return [1.0 / 3.0; 3];
    }
    let v = ((d11 * d20 - d01 * d21) / denom).clamp(0.0, 1.0);
    let w = ((d00 * d21 - d01 * d20) / denom).clamp(0.0, 1.0 - v);
    [1.0 - v - w, v, w]
}

/// The closed-form unshadowed transfer at normal `n`: `(1/pi) max(0, n.w)` projected.
pub fn unshadowed_closed_form(order: usize, n: DVec3) -> Vec<f64> {
    let lobe: Vec<f64> = clamped_cosine(order)
        .iter()
        .map(|v| v / std::f64::consts::PI)
        .collect();
    let mut out = vec![0.0; num_coeffs(order)];
    rotate_zonal_to(order, &lobe, [n.x, n.y, n.z], &mut out);
    out
}

/// Bakes transfer for every vertex of `mesh` with `directions` samples over the sphere
/// (about half of them in each vertex's hemisphere).
pub fn bake_transfer(
    mesh: &Mesh,
    order: usize,
    kind: TransferKind,
    directions: usize,
    seed: u64,
) -> TransferBake {
    let started = Instant::now();
    let n = num_coeffs(order);
    let normals = mesh.vertex_normals();
    let base = fibonacci_sphere(directions);
    let scene = (kind != TransferKind::Unshadowed).then(|| RayScene::new(mesh));
    let collect_hits = matches!(kind, TransferKind::Interreflected { .. });
    let diagonal = mesh.bounds().map_or(1.0, |(lo, hi)| (hi - lo).length());
    let offset = 1e-4 * diagonal;
    let weight = 4.0 * std::f64::consts::PI / directions as f64 / std::f64::consts::PI;
    let per_vertex: Vec<(Vec<f64>, f64, u64, Vec<Hit>)> = (0..mesh.positions.len())
        .into_par_iter()
        .map(|v| {
            let mut rng = SplitMix64::new(seed ^ (v as u64).wrapping_mul(0x9E37_79B9));
            let q = rng.quaternion();
            let turn = DMat3::from_quat(DQuat::from_xyzw(q[0], q[1], q[2], q[3]));
            let (p, normal) = (mesh.positions[v], normals[v]);
            let origin = p + normal * offset;
            let mut basis = vec![0.0; n];
            let (mut shadowed, mut unshadowed) = (vec![0.0; n], vec![0.0; n]);
            let mut rays = 0u64;
            let mut hits = Vec::new();
            for d in &base {
                let w = turn * *d;
                let cosine = normal.dot(w);
                if cosine <= 0.0 {
                    continue;
                }
                eval(order, [w.x, w.y, w.z], &mut basis);
                let visible = match &scene {
                    Some(scene) if collect_hits => {
                        rays += 1;
                        match scene.closest_hit(origin, w) {
                            Some((t, triangle)) => {
                                let corners = mesh.corners(triangle);
                                let facing = (corners[1] - corners[0])
                                    .cross(corners[2] - corners[0])
                                    .dot(w)
                                    < 0.0;
                                if facing {
                                    let q = origin + w * t;
                                    hits.push(Hit {
                                        triangle,
                                        bary: barycentric(q, corners),
                                        weight: weight * cosine,
                                    });
                                }
                                false
                            }
                            None => true,
                        }
                    }
                    Some(scene) => {
                        rays += 1;
                        !scene.occluded(origin, w, f64::INFINITY)
                    }
                    None => true,
                };
                for i in 0..n {
                    let term = weight * cosine * basis[i];
                    unshadowed[i] += term;
                    if visible {
                        shadowed[i] += term;
                    }
                }
            }
            let exact = unshadowed_closed_form(order, normal);
            let error2: f64 = unshadowed
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            (shadowed, error2, rays, hits)
        })
        .collect();
    let vertices = per_vertex.len().max(1) as f64;
    let error_estimate = (per_vertex.iter().map(|(_, e, _, _)| e).sum::<f64>() / vertices).sqrt();
    let rays = per_vertex.iter().map(|(_, _, r, _)| r).sum();
    let (direct, hits): (Vec<Vec<f64>>, Vec<Vec<Hit>>) =
        per_vertex.into_iter().map(|(t, _, _, h)| (t, h)).unzip();
    let mut transfer: Vec<f64> = direct.into_iter().flatten().collect();
    if let TransferKind::Interreflected { bounces, albedo } = kind {
        let mut previous = transfer.clone();
        for _ in 0..bounces {
            let bounce: Vec<f64> = hits
                .par_iter()
                .flat_map_iter(|vertex_hits| {
                    let mut out = vec![0.0; n];
                    for h in vertex_hits {
                        let tri = mesh.triangles[h.triangle];
                        for (corner, b) in tri.iter().zip(h.bary) {
                            let source =
                                &previous[*corner as usize * n..(*corner as usize + 1) * n];
                            let scale = albedo * h.weight * b;
                            out.iter_mut()
                                .zip(source)
                                .for_each(|(o, s)| *o += scale * s);
                        }
                    }
                    out
                })
                .collect();
            transfer.iter_mut().zip(&bounce).for_each(|(t, b)| *t += b);
            previous = bounce;
        }
    }
    TransferBake {
        order,
        kind,
        directions,
        normals,
        transfer,
        error_estimate,
        rays,
        seconds: started.elapsed().as_secs_f64(),
    }
}

impl TransferBake {
    /// The bake as a file: positions, normals and transfer in f32 (the runtime's precision),
    /// the error estimate and sample count in f64.
    pub fn to_file(&self, mesh: &Mesh, source_hash: u64) -> BakeFile {
        let flat = |v: &[DVec3]| {
            Array::F32(
                v.iter()
                    .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
                    .collect(),
            )
        };
        BakeFile {
            kind: Kind::Transfer,
            order: self.order as u32,
            dims: [mesh.positions.len() as u32, 0, 0, 0],
            source_hash,
            sections: vec![
                ("positions".into(), flat(&mesh.positions)),
                ("normals".into(), flat(&self.normals)),
                (
                    "transfer".into(),
                    Array::F32(self.transfer.iter().map(|&t| t as f32).collect()),
                ),
                (
                    "error_estimate".into(),
                    Array::F64(vec![self.error_estimate]),
                ),
                (
                    "directions".into(),
                    Array::F64(vec![self.directions as f64]),
                ),
                (
                    "shadowed".into(),
                    Array::F64(vec![f64::from(u8::from(
                        self.kind == TransferKind::Shadowed,
                    ))]),
                ),
            ],
        }
    }
}
