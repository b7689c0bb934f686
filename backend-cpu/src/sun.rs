//! The `sun_visibility` kernel: per vertex, the fraction of the sun's disc that the
//! blockers' spheres leave uncovered (semantics: `kernel_contract::kernels`). Scalar only:
//! a vertex tests a cluster's bound against the sun's cone and most spheres end there, so
//! the kernel is a small part of a frame.

use kernel_contract::kernels::{
    sun_disc_samples, sun_tangents, SunLight, FLAG_BAKED_TRANSFER, FLAG_RECEIVER, FLAG_SELF_SHADOW,
    FLAT_EDGE_RADIUS, POINT_SUN, SUN_DISC_SAMPLES,
};
use rayon::prelude::*;

/// `phi - sin(phi) cos(phi)`: the area of a unit circle's segment beyond a chord that
/// subtends `2 phi` at its center. Below 0.25 by its series (the difference cancels there;
/// the series' first term left out is below `3e-7` of the sum).
#[inline]
fn segment(phi: f32) -> f32 {
    if phi < 0.25 {
        let p2 = phi * phi;
        phi * p2 * (2.0 / 3.0 - p2 * (2.0 / 15.0 - p2 * (4.0 / 315.0)))
    } else {
        phi - phi.sin() * phi.cos()
    }
}

/// The fraction of a sun's disc of angular radius `delta` inside a cap of half-angle `alpha`
/// (given as `tan(alpha)`, which may be huge) whose axis lies `gamma` from the sun's
/// center, `gap = gamma - alpha` (the contract's `coverage`: the cap's edge as its circle of
/// curvature in the sun's tangent plane).
#[inline]
fn disc_coverage(delta: f32, tan_alpha: f32, gap: f32) -> f32 {
    if gap >= delta {
        return 0.0;
    }
    if gap <= -delta {
        return 1.0;
    }
    let radius = tan_alpha.min(FLAT_EDGE_RADIUS);
    let distance = gap + radius;
    if radius <= delta && distance <= delta - radius {
        let ratio = radius / delta;
        return ratio * ratio;
    }
    // The common chord lies `x` from the sun's center; `distance^2 - radius^2` written as
    // `gap (gap + 2 radius)`, which does not cancel for a huge radius.
    let x = (gap * (gap + 2.0 * radius) + delta * delta) / (2.0 * distance);
    let half_chord = ((delta - x) * (delta + x)).max(0.0).sqrt();
    let phi_sun = half_chord.atan2(x);
    let phi_cap = half_chord.atan2(distance - x);
    let ratio = radius / delta;
    ((segment(phi_sun) + ratio * ratio * segment(phi_cap)) * std::f32::consts::FRAC_1_PI)
        .clamp(0.0, 1.0)
}

/// What `sun_visibility` reads besides its outputs.
pub(crate) struct SunInputs<'a> {
    pub points: &'a [f32],
    pub normals: &'a [f32],
    pub vertex_info: &'a [u32],
    pub spheres: &'a [f32],
    pub clusters: &'a [u32],
    pub bounds: &'a [f32],
    pub sun: SunLight,
    pub self_margin: f32,
}

/// The kernel over every vertex (every vertex sees 1 without a sun).
pub(crate) fn sun_visibility(inputs: &SunInputs<'_>, out: &mut [f32]) {
    if inputs.sun.irradiance.iter().all(|e| *e == 0.0) {
        out.fill(1.0);
        return;
    }
    let disc = Disc::new(&inputs.sun);
    out.par_iter_mut()
        .enumerate()
        .for_each(|(i, v)| *v = vertex(inputs, &disc, i));
}

/// The sun's disc as every vertex uses it, made once per dispatch: its radius's sine and
/// squared cosine, and its points `delta q_k` in the frame of [`sun_tangents`], as
/// coordinates along its two tangents.
struct Disc {
    sin_delta: f32,
    cos2_delta: f32,
    tangents: [[f32; 3]; 2],
    points: [[f32; 2]; SUN_DISC_SAMPLES],
}

