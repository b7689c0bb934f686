//! A receiver point and its sphere blockers: accumulated log visibility and its exp. The CPU
//! reference of what the runtime kernels do per vertex.

use sh_core::num_coeffs;
use sh_core::zonal::add_rotated_zonal;

use crate::methods::{exp, ExpMethod};
use crate::tables::HasTables;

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
    let mut zonal = [T::ZERO; 8];
    for s in spheres {
        let r = s[3];
        if r <= T::ZERO {
            continue;
        }
        let d = [s[0] - point[0], s[1] - point[1], s[2] - point[2]];
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if dist < r {
            out[0] += table.inside_dc;
            continue;
        }
        let theta = (r / dist).min(T::ONE).acos();
        // asin(r/d) = pi/2 - acos(r/d); acos is the better-conditioned one near r = d.
        let theta = T::from_f64(std::f64::consts::FRAC_PI_2) - theta;
        table.lookup(theta, &mut zonal);
        let inv = T::ONE / dist;
        add_rotated_zonal(order, &zonal, [d[0] * inv, d[1] * inv, d[2] * inv], out);
    }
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
