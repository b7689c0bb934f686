//! Object occlusion fields (Zhou et al. 2005): for points around a rigid object, the SH
//! projection of its visibility `V(w)` (1 where the object does not block), sampled on
//! concentric shells around its bounding sphere, each shell a cube-map grid of directions, in
//! the object's own frame.
//!
//! - Shell radii run geometrically from `0.2 R` to `8 R` (`R` the bounding radius), so the
//!   relative change of the field between shells, and with it the interpolation error, is
//!   even across the range.
//! - Lookup interpolates linearly in `ln r` between shells and bilinearly between the texel
//!   centers of the cube face the direction falls on (clamped at face edges).
//! - Defined everywhere: inside the innermost shell the innermost shell's value is used (the
//!   innermost shell already lies mostly inside the object, where everything is blocked);
//!   beyond the outermost shell, the outermost shell's.
//!
//! Source radiance fields of local lights use the same shells: the stored field is the
//! projection of the directions in which rays reach the light's shape (per unit radiance),
//! and the file keeps the light's RGB radiance beside it.

use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;
use sh_core::env::cube_direction;
use sh_core::{eval, num_coeffs, Real};
use sphere_fit::Mesh;

use crate::format::{Array, BakeFile, FormatError, Kind};
use crate::rays::{fibonacci_sphere, RayScene};

/// Revision of the sampling method; caches key on it, so a changed bake is never mistaken
/// for an old one (2: radiance fields sample the light's cone).
pub const BAKE_REVISION: u32 = 2;

/// How finely a field is sampled.
#[derive(Clone, Copy, Debug)]
pub struct OofParams {
    /// Shells from `inner` to `outer` radii.
    pub shells: usize,
    /// Texels along a cube face edge.
    pub face: usize,
    /// Rays per sample point.
    pub rays: usize,
    /// Innermost shell radius, in bounding radii.
    pub inner: f64,
    /// Outermost shell radius, in bounding radii.
    pub outer: f64,
}

impl Default for OofParams {
    fn default() -> Self {
        Self {
            shells: 16,
            face: 16,
            rays: 512,
            inner: 0.2,
            outer: 8.0,
        }
    }
}

/// A field sampled on shells: an object occlusion field (OCVs) or a source radiance field
/// (the SH radiance of a light source seen from each point, per unit radiance).
#[derive(Clone, Debug)]
pub struct ShellField {
    /// Occlusion or source radiance field.
    pub kind: Kind,
    /// For radiance fields: the light's RGB radiance (the stored field is per unit radiance).
    pub radiance: [f64; 3],
    /// SH order.
    pub order: usize,
    /// Center of the shells, object frame.
    pub center: DVec3,
    /// The object's bounding radius about `center`.
    pub radius: f64,
    /// Radius of every shell, innermost first.
    pub shell_radii: Vec<f64>,
    /// Texels along a cube face edge.
    pub face: usize,
    /// `shells x 6 x face x face` OCVs of `order^2` coefficients.
    pub ocv: Vec<f32>,
}

/// The geometry of a shell field's samples: geometric shells from `first` to `last` about
/// `center`, each `6 x face x face` texels of `order^2` coefficients, `stride` values apart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShellLayout {
    /// SH order.
    pub order: usize,
    /// Center of the shells.
    pub center: [f64; 3],
    /// Innermost shell radius.
    pub first: f64,
    /// Outermost shell radius.
    pub last: f64,
    /// Shells (at least two).
    pub shells: usize,
    /// Texels along a cube face edge.
    pub face: usize,
    /// Values from one texel's coefficients to the next's, at least `order^2` (a
    /// [`ShellField`]'s own samples are packed; the runtime pads them for the GPU's
    /// four-word reads).
    pub stride: usize,
}

impl ShellLayout {
    /// Values the samples take: `shells x 6 x face x face` texels of `stride`.
    pub fn values(&self) -> usize {
        self.shells * 6 * self.face * self.face * self.stride
    }
}