impl Disc {
    fn new(sun: &SunLight) -> Self {
        let delta = sun.angular_radius;
        let (sin_delta, cos_delta) = delta.sin_cos();
        Self {
            sin_delta,
            cos2_delta: cos_delta * cos_delta,
            tangents: sun_tangents(sun.direction),
            points: sun_disc_samples().map(|q| q.map(|x| delta * x)),
        }
    }

    /// Whether a sphere's cap (of `r` at squared distance `d2`, offset `offset`) stays
    /// `delta` or more from `s`: `s . offset <= cos(asin(r / d) + delta) d`, that is `s .
    /// offset + r sin(delta) <= sqrt(d2 - r^2) cos(delta)`, squared where the left side is
    /// positive: no trigonometric call, no square root (most pairs end here).
    #[inline]
    fn apart(&self, s: [f32; 3], offset: [f32; 3], d2: f32, r: f32) -> bool {
        let near = dot(s, offset) + r * self.sin_delta;
        near <= 0.0 || near * near <= (d2 - r * r) * self.cos2_delta
    }

    /// The points inside the circle of radius `min(tan_alpha, FLAT_EDGE_RADIUS)` whose edge
    /// lies `gap` from the disc's center toward the axis `offset`, as a mask.
    fn mask(&self, offset: [f32; 3], tan_alpha: f32, gap: f32) -> u32 {
        let radius = tan_alpha.min(FLAT_EDGE_RADIUS);
        let e = [dot(offset, self.tangents[0]), dot(offset, self.tangents[1])];
        let length = (e[0] * e[0] + e[1] * e[1]).sqrt();
        let e = if length > 0.0 {
            [e[0] / length, e[1] / length]
        } else {
            [1.0, 0.0]
        };
        let distance = gap + radius;
        let offset_term = gap * (gap + 2.0 * radius);
        let mut mask = 0u32;
        for (k, q) in self.points.iter().enumerate() {
            let inside = q[0] * q[0] + q[1] * q[1] - 2.0 * distance * (q[0] * e[0] + q[1] * e[1])
                + offset_term
                < 0.0;
            mask |= u32::from(inside) << k;
        }
        mask
    }
}

