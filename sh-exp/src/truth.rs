//! Ground truth: the exact visibility of a union of sphere blockers, projected onto SH.
//!
//! `V(w) = 0` where the ray from the point along `w` hits any sphere. Seen from the point,
//! each sphere covers a cap; on every ring `z = const` a cap covers one arc, found in closed
//! form, so the union's visible part of a ring is a set of arcs and its integral against
//! `cos(m phi)`, `sin(m phi)` is exact. Across rings, composite Gauss-Legendre in `z` with the
//! caps' top and bottom as breakpoints (where the arc length behaves like a square root,
//! removed by a cosine substitution) integrates the rest. The remaining kinks, where two caps'
//! arcs start to overlap, limit the accuracy; the tests measure it against the shared
//! reference set and a closed-form cap.

use std::f64::consts::{PI, TAU};

use sh_core::quadrature::gauss_legendre;
use sh_core::{eval_recurrence, num_coeffs};

/// Gauss-Legendre nodes per span between breakpoints.
pub const RINGS_PER_SPAN: usize = 48;

/// A cap seen from the point: unit axis and `cos(half-angle)`; `None` axis means "covers
/// everything" (the point is inside the sphere).
struct Cap {
    axis: [f64; 3],
    cos_half: f64,
}

fn caps(point: [f64; 3], spheres: &[[f64; 4]]) -> Option<Vec<Cap>> {
    let mut out = Vec::new();
    for s in spheres {
        let r = s[3];
        if r <= 0.0 {
            continue;
        }
        let d = [s[0] - point[0], s[1] - point[1], s[2] - point[2]];
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if dist < r {
            return None;
        }
        let sin_half = r / dist;
        out.push(Cap {
            axis: d.map(|c| c / dist),
            cos_half: (1.0 - sin_half * sin_half).max(0.0).sqrt(),
        });
    }
    Some(out)
}

/// Projection of `V(w) weight(w.z)` onto order `order` (f64): `c_i = int V weight y_i dw`.
/// Pass `|_| 1.0` for the visibility itself, `|z| z.max(0.0) / PI` for cosine-weighted transfer
/// about `+z`.
pub fn union_projection(
    order: usize,
    point: [f64; 3],
    spheres: &[[f64; 4]],
    weight: impl Fn(f64) -> f64,
) -> Vec<f64> {
    let n = num_coeffs(order);
    let mut coeffs = vec![0.0; n];
    let Some(caps) = caps(point, spheres) else {
        return coeffs;
    };
    // z = 0 is a breakpoint too: cosine weights about +z have their kink there.
    let mut breaks = vec![-1.0, 0.0, 1.0];
    for c in &caps {
        let theta = c.axis[2].clamp(-1.0, 1.0).acos();
        let half = c.cos_half.clamp(-1.0, 1.0).acos();
        breaks.push((theta - half).max(0.0).cos());
        breaks.push((theta + half).min(PI).cos());
    }
    breaks.sort_by(f64::total_cmp);
    breaks.dedup_by(|a, b| (*a - *b).abs() < 1e-15);
    let (nodes, weights) = gauss_legendre(RINGS_PER_SPAN);
    let mut legendre = vec![0.0; n];
    let mut arcs: Vec<(f64, f64)> = Vec::new();
    let mut cos_int = vec![0.0; order];
    let mut sin_int = vec![0.0; order];
    for span in breaks.windows(2) {
        let (lo, hi) = (span[0], span[1]);
        if hi - lo <= 0.0 {
            continue;
        }
        for (t, w) in nodes.iter().zip(&weights) {
            // z = lo + (hi - lo)(1 - cos(pi v))/2 turns the square-root behaviour of the arc
            // length at both ends of the span into a smooth integrand (Gauss converges fast).
            let v = (t + 1.0) / 2.0;
            let z = lo + (hi - lo) * (1.0 - (PI * v).cos()) / 2.0;
            let dz = (hi - lo) * PI / 2.0 * (PI * v).sin() / 2.0;
            let wz = w * dz * weight(z);
            if wz == 0.0 {
                continue;
            }
            let s = (1.0 - z * z).max(0.0).sqrt();
            blocked_arcs(&caps, z, s, &mut arcs);
            visible_integrals(&arcs, order, &mut cos_int, &mut sin_int);
            // y_lm(z, phi) = L_lm(z) cos(m phi) (m >= 0) or L_l|m|(z) sin(|m| phi): L from phi = 0.
            eval_recurrence(order, [s, 0.0, z], &mut legendre);
            for l in 0..order {
                let center = l * (l + 1);
                coeffs[center] += wz * legendre[center] * cos_int[0];
                for m in 1..=l {
                    coeffs[center + m] += wz * legendre[center + m] * cos_int[m];
                    coeffs[center - m] += wz * legendre[center + m] * sin_int[m];
                }
            }
        }
    }
    coeffs
}

/// The exact visibility of the union of `spheres` seen from `point`, projected onto `order`.
pub fn union_visibility(order: usize, point: [f64; 3], spheres: &[[f64; 4]]) -> Vec<f64> {
    union_projection(order, point, spheres, |_| 1.0)
}

/// Arcs `[start, end]` within `[0, 2 pi]` of the ring at height `z` covered by any cap.
fn blocked_arcs(caps: &[Cap], z: f64, s: f64, arcs: &mut Vec<(f64, f64)>) {
    arcs.clear();
    for c in caps {
        let rho = (c.axis[0] * c.axis[0] + c.axis[1] * c.axis[1]).sqrt();
        let reach = s * rho;
        let need = c.cos_half - z * c.axis[2];
        if reach < 1e-15 {
            if need <= 0.0 {
                arcs.push((0.0, TAU));
            }
            continue;
        }
        let t = need / reach;
        if t >= 1.0 {
            continue;
        }
        if t <= -1.0 {
            arcs.push((0.0, TAU));
            continue;
        }
        let half = t.acos();
        let start = (c.axis[1].atan2(c.axis[0]) - half).rem_euclid(TAU);
        let end = start + 2.0 * half;
        if end > TAU {
            arcs.push((start, TAU));
            arcs.push((0.0, end - TAU));
        } else {
            arcs.push((start, end));
        }
    }
    arcs.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Merge overlapping arcs in place.
    let mut merged: Vec<(f64, f64)> = Vec::with_capacity(arcs.len());
    for &(a, b) in arcs.iter() {
        match merged.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => merged.push((a, b)),
        }
    }
    *arcs = merged;
}

/// `int cos(m phi)`, `int sin(m phi)` over the complement of `blocked` in `[0, 2 pi]`.
fn visible_integrals(
    blocked: &[(f64, f64)],
    order: usize,
    cos_int: &mut [f64],
    sin_int: &mut [f64],
) {
    for m in 0..order {
        // Full circle minus blocked arcs.
        let (mut c, mut s) = if m == 0 { (TAU, 0.0) } else { (0.0, 0.0) };
        for &(a, b) in blocked {
            if m == 0 {
                c -= b - a;
            } else {
                let mf = m as f64;
                c -= ((mf * b).sin() - (mf * a).sin()) / mf;
                s -= ((mf * a).cos() - (mf * b).cos()) / mf;
            }
        }
        cos_int[m] = c;
        sin_int[m] = s;
    }
}