/// The interpolated field at `p` (object frame) into `out[..order^2]`: linear in `ln r`
/// between shells (clamped to the first and last), bilinear between texel centers of the
/// face `p`'s direction falls on. Generic so the runtime's f32 kernels run this same code.
pub fn shell_lookup<T: Real>(layout: &ShellLayout, ocv: &[f32], p: [T; 3], out: &mut [T]) {
    let n = num_coeffs(layout.order);
    let offset = [0, 1, 2].map(|k| p[k].to_f64() - layout.center[k]);
    let d = DVec3::from_array(offset);
    let r = d.length();
    let dir = d.try_normalize().unwrap_or(DVec3::Z);
    let (shells, first, last) = (layout.shells, layout.first, layout.last);
    let x = if r <= first {
        0.0
    } else if r >= last {
        (shells - 1) as f64
    } else {
        (r / first).ln() / (last / first).ln() * (shells - 1) as f64
    };
    let k = (x as usize).min(shells - 2);
    let wk = x - k as f64;
    let size = layout.face;
    let (face, u, v) = direction_texel(dir, size);
    let (i, j) = ((u as usize).min(size - 1), (v as usize).min(size - 1));
    let (i1, j1) = ((i + 1).min(size - 1), (j + 1).min(size - 1));
    let (fu, fv) = (u - i as f64, v - j as f64);
    out[..n].fill(T::ZERO);
    for (shell, ws) in [(k, 1.0 - wk), (k + 1, wk)] {
        for (ii, jj, w) in [
            (i, j, (1.0 - fu) * (1.0 - fv)),
            (i1, j, fu * (1.0 - fv)),
            (i, j1, (1.0 - fu) * fv),
            (i1, j1, fu * fv),
        ] {
            let weight = ws * w;
            if weight == 0.0 {
                continue;
            }
            let texel = ((shell * 6 + face) * size + jj) * size + ii;
            let weight = T::from_f64(weight);
            let at = texel * layout.stride;
            for (o, c) in out[..n].iter_mut().zip(&ocv[at..at + n]) {
                *o += weight * T::from_f64(*c as f64);
            }
        }
    }
}

/// The projection of the object's visibility seen from `p`, with `directions` rays.
pub fn direct_ocv(scene: &RayScene, order: usize, p: DVec3, directions: &[DVec3]) -> Vec<f64> {
    let n = num_coeffs(order);
    let mut out = vec![0.0; n];
    let mut basis = vec![0.0; n];
    let weight = 4.0 * std::f64::consts::PI / directions.len() as f64;
    for d in directions {
        if scene.occluded(p, *d, f64::INFINITY) {
            continue;
        }
        eval(order, [d.x, d.y, d.z], &mut basis);
        out.iter_mut()
            .zip(&basis)
            .for_each(|(o, y)| *o += weight * y);
    }
    out
}

/// What a field stores at `p`: the OCV, or for radiance fields the projection of the
/// directions whose rays hit the light's shape. Radiance fields sample only the cone that
/// holds the light's bounding sphere (`center`, `radius`) when `p` is outside it: a small
/// light covers few of a whole sphere's directions, and the cone puts every ray where the
/// light can be.
fn field_sample(
    scene: &RayScene,
    kind: Kind,
    order: usize,
    p: DVec3,
    directions: &[DVec3],
    bound: (DVec3, f64),
) -> Vec<f64> {
    if kind != Kind::RadianceField {
        return direct_ocv(scene, order, p, directions);
    }
    let (center, radius) = bound;
    let axis = center - p;
    let distance = axis.length();
    if distance <= radius * (1.0 + 1e-9) {
        let mut v = direct_ocv(scene, order, p, directions);
        v.iter_mut().for_each(|c| *c = -*c);
        v[0] += (4.0 * std::f64::consts::PI).sqrt();
        return v;
    }
    let cos_cone = (1.0 - (radius / distance).powi(2)).max(0.0).sqrt();
    let solid_angle = 2.0 * std::f64::consts::PI * (1.0 - cos_cone);
    let turn = glam::DQuat::from_rotation_arc(DVec3::Z, axis / distance);
    let n = num_coeffs(order);
    let (mut out, mut basis) = (vec![0.0; n], vec![0.0; n]);
    let weight = solid_angle / directions.len() as f64;
    for d in directions {
        // The Fibonacci set's z in [-1, 1] mapped onto the cone's cos theta in [cos_cone, 1].
        let z = 1.0 - (1.0 - d.z) / 2.0 * (1.0 - cos_cone);
        let ring = (d.x * d.x + d.y * d.y).sqrt();
        let r = (1.0 - z * z).max(0.0).sqrt();
        let (x, y) = if ring > 0.0 {
            (d.x / ring * r, d.y / ring * r)
        } else {
            (r, 0.0)
        };
        let w = turn * DVec3::new(x, y, z);
        if !scene.occluded(p, w, f64::INFINITY) {
            continue;
        }
        eval(order, [w.x, w.y, w.z], &mut basis);
        out.iter_mut()
            .zip(&basis)
            .for_each(|(o, y)| *o += weight * y);
    }
    out
}