fn sub(a: &[f32], b: &[f32]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The angle between the unit `s` and `offset`, by `atan2` of the cross and dot products
/// (no `acos` near 1).
fn angle(s: [f32; 3], offset: [f32; 3]) -> f32 {
    let c = [
        s[1] * offset[2] - s[2] * offset[1],
        s[2] * offset[0] - s[0] * offset[2],
        s[0] * offset[1] - s[1] * offset[0],
    ];
    dot(c, c).sqrt().atan2(dot(s, offset))
}

/// One vertex's sun visibility.
fn vertex(inputs: &SunInputs<'_>, disc: &Disc, i: usize) -> f32 {
    let sun = &inputs.sun;
    let [object, flags] = [inputs.vertex_info[2 * i], inputs.vertex_info[2 * i + 1]];
    let s = sun.direction;
    let p = &inputs.points[4 * i..][..3];
    let normal = [
        inputs.normals[4 * i],
        inputs.normals[4 * i + 1],
        inputs.normals[4 * i + 2],
    ];
    if flags & FLAG_RECEIVER == 0 || dot(normal, s) <= 0.0 {
        return 1.0;
    }
    let delta = sun.angular_radius;
    let own_spheres = flags & FLAG_SELF_SHADOW != 0 && flags & FLAG_BAKED_TRANSFER == 0;
    // The product of `1 - coverage`, and for the union: the spheres that cover part of the
    // disc, their coverages' sum, their masks' OR and their bit counts' sum.
    let mut visible = 1.0f32;
    let (mut covering, mut coverage_sum, mut union, mut bits) = (0u32, 0.0f32, 0u32, 0u32);
    for (cluster, b) in inputs
        .clusters
        .chunks_exact(4)
        .zip(inputs.bounds.chunks_exact(4))
    {
        let (first, count) = (cluster[0] as usize, cluster[1] as usize);
        let own = cluster[2] == object;
        if own && !own_spheres {
            continue;
        }
        let offset = sub(b, p);
        let d2 = dot(offset, offset);
        if d2 > b[3] * b[3] && disc.apart(s, offset, d2, b[3]) {
            continue;
        }
        for sphere in inputs.spheres[4 * first..4 * (first + count)].chunks_exact(4) {
            let offset = sub(sphere, p);
            let d2 = dot(offset, offset);
            let r = sphere[3];
            let margin = (1.0 + inputs.self_margin) * r;
            if own && d2 < margin * margin {
                continue;
            }
            if d2 <= r * r {
                return 0.0;
            }
            if disc.apart(s, offset, d2, r) {
                continue;
            }
            let dist = d2.sqrt();
            let leg = ((dist - r) * (dist + r)).sqrt();
            let (tan_alpha, gap) = (r / leg, angle(s, offset) - r.atan2(leg));
            let covered = if delta < POINT_SUN {
                if gap < 0.0 {
                    1.0
                } else {
                    0.0
                }
            } else {
                disc_coverage(delta, tan_alpha, gap)
            };
            visible *= 1.0 - covered;
            if covered > 0.0 && delta >= POINT_SUN {
                let mask = disc.mask(offset, tan_alpha, gap);
                covering += 1;
                coverage_sum += covered;
                union |= mask;
                bits += mask.count_ones();
            }
        }
    }
    if covering < 2 || bits == 0 || visible == 0.0 {
        return visible;
    }
    let share = union.count_ones() as f32 / bits as f32;
    1.0 - (coverage_sum * share).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sh_core::sampling::SplitMix64;

    /// The exact fraction of a sun's disc (a cap of angular radius `delta` about z) inside
    /// the cap of half-angle `alpha` whose axis lies `gamma` from z, by Monte Carlo over the
    /// disc's solid angle (f64), and its standard error.
    fn sampled_coverage(delta: f64, alpha: f64, gamma: f64, samples: usize) -> (f64, f64) {
        let mut rng = SplitMix64::new(7);
        let axis = [gamma.sin(), 0.0, gamma.cos()];
        let inside = (0..samples)
            .filter(|_| {
                let z: f64 = 1.0 - rng.uniform() * (1.0 - delta.cos());
                let phi = 2.0 * std::f64::consts::PI * rng.uniform();
                let s = (1.0 - z * z).max(0.0).sqrt();
                s * phi.cos() * axis[0] + z * axis[2] >= alpha.cos()
            })
            .count();
        let p = inside as f64 / samples as f64;
        (p, (p * (1.0 - p) / samples as f64).sqrt())
    }

    /// The coverage the kernel computes, from the angles (f32).
    fn kernel_coverage(delta: f64, alpha: f64, gamma: f64) -> f64 {
        disc_coverage(delta as f32, alpha.tan() as f32, (gamma - alpha) as f32) as f64
    }

    /// Against the exact fraction over suns of 1 to 17 degrees in radius, caps from far
    /// smaller than the sun to a hemisphere, edges across the whole disc: within the
    /// contract's 0.002 up to 4 degrees and 0.012 beyond (plus the sampling's noise).
    #[test]
    fn the_coverage_is_the_fraction_of_the_disc_within_its_stated_error() {
        let mut worst = [0.0f64; 2];
        for delta in [0.02f64, 0.07, 0.15, 0.3] {
            for alpha in [0.005f64, 0.02, 0.07, 0.2, 0.5, 1.0, 1.4, 1.57] {
                for k in 0..=12 {
                    let gamma = alpha + (k as f64 / 6.0 - 1.0) * 1.2 * delta;
                    if gamma < 0.0 {
                        continue;
                    }
                    let (exact, error) = sampled_coverage(delta, alpha, gamma, 200_000);
                    let got = kernel_coverage(delta, alpha, gamma);
                    assert!((0.0..=1.0).contains(&got));
                    let off = (got - exact).abs() - 4.0 * error;
                    let w = &mut worst[usize::from(delta > 0.07)];
                    *w = w.max(off);
                }
            }
        }
        assert!(worst[0] < 0.002 && worst[1] < 0.012, "{worst:?}");
    }

    /// No overlap is 0, a covered sun 1, a cap inside the disc its share of the area, and
    /// the coverage grows as the cap's edge moves across the disc.
    #[test]
    fn the_coverage_has_its_limits_and_grows_across_the_disc() {
        let delta = 0.05f32;
        assert_eq!(disc_coverage(delta, 0.3f32.tan(), delta), 0.0);
        assert_eq!(disc_coverage(delta, 0.3f32.tan(), -delta), 1.0);
        assert!((disc_coverage(delta, 0.01, -0.005 - 0.01) - 0.04).abs() < 1e-6);
        // A hemisphere's edge through the center covers half.
        assert!((disc_coverage(delta, f32::INFINITY, 0.0) - 0.5).abs() < 1e-5);
        let mut last = 0.0;
        for k in (0..=100).rev() {
            let gap = delta * (k as f32 / 50.0 - 1.0);
            let c = disc_coverage(delta, 0.4f32.tan(), gap);
            assert!(c >= last, "{gap}: {c} after {last}");
            last = c;
        }
        assert_eq!(last, 1.0);
    }

    /// One receiver at the origin facing up, the sun straight up (radius 0.05), and one
    /// sphere on the given cluster of `object` at `center`.
    fn one_sphere(center: [f32; 3], radius: f32, object: u32, flags: u32) -> f32 {
        let bounds = [center[0], center[1], center[2], radius];
        let inputs = SunInputs {
            points: &[0.0, 0.0, 0.0, 0.0],
            normals: &[0.0, 0.0, 1.0, 0.0],
            vertex_info: &[0, flags],
            spheres: &[center[0], center[1], center[2], radius],
            clusters: &[0, 1, object, 0],
            bounds: &bounds,
            sun: SunLight {
                direction: [0.0, 0.0, 1.0],
                angular_radius: 0.05,
                irradiance: [1.0; 3],
                ..Default::default()
            },
            self_margin: 0.1,
        };
        let mut out = [f32::NAN];
        sun_visibility(&inputs, &mut out);
        out[0]
    }

    /// Extreme inputs stay a visibility: receivers on, inside and beside spheres of zero,
    /// tiny and huge radii, coincident spheres, the sun at the horizon and below it, point
    /// and widest suns; every value finite and in `[0, 1]`.
    #[test]
    fn extreme_configurations_stay_within_zero_and_one() {
        let mut rng = SplitMix64::new(3);
        let mut spheres = Vec::new();
        for k in 0..300 {
            let d = rng.direction();
            let (distance, radius) = match k % 6 {
                0 => (0.0, 0.5),
                1 => (1.0, 1.0),
                2 => (rng.range(0.0, 3.0), 0.0),
                3 => (rng.range(0.0, 3.0), 1e-7),
                4 => (1e3, 1e3 - 1e-3),
                _ => (2.0, rng.range(0.01, 1.9)),
            };
            let center = d.map(|x| (x * distance) as f32);
            spheres.extend([center[0], center[1], center[2], radius as f32]);
        }
        // One coincident stack of 50.
        for _ in 0..50 {
            spheres.extend([0.0f32, 0.0, 2.0, 0.5]);
        }
        let count = spheres.len() / 4;
        let clusters: Vec<u32> = (0..count as u32)
            .step_by(8)
            .flat_map(|first| [first, (count as u32 - first).min(8), 1, 0])
            .collect();
        let mut bounds = Vec::new();
        for c in clusters.chunks_exact(4) {
            let members = &spheres[4 * c[0] as usize..4 * (c[0] + c[1]) as usize];
            let mean =
                [0, 1, 2].map(|a| members.chunks_exact(4).map(|s| s[a]).sum::<f32>() / c[1] as f32);
            let reach = members
                .chunks_exact(4)
                .map(|s| dot(sub(s, &mean), sub(s, &mean)).sqrt() + s[3])
                .fold(0.0f32, f32::max);
            bounds.extend([mean[0], mean[1], mean[2], reach]);
        }
        let receivers = 64;
        let points: Vec<f32> = (0..receivers)
            .flat_map(|k| {
                let p = if k % 4 == 0 {
                    [0.0; 3]
                } else {
                    rng.direction()
                };
                [p[0] as f32, p[1] as f32, p[2] as f32, 0.0]
            })
            .collect();
        let normals: Vec<f32> = (0..receivers)
            .flat_map(|_| {
                let n = rng.direction();
                [n[0] as f32, n[1] as f32, n[2] as f32, 0.0]
            })
            .collect();
        let info: Vec<u32> = (0..receivers).flat_map(|_| [0, FLAG_RECEIVER]).collect();
        let horizon = [1.0f32, 0.0, 0.0];
        for (direction, radius) in [
            ([0.0f32, 0.0, 1.0], 0.0),
            ([0.0, 0.0, 1.0], 0.05),
            (horizon, 0.3),
            ([0.0, 0.0, -1.0], std::f64::consts::FRAC_PI_6 as f32),
            ([0.6, 0.0, 0.8], 1e-7),
        ] {
            let inputs = SunInputs {
                points: &points,
                normals: &normals,
                vertex_info: &info,
                spheres: &spheres,
                clusters: &clusters,
                bounds: &bounds,
                sun: SunLight {
                    direction,
                    angular_radius: radius,
                    irradiance: [1.0; 3],
                    ..Default::default()
                },
                self_margin: 0.1,
            };
            let mut out = vec![f32::NAN; receivers];
            sun_visibility(&inputs, &mut out);
            assert!(
                out.iter().all(|v| (0.0..=1.0).contains(v)),
                "sun {direction:?}, radius {radius}: {out:?}"
            );
            // Some receivers are lit, some shadowed: the cases reach both ends.
            assert!(out.contains(&1.0), "{out:?}");
            assert!(out.contains(&0.0), "{out:?}");
        }
    }

    /// Spheres whose caps overlap on the disc cover their union: two coincident ones what one
    /// covers, and random sets of two to four near the sun within 0.07 of the exact union (Monte
    /// Carlo over the disc, f64), where the product of their uncovered fractions is off by
    /// up to its own overlap (measured: 0.055 against the product's 0.154 at worst).
    #[test]
    fn overlapping_spheres_cover_their_union_not_their_product() {
        let delta = 0.05f64;
        let sun = SunLight {
            direction: [0.0, 0.0, 1.0],
            angular_radius: delta as f32,
            irradiance: [1.0; 3],
            ..Default::default()
        };
        let run = |spheres: &[[f32; 4]]| {
            let flat: Vec<f32> = spheres.iter().flatten().copied().collect();
            let clusters = [0, spheres.len() as u32, 1, 0];
            let inputs = SunInputs {
                points: &[0.0; 4],
                normals: &[0.0, 0.0, 1.0, 0.0],
                vertex_info: &[0, FLAG_RECEIVER],
                spheres: &flat,
                clusters: &clusters,
                // A bound holding the receiver: no cluster cull.
                bounds: &[0.0, 0.0, 0.0, 100.0],
                sun,
                self_margin: 0.1,
            };
            let mut out = [f32::NAN];
            sun_visibility(&inputs, &mut out);
            out[0] as f64
        };
        // Half a disc's worth, twice in one place.
        let edge = (0.5f32 / 2.0).asin();
        let half = [2.0 * edge.sin(), 0.0, 2.0 * edge.cos(), 0.5];
        assert!((run(&[half, half]) - run(&[half])).abs() < 1e-6);
        let mut rng = SplitMix64::new(11);
        let mut worst = [0.0f64; 2];
        for _ in 0..200 {
            let count = 2 + (rng.uniform() * 3.0) as usize;
            let spheres: Vec<[f32; 4]> = (0..count)
                .map(|_| {
                    let (theta, phi) =
                        (rng.range(0.0, 0.12), rng.range(0.0, std::f64::consts::TAU));
                    let (dist, radius) = (rng.range(1.0, 3.0), rng.range(0.02, 0.12));
                    let r = radius * dist;
                    [
                        (dist * theta.sin() * phi.cos()) as f32,
                        (dist * theta.sin() * phi.sin()) as f32,
                        (dist * theta.cos()) as f32,
                        r as f32,
                    ]
                })
                .collect();
            // The exact union and product over the disc's solid angle.
            let caps: Vec<([f64; 3], f64)> = spheres
                .iter()
                .map(|c| {
                    let d = (c[0] as f64).hypot(c[1] as f64).hypot(c[2] as f64);
                    (
                        [c[0] as f64 / d, c[1] as f64 / d, c[2] as f64 / d],
                        (c[3] as f64 / d).asin().cos(),
                    )
                })
                .collect();
            let samples = 20_000;
            let mut sampler = SplitMix64::new(1);
            let mut inside_union = 0;
            let mut inside_each = vec![0usize; count];
            for _ in 0..samples {
                let z: f64 = 1.0 - sampler.uniform() * (1.0 - delta.cos());
                let phi = 2.0 * std::f64::consts::PI * sampler.uniform();
                let sz = (1.0 - z * z).max(0.0).sqrt();
                let w = [sz * phi.cos(), sz * phi.sin(), z];
                let mut any = false;
                for (k, (axis, cos_alpha)) in caps.iter().enumerate() {
                    if w[0] * axis[0] + w[1] * axis[1] + w[2] * axis[2] >= *cos_alpha {
                        inside_each[k] += 1;
                        any = true;
                    }
                }
                inside_union += usize::from(any);
            }
            let union = 1.0 - inside_union as f64 / samples as f64;
            let product: f64 = inside_each
                .iter()
                .map(|n| 1.0 - *n as f64 / samples as f64)
                .product();
            let got = run(&spheres);
            assert!((0.0..=1.0).contains(&got));
            worst[0] = worst[0].max((got - union).abs());
            worst[1] = worst[1].max((product - union).abs());
        }
        assert!(worst[0] < 0.07, "union off by {worst:?}");
        assert!(
            worst[1] > 2.0 * worst[0],
            "the product was as good: {worst:?}"
        );
    }

    #[test]
    fn the_kernel_shadows_by_other_spheres_and_follows_the_self_shadow_rules() {
        let receiver = FLAG_RECEIVER;
        // Straight above, covering the sun; beside it, not; half across its edge, about half.
        assert_eq!(one_sphere([0.0, 0.0, 2.0], 0.5, 1, receiver), 0.0);
        assert_eq!(one_sphere([1.0, 0.0, 2.0], 0.5, 1, receiver), 1.0);
        let edge = (0.5f32 / 2.0).asin();
        let across = one_sphere([2.0 * edge.sin(), 0.0, 2.0 * edge.cos()], 0.5, 1, receiver);
        let (exact, _) = sampled_coverage(0.05, edge as f64, edge as f64, 200_000);
        assert!(
            (across - (1.0 - exact as f32)).abs() < 0.005,
            "{across} {exact}"
        );
        // Inside another object's sphere: no sun.
        assert_eq!(one_sphere([5.0, 0.0, 0.0], 6.0, 1, receiver), 0.0);
        // Own spheres: left out without self-shadowing, within the margin, and for baked
        // transfer; beyond the margin they shadow.
        let own = receiver | FLAG_SELF_SHADOW;
        assert_eq!(one_sphere([0.0, 0.0, 2.0], 0.5, 0, receiver), 1.0);
        assert_eq!(one_sphere([0.0, 0.0, 0.5], 0.5, 0, own), 1.0);
        assert_eq!(one_sphere([0.0, 0.0, 2.0], 0.5, 0, own), 0.0);
        assert_eq!(
            one_sphere([0.0, 0.0, 2.0], 0.5, 0, own | FLAG_BAKED_TRANSFER),
            1.0
        );
        // Not a receiver: 1.
        assert_eq!(one_sphere([0.0, 0.0, 2.0], 0.5, 1, 0), 1.0);
    }
}
