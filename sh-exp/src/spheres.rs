//! A receiver point and its sphere blockers: accumulated log visibility and its exp. The CPU
//! reference of what the runtime kernels do per vertex.

use sh_core::zonal::add_rotated_zonal;
use sh_core::{num_coeffs, Real};

use crate::methods::{exp, ExpMethod};
use crate::tables::{HasTables, SphereLogTable};

/// Adds `log` of every sphere's visibility seen from `point` into `out` (order `order`).
/// Spheres are `[cx, cy, cz, r]`. A sphere of radius `<= 0` blocks nothing; a point inside
/// (or on) a sphere's surface at distance `< r` is totally occluded by it (the floored log of
/// zero visibility); on the surface itself the sphere covers a hemisphere.
pub fn accumulate_log<T: HasTables>(
    order: usize,
    point: [T; 3],
    spheres: &[[T; 4]],
    out: &mut [T],
) {
    let n = num_coeffs(order);
    let out = &mut out[..n];
    out.fill(T::ZERO);
    let table = &T::tables(order).spheres;
    for s in spheres {
        let offset = [s[0] - point[0], s[1] - point[1], s[2] - point[2]];
        let dist = (offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]).sqrt();
        add_sphere_log(order, table, offset, dist, s[3], out);
    }
}

/// Adds the log visibility of one sphere of `radius` whose center is `offset` (at length
/// `dist`) from the point: nothing for `radius <= 0`, the floored log of total occlusion
/// inside, else the table's zonal log at `asin(radius / dist)` turned toward the center.
/// The per-pair step of [`accumulate_log`] and of the runtime's `accumulate_log` kernel.
#[inline]
pub fn add_sphere_log<T: Real>(
    order: usize,
    table: &SphereLogTable<T>,
    offset: [T; 3],
    dist: T,
    radius: T,
    out: &mut [T],
) {
    if radius <= T::ZERO {
        return;
    }
    if dist < radius {
        out[0] += table.inside_dc;
        return;
    }
    let theta = (radius / dist).min(T::ONE).acos();
    // asin(r/d) = pi/2 - acos(r/d); acos is the better-conditioned one near r = d.
    let theta = T::from_f64(std::f64::consts::FRAC_PI_2) - theta;
    let mut zonal = [T::ZERO; 8];
    table.lookup(theta, &mut zonal);
    let inv = T::ONE / dist;
    add_rotated_zonal(
        order,
        &zonal,
        [offset[0] * inv, offset[1] * inv, offset[2] * inv],
        out,
    );
}

/// The accumulated log and the visibility `exp(log)` by `method`.
pub fn sphere_visibility<T: HasTables>(
    order: usize,
    point: [T; 3],
    spheres: &[[T; 4]],
    method: ExpMethod,
) -> (Vec<T>, Vec<T>) {
    let n = num_coeffs(order);
    let mut log = vec![T::ZERO; n];
    accumulate_log(order, point, spheres, &mut log);
    let mut visibility = vec![T::ZERO; n];
    exp(order, &log, method, &mut visibility);
    (log, visibility)
}
