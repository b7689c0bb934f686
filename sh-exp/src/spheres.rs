//! A receiver point and its sphere blockers: accumulated log visibility and its exp. The CPU
//! reference of what the runtime kernels do per vertex.

use sh_core::zonal::add_rotated_zonal;
use sh_core::{num_coeffs, Real};

use crate::methods::{exp, ExpMethod};
use crate::overlap::{Cap, CapList, Overlap};
use crate::tables::{HasTables, SphereLogTable};

/// Adds `log` of every sphere's visibility seen from `point` into `out` (order `order`), with
/// overlapping caps treated by `overlap`. Spheres are `[cx, cy, cz, r]`. A sphere of radius
/// `<= 0` blocks nothing; a point inside (or on) a sphere's surface at distance `< r` is totally
/// occluded by it (the floored log of zero visibility); on the surface itself the sphere
/// covers a hemisphere.
pub fn accumulate_log<T: HasTables>(
    order: usize,
    point: [T; 3],
    spheres: &[[T; 4]],
    overlap: Overlap,
    out: &mut [T],
) {
    accumulate_log_with(
        order,
        &T::tables(order).spheres,
        point,
        spheres,
        overlap,
        out,
    )
}

/// [`accumulate_log`] with another sphere log table (the candidates `prt report exp` compares).
pub fn accumulate_log_with<T: Real>(
    order: usize,
    table: &SphereLogTable<T>,
    point: [T; 3],
    spheres: &[[T; 4]],
    overlap: Overlap,
    out: &mut [T],
) {
    let n = num_coeffs(order);
    let out = &mut out[..n];
    out.fill(T::ZERO);
    let code = T::from_f64(overlap.code());
    let mut caps = CapList::default();
    for s in spheres {
        let offset = [s[0] - point[0], s[1] - point[1], s[2] - point[2]];
        let dist = (offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]).sqrt();
        offer_sphere(order, table, offset, dist, s[3], code, &mut caps, out);
    }
    add_listed_caps(order, table, &mut caps, code, out);
}

/// The per-pair step of [`accumulate_log`] and of the runtime's `accumulate_log` kernel, for
/// one sphere of `radius` whose center is `offset` (at length `dist`) from the point: nothing
/// for `radius <= 0`, the floored log of total occlusion inside; else its cap (half-angle
/// `asin(radius / dist)`) goes to `caps` (`code` from [`Overlap::code`]), or, with `code < 0`
/// or a full list, its log goes straight into `out`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn offer_sphere<T: Real>(
    order: usize,
    table: &SphereLogTable<T>,
    offset: [T; 3],
    dist: T,
    radius: T,
    code: T,
    caps: &mut CapList<T>,
    out: &mut [T],
) {
    if radius <= T::ZERO {
        return;
    }
    if dist < radius {
        out[0] += table.inside_dc;
        return;
    }
    let cap = Cap::of_sphere(offset, dist, radius);
    if code < T::ZERO || !caps.offer(cap, code) {
        add_cap_log(order, table, cap.axis, cap.half_angle(), out);
    }
}

/// Settles `caps` and adds the log of every cap in it into `out`: the last step of
/// [`accumulate_log`].
pub fn add_listed_caps<T: Real>(
    order: usize,
    table: &SphereLogTable<T>,
    caps: &mut CapList<T>,
    code: T,
    out: &mut [T],
) {
    caps.settle(code);
    for c in caps.caps() {
        add_cap_log(order, table, c.axis, c.half_angle(), out);
    }
}

/// Adds the table's zonal log at half-angle `theta` turned toward the unit `axis`.
#[inline]
pub fn add_cap_log<T: Real>(
    order: usize,
    table: &SphereLogTable<T>,
    axis: [T; 3],
    theta: T,
    out: &mut [T],
) {
    let mut zonal = [T::ZERO; 8];
    table.lookup(theta, &mut zonal);
    add_rotated_zonal(order, &zonal, axis, out);
}

/// The accumulated log and the visibility `exp(log)` by `method`.
pub fn sphere_visibility<T: HasTables>(
    order: usize,
    point: [T; 3],
    spheres: &[[T; 4]],
    overlap: Overlap,
    method: ExpMethod,
) -> (Vec<T>, Vec<T>) {
    let n = num_coeffs(order);
    let mut log = vec![T::ZERO; n];
    accumulate_log(order, point, spheres, overlap, &mut log);
    let mut visibility = vec![T::ZERO; n];
    exp(order, &log, method, &mut visibility);
    (log, visibility)
}