/// Unit direction of texel `(i, j)` of cube `face`.
fn texel_direction(face: usize, i: usize, j: usize, size: usize) -> DVec3 {
    let s = -1.0 + (i as f64 + 0.5) * 2.0 / size as f64;
    let t = -1.0 + (j as f64 + 0.5) * 2.0 / size as f64;
    DVec3::from_array(cube_direction(face, s, t)).normalize()
}

/// Face and continuous texel coordinates of a direction (inverse of the cube convention).
fn direction_texel(d: DVec3, size: usize) -> (usize, f64, f64) {
    let a = d.abs();
    let (face, s, t) = if a.x >= a.y && a.x >= a.z {
        if d.x > 0.0 {
            (0, -d.z / a.x, -d.y / a.x)
        } else {
            (1, d.z / a.x, -d.y / a.x)
        }
    } else if a.y >= a.z {
        if d.y > 0.0 {
            (2, d.x / a.y, d.z / a.y)
        } else {
            (3, d.x / a.y, -d.z / a.y)
        }
    } else if d.z > 0.0 {
        (4, d.x / a.z, -d.y / a.z)
    } else {
        (5, -d.x / a.z, -d.y / a.z)
    };
    let to_texel = |u: f64| ((u + 1.0) / 2.0 * size as f64 - 0.5).clamp(0.0, size as f64 - 1.0);
    (face, to_texel(s), to_texel(t))
}

impl ShellField {
    /// Bakes the occlusion field of `mesh` (in its own frame).
    pub fn bake(mesh: &Mesh, order: usize, params: OofParams) -> (ShellField, BakeStats) {
        Self::bake_kind(mesh, order, params, Kind::OcclusionField, [0.0; 3])
    }

    /// Bakes the source radiance field of a light source whose shape is `mesh` and whose
    /// radiance is `radiance` (RGB): at each point, the projection of the directions whose
    /// rays reach the light, per unit radiance.
    pub fn bake_radiance(
        mesh: &Mesh,
        order: usize,
        params: OofParams,
        radiance: [f64; 3],
    ) -> (ShellField, BakeStats) {
        Self::bake_kind(mesh, order, params, Kind::RadianceField, radiance)
    }

    fn bake_kind(
        mesh: &Mesh,
        order: usize,
        params: OofParams,
        kind: Kind,
        radiance: [f64; 3],
    ) -> (ShellField, BakeStats) {
        let started = Instant::now();
        let (lo, hi) = mesh.bounds().expect("validated meshes are not empty");
        let center = (lo + hi) / 2.0;
        let radius = mesh
            .positions
            .iter()
            .map(|p| (*p - center).length())
            .fold(0.0, f64::max);
        let shells = params.shells.max(2);
        let shell_radii: Vec<f64> = (0..shells)
            .map(|k| {
                radius
                    * params.inner
                    * (params.outer / params.inner).powf(k as f64 / (shells - 1) as f64)
            })
            .collect();
        let scene = RayScene::new(mesh);
        let directions = fibonacci_sphere(params.rays);
        let f = params.face;
        let points: Vec<DVec3> = shell_radii
            .iter()
            .flat_map(|r| {
                (0..6).flat_map(move |face| {
                    (0..f).flat_map(move |j| {
                        (0..f).map(move |i| center + *r * texel_direction(face, i, j, f))
                    })
                })
            })
            .collect();
        let ocv: Vec<f32> = points
            .par_iter()
            .flat_map_iter(|p| {
                field_sample(&scene, kind, order, *p, &directions, (center, radius))
                    .into_iter()
                    .map(|c| c as f32)
            })
            .collect();
        let field = ShellField {
            kind,
            radiance,
            order,
            center,
            radius,
            shell_radii,
            face: f,
            ocv,
        };
        let rays = (points.len() * directions.len()) as u64;
        (
            field,
            BakeStats {
                rays,
                seconds: started.elapsed().as_secs_f64(),
            },
        )
    }

    /// Bytes of the OCV array.
    pub fn memory(&self) -> usize {
        self.ocv.len() * std::mem::size_of::<f32>()
    }

    /// The interpolated OCV at `p` (object frame).
    pub fn lookup(&self, p: DVec3) -> Vec<f64> {
        let mut out = vec![0.0; num_coeffs(self.order)];
        shell_lookup(&self.layout(), &self.ocv, p.to_array(), &mut out);
        out
    }

    /// Where the samples sit, for [`shell_lookup`].
    pub fn layout(&self) -> ShellLayout {
        ShellLayout {
            order: self.order,
            center: self.center.to_array(),
            first: self.shell_radii[0],
            last: self.shell_radii[self.shell_radii.len() - 1],
            shells: self.shell_radii.len(),
            face: self.face,
            stride: num_coeffs(self.order),
        }
    }

