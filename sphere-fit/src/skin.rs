//! Binding spheres to a skeleton so a sphere set follows a skinned character: each sphere
//! takes the bone weights of the mesh vertices it covers (weighted toward its center), and its
//! center is then skinned like a vertex (linear-blend skinning).

use glam::{DMat4, DVec3};

use crate::fit::Sphere;
use crate::{FitError, Mesh};

/// At most this many bones per sphere.
pub const MAX_INFLUENCES: usize = 4;

/// A sphere's bones and their weights (summing to 1), strongest first.
#[derive(Clone, Debug, PartialEq)]
pub struct Binding {
    /// `(bone, weight)`, strongest first.
    pub bones: Vec<(u32, f64)>,
}

/// Binds each sphere to the bones of the vertices within 1.5 radii of its center (or, if none,
/// the nearest vertex), each vertex weighted by `1 - d / (1.5 r)`.
/// `weights[v]` lists `(bone, weight)` for vertex `v` of `mesh`.
pub fn bind(
    mesh: &Mesh,
    weights: &[Vec<(u32, f64)>],
    spheres: &[Sphere],
) -> Result<Vec<Binding>, FitError> {
    if weights.len() != mesh.positions.len() {
        return Err(FitError::Parameters(format!(
            "{} vertex weight lists for {} vertices",
            weights.len(),
            mesh.positions.len()
        )));
    }
    if let Some(v) = weights
        .iter()
        .position(|w| w.iter().any(|(_, x)| !x.is_finite() || *x < 0.0))
    {
        return Err(FitError::Parameters(format!(
            "vertex {v} has a negative or non-finite bone weight"
        )));
    }
    Ok(spheres
        .iter()
        .map(|s| {
            let reach = 1.5 * s.radius;
            let mut totals: Vec<(u32, f64)> = Vec::new();
            let mut add = |v: usize, scale: f64| {
                for &(bone, w) in &weights[v] {
                    match totals.iter_mut().find(|(b, _)| *b == bone) {
                        Some(entry) => entry.1 += w * scale,
                        None => totals.push((bone, w * scale)),
                    }
                }
            };
            let mut any = false;
            for (v, p) in mesh.positions.iter().enumerate() {
                let d = (*p - s.center).length();
                if d < reach {
                    add(v, 1.0 - d / reach);
                    any = true;
                }
            }
            if !any {
                let nearest = (0..mesh.positions.len())
                    .min_by(|&a, &b| {
                        (mesh.positions[a] - s.center)
                            .length()
                            .total_cmp(&(mesh.positions[b] - s.center).length())
                    })
                    .unwrap();
                add(nearest, 1.0);
            }
            totals.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            totals.truncate(MAX_INFLUENCES);
            let sum: f64 = totals.iter().map(|(_, w)| w).sum();
            if sum > 0.0 {
                totals.iter_mut().for_each(|(_, w)| *w /= sum);
            }
            Binding { bones: totals }
        })
        .collect())
}

/// The spheres posed by bone matrices (rest pose to posed, per bone): centers by linear-blend
/// skinning, radii scaled by the blended matrices' mean axis scale.
pub fn pose(rest: &[Sphere], bindings: &[Binding], bones: &[DMat4]) -> Vec<Sphere> {
    rest.iter()
        .zip(bindings)
        .map(|(s, binding)| {
            if binding.bones.is_empty() {
                return *s;
            }
            let mut center = DVec3::ZERO;
            let mut scale = 0.0;
            for &(bone, w) in &binding.bones {
                let m = bones[bone as usize];
                center += w * m.transform_point3(s.center);
                scale += w
                    * (m.x_axis.truncate().length()
                        + m.y_axis.truncate().length()
                        + m.z_axis.truncate().length())
                    / 3.0;
            }
            Sphere {
                center,
                radius: s.radius * scale,
            }
        })
        .collect()
}

/// Fits a rigged mesh part by part: triangles go to the bone with most weight over their
/// corners, and each part gets spheres in proportion to its elongation (longest over
/// shortest side of its bounding box; at least one). A single fit over the whole body puts
/// its spheres where the volume is (the torso) and leaves thin limbs uncovered, so their
/// shadows would not follow their bones.
pub fn fit_per_bone(
    mesh: &Mesh,
    weights: &[Vec<(u32, f64)>],
    bones: usize,
    count: usize,
    method: crate::Method,
    params: crate::FitParams,
) -> Result<Vec<Sphere>, FitError> {
    let mut parts: Vec<Vec<[u32; 3]>> = vec![Vec::new(); bones];
    for t in &mesh.triangles {
        let mut totals = vec![0.0; bones];
        for &v in t {
            for &(b, w) in &weights[v as usize] {
                totals[b as usize] += w;
            }
        }
        let best = (0..bones)
            .max_by(|&a, &b| totals[a].total_cmp(&totals[b]))
            .unwrap_or(0);
        parts[best].push(*t);
    }
    let parts: Vec<Mesh> = parts
        .into_iter()
        .filter(|p| p.len() >= 4)
        .map(|triangles| {
            let mut remap = std::collections::HashMap::new();
            let mut positions = Vec::new();
            let triangles = triangles
                .iter()
                .map(|t| {
                    t.map(|v| {
                        *remap.entry(v).or_insert_with(|| {
                            positions.push(mesh.positions[v as usize]);
                            positions.len() as u32 - 1
                        })
                    })
                })
                .collect();
            Mesh {
                positions,
                triangles,
            }
        })
        .collect();
    if parts.is_empty() || count < parts.len() {
        return crate::fit(mesh, count, method, params);
    }
    let elongation: Vec<f64> = parts
        .iter()
        .map(|p| {
            let (lo, hi) = p.bounds().expect("a part has vertices");
            let side = hi - lo;
            side.max_element()
                / side
                    .min_element()
                    .max(1e-9 * side.max_element())
                    .max(1e-300)
        })
        .collect();
    let total: f64 = elongation.iter().sum();
    // Largest remainder, at least one sphere per part.
    let spare = (count - parts.len()) as f64;
    let shares: Vec<f64> = elongation.iter().map(|e| spare * e / total).collect();
    let mut counts: Vec<usize> = shares.iter().map(|s| 1 + s.floor() as usize).collect();
    let mut order: Vec<usize> = (0..parts.len()).collect();
    order.sort_by(|&a, &b| {
        (shares[b] - shares[b].floor()).total_cmp(&(shares[a] - shares[a].floor()))
    });
    let assigned: usize = counts.iter().sum();
    for &k in order.iter().take(count - assigned) {
        counts[k] += 1;
    }
    let mut spheres = Vec::with_capacity(count);
    for (part, n) in parts.iter().zip(counts) {
        spheres.extend(crate::fit(part, n, method, params)?);
    }
    Ok(spheres)
}