    /// The field as a file; `compact` stores the OCVs as f16 (half the size, about 3 decimal
    /// digits, well below the interpolation error).
    pub fn to_file(&self, source_hash: u64, error_estimate: f64, compact: bool) -> BakeFile {
        let ocv = if compact {
            Array::f16_from(&self.ocv)
        } else {
            Array::F32(self.ocv.clone())
        };
        BakeFile {
            kind: self.kind,
            order: self.order as u32,
            dims: [self.shell_radii.len() as u32, self.face as u32, 6, 0],
            source_hash,
            sections: vec![
                (
                    "center_radius".into(),
                    Array::F64(vec![
                        self.center.x,
                        self.center.y,
                        self.center.z,
                        self.radius,
                    ]),
                ),
                ("shell_radii".into(), Array::F64(self.shell_radii.clone())),
                ("ocv".into(), ocv),
                ("error_estimate".into(), Array::F64(vec![error_estimate])),
                ("radiance".into(), Array::F64(self.radiance.to_vec())),
            ],
        }
    }

    /// A field read from a baked file (kind, dimensions and section lengths checked).
    pub fn from_file(file: &BakeFile) -> Result<ShellField, FormatError> {
        let missing = |name: &str| FormatError::Malformed(format!("no '{name}' section"));
        let [shells, face, six, _] = file.dims.map(|d| d as usize);
        let order = file.order as usize;
        let cr = file
            .section("center_radius")
            .ok_or_else(|| missing("center_radius"))?
            .to_f64();
        let shell_radii = file
            .section("shell_radii")
            .ok_or_else(|| missing("shell_radii"))?
            .to_f64();
        let ocv = file.section("ocv").ok_or_else(|| missing("ocv"))?.to_f32();
        let expected = shells * 6 * face * face * num_coeffs(order);
        if six != 6
            || shells < 2
            || face == 0
            || cr.len() != 4
            || shell_radii.len() != shells
            || ocv.len() != expected
        {
            return Err(FormatError::Malformed(format!(
                "dimensions {:?} do not match the sections ({} radii, {} OCV values, {expected} expected)",
                file.dims,
                shell_radii.len(),
                ocv.len()
            )));
        }
        if shell_radii.windows(2).any(|w| !(w[0] > 0.0 && w[1] > w[0])) {
            return Err(FormatError::Malformed(
                "shell radii are not positive and increasing".into(),
            ));
        }
        let radiance = match file.section("radiance").map(|a| a.to_f64()) {
            Some(r) if r.len() == 3 => [r[0], r[1], r[2]],
            Some(_) => return Err(FormatError::Malformed("'radiance' needs 3 values".into())),
            None => [0.0; 3],
        };
        Ok(ShellField {
            kind: file.kind,
            radiance,
            order,
            center: DVec3::new(cr[0], cr[1], cr[2]),
            radius: cr[3],
            shell_radii,
            face,
            ocv,
        })
    }
}

/// Rays cast and time taken by a bake.
#[derive(Clone, Copy, Debug)]
pub struct BakeStats {
    /// Rays cast.
    pub rays: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// RMS L2 distance between the interpolated field and direct ray casts at `count` seeded
/// off-grid points between the innermost and outermost shells.
pub fn interpolation_error(
    field: &ShellField,
    mesh: &Mesh,
    count: usize,
    rays: usize,
    seed: u64,
) -> f64 {
    let scene = RayScene::new(mesh);
    let directions = fibonacci_sphere(rays);
    let mut rng = sh_core::sampling::SplitMix64::new(seed);
    let (first, last) = (
        field.shell_radii[0],
        field.shell_radii[field.shell_radii.len() - 1],
    );
    let points: Vec<DVec3> = (0..count)
        .map(|_| {
            let d = rng.direction();
            // Radii between 1.1 R and the outermost shell, log-uniform.
            let lo = (1.1 * field.radius).max(first);
            let r = lo * (last / lo).powf(rng.uniform());
            field.center + r * DVec3::from_array(d)
        })
        .collect();
    let total: f64 = points
        .par_iter()
        .map(|p| {
            let direct = field_sample(
                &scene,
                field.kind,
                field.order,
                *p,
                &directions,
                (field.center, field.radius),
            );
            field
                .lookup(*p)
                .iter()
                .zip(&direct)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
        })
        .sum();
    (total / count.max(1) as f64).sqrt()
}
