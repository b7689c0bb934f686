//! The `shade` kernel: per vertex, the (windowed) visibility times the clamped cosine turned to the
//! normal (or the baked transfer vector), dotted with the light, clamped into
//! `[0, unshadowed]` (semantics: `kernel_contract::kernels`), in two builds:
//!
//! - the scalar path, vertex by vertex: the reference;
//! - the lanes path: 8 vertices at once (16 on AVX-512) through the same generated basis
//!   and product code instantiated for [`Lanes`] (orders with a generated product, 2..=6;
//!   others run the scalar path). Every lane computes the scalar operations in the scalar
//!   order, so the radiance is the same bit for bit, and so are the clamped words.

use kernel_contract::kernels::{CLAMP_TOLERANCE, FLAG_BAKED_TRANSFER};
use rayon::prelude::*;
use sh_core::lanes::{Isa, LaneMath, Lanes};
use sh_core::zonal::{clamped_cosine, rotate_zonal_to, ZONAL_TO_FULL};
use sh_core::{num_coeffs, product};

/// One dispatch's inputs.
pub(crate) struct ShadeInputs<'a> {
    pub order: usize,
    pub visibility: &'a [f32],
    pub normals: &'a [f32],
    pub albedo: &'a [f32],
    pub light: &'a [f32],
    /// The visibility window's factor per coefficient
    /// (`kernel_contract::kernels::BandWindow::per_coefficient`).
    pub window: [f32; 64],
    /// Per-vertex local light (`3 n` per vertex) and emission (4 per vertex).
    pub local: Option<(&'a [f32], &'a [f32])>,
    /// Vertex info (for the baked-transfer flag) and world-space transfer vectors.
    pub baked: Option<(&'a [u32], &'a [f32])>,
    /// The sun, if the light has one.
    pub sun: Option<Sun>,
    /// Per vertex, the sun's visibility from `sun_visibility`, read in place of the
    /// visibility toward the sun where it is bound.
    pub sun_visibility: Option<&'a [f32]>,
}

/// The sun as the kernel uses it: its record and the basis in its direction (the same for
/// every vertex, so evaluated once per dispatch).
pub(crate) struct Sun {
    direction: [f32; 3],
    irradiance: [f32; 3],
    basis: [f32; 64],
}

impl Sun {
    /// The record's sun at `order`; `None` for zero irradiance (no sun).
    pub(crate) fn new(record: &kernel_contract::SunLight, order: usize) -> Option<Self> {
        if record.irradiance.iter().all(|e| *e == 0.0) {
            return None;
        }
        let mut basis = [0.0f32; 64];
        sh_core::eval(order, record.direction, &mut basis[..num_coeffs(order)]);
        Some(Self {
            direction: record.direction,
            irradiance: record.irradiance,
            basis,
        })
    }

    /// `max(0, n . s)`.
    #[inline(always)]
    fn cosine(&self, normal: &[f32]) -> f32 {
        let s = self.direction;
        (normal[0] * s[0] + normal[1] * s[1] + normal[2] * s[2]).max(0.0)
    }
}

/// A baked vertex's transfer toward the sun, within `[0, max(0, n . s)]` (max and min, not
/// `clamp`, which would panic on a NaN bound).
#[inline(always)]
fn baked_facing(transfer: &[f32], basis: &[f32], cosine: f32) -> f32 {
    evaluated(transfer, basis).max(0.0).min(cosine)
}

/// `sum_k f_k y_k` in index order (a dot product, and an SH function's value from its
/// basis).
#[inline(always)]
fn evaluated(f: &[f32], basis: &[f32]) -> f32 {
    let mut sum = 0.0;
    for (x, y) in f.iter().zip(basis) {
        sum += x * y;
    }
    sum
}

/// Vertices per parallel task: a multiple of every build's lane count (each build walks
/// its run in groups of its own lanes, the rest of a short last run on the scalar path).
const RUN: usize = 256;

/// The kernel over every vertex on `isa`.
pub(crate) fn shade(isa: Isa, inputs: &ShadeInputs<'_>, out: &mut [f32], clamped: &mut [u32]) {
    isa.assert_available();
    let zonal: Vec<f32> = clamped_cosine(inputs.order)
        .iter()
        .map(|&c| c as f32)
        .collect();
    out.par_chunks_mut(4 * RUN)
        .zip(clamped.par_chunks_mut(RUN))
        .enumerate()
        .for_each(|(run, (rgb, was_clamped))| {
            let first = run * RUN;
            match isa {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `isa.assert_available()` passed, and `isa` has lanes.
                isa if isa.has_lanes() && (2..=6).contains(&inputs.order) => unsafe {
                    run_on(isa, inputs, &zonal, first, rgb, was_clamped)
                },
                _ => vertices_scalar(inputs, &zonal, first, rgb, was_clamped),
            }
        });
}

/// Vertices `first..` (one per `clamped` entry) on the scalar path.
fn vertices_scalar(
    inputs: &ShadeInputs<'_>,
    zonal: &[f32],
    first: usize,
    rgb: &mut [f32],
    clamped: &mut [u32],
) {
    for (k, (rgb, c)) in rgb.chunks_exact_mut(4).zip(clamped).enumerate() {
        *c = vertex_scalar(inputs, zonal, first + k, rgb);
    }
}

/// The reference: one vertex; returns its *out clamped* word.
fn vertex_scalar(inputs: &ShadeInputs<'_>, zonal: &[f32], i: usize, rgb: &mut [f32]) -> u32 {
    let n = num_coeffs(inputs.order);
    let normal = &inputs.normals[4 * i..][..3];
    let (mut lobe, mut weighted) = ([0.0f32; 64], [0.0f32; 64]);
    rotate_zonal_to(
        inputs.order,
        zonal,
        [normal[0], normal[1], normal[2]],
        &mut lobe,
    );
    let mut cosine = lobe;
    let mut baked = false;
    if let Some((info, transfer)) = inputs.baked {
        if info[2 * i + 1] & FLAG_BAKED_TRANSFER != 0 {
            cosine[..n].copy_from_slice(&transfer[n * i..][..n]);
            baked = true;
        }
    }
    let visibility = &inputs.visibility[n * i..][..n];
    let mut windowed = [0.0f32; 64];
    for ((w, v), factor) in windowed.iter_mut().zip(visibility).zip(&inputs.window) {
        *w = *v * factor;
    }
    product(
        inputs.order,
        &windowed[..n],
        &cosine[..n],
        &mut weighted[..n],
    );
    let a = &inputs.albedo[4 * i..][..3];
    let dot = |l: &[f32], with: &[f32]| evaluated(l, &with[..n]);
    // The sun: the visibility toward it times the cosine (or the baked transfer) toward it.
    let sun = inputs.sun.as_ref().map(|sun| {
        let basis = &sun.basis[..n];
        let toward = sun.cosine(normal);
        let facing = if baked {
            baked_facing(&cosine[..n], basis, toward)
        } else {
            toward
        };
        let visible = match inputs.sun_visibility {
            Some(v) => v[i],
            None => evaluated(visibility, basis).clamp(0.0, 1.0),
        };
        (visible * facing, toward)
    });
    let mut largest_move = 0.0f32;
    for c in 0..3 {
        let light = &inputs.light[c * n..][..n];
        let mut incident = dot(light, &weighted);
        let mut unshadowed = dot(light, &lobe);
        if let Some((vertex_light, _)) = inputs.local {
            let s = &vertex_light[(3 * i + c) * n..][..n];
            incident += dot(s, &weighted);
            unshadowed += dot(s, &lobe);
        }
        if let (Some(record), Some((shadowed, cosine))) = (&inputs.sun, sun) {
            incident += record.irradiance[c] * shadowed;
            unshadowed += record.irradiance[c] * cosine;
        }
        let scale = a[c] * std::f32::consts::FRAC_1_PI;
        let moved;
        (rgb[c], moved) = clamp_channel(scale * incident, scale * unshadowed);
        largest_move = largest_move.max(moved);
    }
    emit(inputs, i, rgb, largest_move)
}

/// The safety net: a channel's radiance clamped into `[0, unshadowed]`, and how far that
/// moved it relative to the bound, `|kept - value| / max(|bound|, 1e-3)`, where that exceeds
/// the contract's tolerance (else 0; NaN gives 0).
#[inline(always)]
fn clamp_channel(value: f32, bound: f32) -> (f32, f32) {
    let kept = value.clamp(0.0, bound.max(0.0));
    let (moved, floor) = ((kept - value).abs(), bound.abs().max(1e-3));
    let relative = if moved > CLAMP_TOLERANCE * floor {
        moved / floor
    } else {
        0.0
    };
    (kept, relative)
}

/// The last step of a vertex: an emissive vertex shows its emission (and is never counted
/// as clamped), `rgb[3]` is cleared; returns the *out clamped* word: the largest relative
/// move's bits (0: not clamped).
#[inline(always)]
fn emit(inputs: &ShadeInputs<'_>, i: usize, rgb: &mut [f32], largest_move: f32) -> u32 {
    rgb[3] = 0.0;
    if let Some((_, emission)) = inputs.local {
        let e = &emission[4 * i..][..3];
        if e.iter().any(|x| *x > 0.0) {
            rgb[..3].copy_from_slice(e);
            return 0;
        }
    }
    largest_move.to_bits()
}

/// A run of vertices from `first` on the lanes path (orders 2..=6), the order matched once
/// per run.
#[inline(always)]
fn run_lanes<const N: usize, M: LaneMath<N>>(
    m: M,
    inputs: &ShadeInputs<'_>,
    zonal: &[f32],
    first: usize,
    rgb: &mut [f32],
    clamped: &mut [u32],
) {
    match inputs.order {
        2 => run_order::<N, 4, _>(m, inputs, zonal, first, rgb, clamped),
        3 => run_order::<N, 9, _>(m, inputs, zonal, first, rgb, clamped),
        4 => run_order::<N, 16, _>(m, inputs, zonal, first, rgb, clamped),
        5 => run_order::<N, 25, _>(m, inputs, zonal, first, rgb, clamped),
        6 => run_order::<N, 36, _>(m, inputs, zonal, first, rgb, clamped),
        _ => unreachable!("the lanes path runs orders 2..=6"),
    }
}

/// [`run_lanes`] at one order: groups of `N`, a last one shorter than `N` on the scalar path.
#[inline(always)]
fn run_order<const N: usize, const COEFFS: usize, M: LaneMath<N>>(
    m: M,
    inputs: &ShadeInputs<'_>,
    zonal: &[f32],
    first: usize,
    rgb: &mut [f32],
    clamped: &mut [u32],
) {
    for (g, (rgb, clamped)) in rgb.chunks_mut(4 * N).zip(clamped.chunks_mut(N)).enumerate() {
        let first = first + N * g;
        if clamped.len() == N {
            group_lanes::<N, COEFFS, _>(m, inputs, zonal, first, rgb, clamped);
        } else {
            vertices_scalar(inputs, zonal, first, rgb, clamped);
        }
    }
}

lanes_builds! {
    /// [`run_lanes`] on the instruction set `isa`: 8 lanes on AVX2, 16 on AVX-512. Measured
    /// on a Zen 5 VM (512-bit operations at full width), 16 lanes against AVX-512's 8
    /// alternated in one process on the 1M-receiver plane: 0.70-0.73x of the kernel's time
    /// at order 4 (three runs), 0.94x at order 2, 0.79x at order 6, the default scene 0.93x;
    /// on a Zen 4 (512-bit operations in two halves) they had measured no faster.
    unsafe fn run_on(
        inputs: &ShadeInputs<'_>,
        zonal: &[f32],
        first: usize,
        rgb: &mut [f32],
        clamped: &mut [u32],
    ) => run_lanes, avx512 lanes 16
}

/// `N` vertices from `first`: the scalar path's operations, lane by lane, in registers
/// (records to lanes and back by in-register transposes: element by element, the gathers and
/// the scattered stores cost as much as the arithmetic).
#[inline(always)]
fn group_lanes<const N: usize, const COEFFS: usize, M: LaneMath<N>>(
    math: M,
    inputs: &ShadeInputs<'_>,
    zonal: &[f32],
    first: usize,
    rgb: &mut [f32],
    clamped: &mut [u32],
) {
    let n = COEFFS;
    let stored = |v: [M::V; COEFFS]| v.map(|x| math.store(x));
    let mut normal = [math.splat(0.0); 4];
    math.load_rows(&inputs.normals[4 * first..], 4, &mut normal);
    let mut basis = [Lanes([0.0f32; N]); COEFFS];
    let [x, y, z, _] = normal.map(|v| math.store(v));
    math.eval(x, y, z, &mut basis);
    // `rotate_zonal_to`: a zeroed vector plus `scale * basis` (the same bits).
    let mut lobe = [math.splat(0.0); COEFFS];
    let mut l = 0;
    while l * l < n {
        let scale = math.splat(zonal[l] * ZONAL_TO_FULL[l] as f32);
        for k in l * l..(l + 1) * (l + 1) {
            lobe[k] = math.splat(0.0) + scale * math.load(basis[k]);
        }
        l += 1;
    }
    let mut cosine = stored(lobe);
    if let Some((info, transfer)) = inputs.baked {
        for l in 0..N {
            let i = first + l;
            if info[2 * i + 1] & FLAG_BAKED_TRANSFER != 0 {
                for (k, c) in cosine.iter_mut().enumerate() {
                    c.0[l] = transfer[n * i + k];
                }
            }
        }
    }
    let mut visibility = [math.splat(0.0); COEFFS];
    math.load_rows(&inputs.visibility[n * first..], n, &mut visibility);
    // The sun, as in the scalar path: the cosine and the visibility toward it on lanes, a
    // baked vertex's transfer toward it lane by lane; here, before the product, so the
    // visibility is not held in registers past it (after it, the shading took twice as long).
    // A `match`, not `Option::map`: its closure was not inlined into the instruction set's
    // build, and ran as a call without its features (half the stage's time).
    let sun = match &inputs.sun {
        None => None,
        Some(sun) => {
            let s = [
                math.splat(sun.direction[0]),
                math.splat(sun.direction[1]),
                math.splat(sun.direction[2]),
            ];
            let (zero, one) = (math.splat(0.0), math.splat(1.0));
            let cosine = math.max(normal[0] * s[0] + normal[1] * s[1] + normal[2] * s[2], zero);
            let visible = match inputs.sun_visibility {
                Some(v) => {
                    let mut visible = [zero];
                    math.load_rows(&v[first..], 1, &mut visible);
                    visible[0]
                }
                None => {
                    let mut visible = zero;
                    for (v, y) in visibility.iter().zip(&sun.basis[..n]) {
                        visible += *v * math.splat(*y);
                    }
                    math.select_lt(
                        visible,
                        zero,
                        zero,
                        math.select_lt(one, visible, one, visible),
                    )
                }
            };
            let mut facing = math.store(cosine);
            if let Some((info, transfer)) = inputs.baked {
                for (l, facing) in facing.0.iter_mut().enumerate() {
                    let i = first + l;
                    if info[2 * i + 1] & FLAG_BAKED_TRANSFER != 0 {
                        *facing = baked_facing(&transfer[n * i..][..n], &sun.basis[..n], *facing);
                    }
                }
            }
            Some((visible * math.load(facing), cosine))
        }
    };
    // The visibility window, after the sun has read the visibility (as the scalar path).
    for (v, factor) in visibility.iter_mut().zip(&inputs.window) {
        *v *= math.splat(*factor);
    }
    let mut weighted = [Lanes([0.0f32; N]); COEFFS];
    math.product(&stored(visibility), &cosine, &mut weighted);
    let weighted = weighted.map(|v| math.load(v));
    let dot = |light: &[f32], with: &[M::V; COEFFS]| {
        let mut sum = math.splat(0.0);
        for (x, y) in light.iter().zip(with) {
            sum += math.splat(*x) * *y;
        }
        sum
    };
    let mut albedo = [math.splat(0.0); 4];
    math.load_rows(&inputs.albedo[4 * first..], 4, &mut albedo);
    let mut out = [math.splat(0.0); 4];
    let mut largest_move = math.splat(0.0);
    for c in 0..3 {
        let light = &inputs.light[c * n..][..n];
        let mut incident = dot(light, &weighted);
        let mut unshadowed = dot(light, &lobe);
        if let Some((vertex_light, _)) = inputs.local {
            // Each lane's own light: dotted per lane, in the scalar order.
            let mut own = [math.splat(0.0); COEFFS];
            math.load_rows(&vertex_light[(3 * first + c) * n..], 3 * n, &mut own);
            let mut extra_incident = math.splat(0.0);
            let mut extra_unshadowed = math.splat(0.0);
            for k in 0..n {
                extra_incident += own[k] * weighted[k];
                extra_unshadowed += own[k] * lobe[k];
            }
            incident += extra_incident;
            unshadowed += extra_unshadowed;
        }
        if let (Some(record), Some((shadowed, cosine))) = (&inputs.sun, sun) {
            let irradiance = math.splat(record.irradiance[c]);
            incident += irradiance * shadowed;
            unshadowed += irradiance * cosine;
        }
        let scale = albedo[c] * math.splat(std::f32::consts::FRAC_1_PI);
        let moved;
        (out[c], moved) = clamp_lanes(math, scale * incident, scale * unshadowed);
        largest_move = math.max(largest_move, moved);
    }
    math.store_rows(&out, rgb);
    let largest_move = math.store(largest_move);
    for l in 0..N {
        clamped[l] = emit(
            inputs,
            first + l,
            &mut rgb[4 * l..4 * l + 4],
            largest_move.0[l],
        );
    }
}

/// [`clamp_channel`] on lanes, bit for bit but for a kept zero's sign, which `f32::max`
/// leaves unspecified (`f32::clamp` and `abs` by compares and selects, so NaN passes as it
/// does there).
#[inline(always)]
fn clamp_lanes<const N: usize, M: LaneMath<N>>(math: M, value: M::V, bound: M::V) -> (M::V, M::V) {
    let zero = math.splat(0.0);
    let top = math.max(bound, zero);
    let kept = math.select_lt(value, zero, zero, math.select_lt(top, value, top, value));
    let abs = |v: M::V| math.max(v, -v);
    let (moved, floor) = (abs(kept - value), math.max(abs(bound), math.splat(1e-3)));
    let limit = math.splat(CLAMP_TOLERANCE) * floor;
    (kept, math.select_lt(limit, moved, moved / floor, zero))
}

#[cfg(test)]
mod tests {
    use kernel_contract::kernels::BandWindow;

    use super::*;
    use sh_core::sampling::SplitMix64;

    /// Hanning factors of width `order + 2` per coefficient, as `run_shade` passes them.
    fn hanning(order: usize) -> [f32; 64] {
        let bands = sh_core::window::Window::Hanning.band_factors(order, order as f64 + 2.0);
        BandWindow::from_factors(&bands).per_coefficient()
    }

    /// Random inputs for `count` vertices at `order`, with baked and emissive vertices (the
    /// light's SH zero without `sh_light`), shaded through `window`; `scale_first` scales the visibility by the window before the
    /// kernel sees it.
    fn run_windowed(
        isa: Isa,
        order: usize,
        (count, local, sun, sh_light): (usize, bool, bool, bool),
        window: [f32; 64],
        scale_first: Option<[f32; 64]>,
    ) -> (Vec<f32>, Vec<u32>) {
        let n = num_coeffs(order);
        let mut rng = SplitMix64::new(order as u64 * 31 + count as u64);
        let mut v = |len: usize, lo: f64, hi: f64| -> Vec<f32> {
            (0..len).map(|_| rng.range(lo, hi) as f32).collect()
        };
        // Plausible vectors (a DC and smaller higher bands), so some vertices clamp and
        // some do not.
        let dc = |mut x: Vec<f32>, value: f32| {
            x.iter_mut().step_by(n).for_each(|c| *c = value);
            x
        };
        let mut visibility = dc(v(n * count, -0.6, 0.6), 2.5);
        if let Some(factors) = scale_first {
            for (k, x) in visibility.iter_mut().enumerate() {
                *x *= factors[k % n];
            }
        }
        let light = dc(v(3 * n, -0.3, 0.3), 1.0);
        let no_light = vec![0.0f32; 3 * n];
        let albedo = v(4 * count, 0.1, 0.9);
        let transfer = v(n * count, -0.5, 1.0);
        let vertex_light = v(3 * n * count, -0.1, 0.4);
        let emission: Vec<f32> = (0..4 * count)
            .map(|k| if k % 44 == 0 { 2.0 } else { 0.0 })
            .collect();
        let mut rng = SplitMix64::new(5);
        let normals: Vec<f32> = (0..count)
            .flat_map(|_| {
                let d = rng.direction();
                [d[0] as f32, d[1] as f32, d[2] as f32, 0.0]
            })
            .collect();
        let info: Vec<u32> = (0..count)
            .flat_map(|i| [0, if i % 3 == 0 { FLAG_BAKED_TRANSFER } else { 0 }])
            .collect();
        let inputs = ShadeInputs {
            order,
            visibility: &visibility,
            normals: &normals,
            albedo: &albedo,
            light: if sh_light { &light } else { &no_light },
            window,
            local: local.then_some((&vertex_light[..], &emission[..])),
            baked: Some((&info, &transfer)),
            sun: sun
                .then(|| {
                    let d = [0.3f32, -0.5, 0.8];
                    let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    Sun::new(
                        &kernel_contract::SunLight {
                            direction: d.map(|x| x / length),
                            irradiance: [2.0, 1.5, 1.0],
                            ..Default::default()
                        },
                        order,
                    )
                })
                .flatten(),
            sun_visibility: None,
        };
        let (mut out, mut clamped) = (vec![0.0; 4 * count], vec![0; count]);
        shade(isa, &inputs, &mut out, &mut clamped);
        (out, clamped)
    }

    /// `clamp_lanes` against `clamp_channel` over every pair of special and ordinary
    /// values (NaN, infinities, signed zeros, values at the tolerance), per lane: the same
    /// value and relative move, bit for bit.
    fn clamp_lanes_is_clamp_channel<M: LaneMath<8>>(math: M) {
        let tolerance = CLAMP_TOLERANCE;
        let specials = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
            1e-3,
            -1e-3,
            1e-30,
            1.0,
            -1.0,
            1.0 + tolerance,
            1.0 + 2.0 * tolerance,
            -tolerance * 1e-3,
            -2.0 * tolerance * 1e-3,
            2.5,
        ];
        for bound in specials {
            for values in specials.chunks(8) {
                let lanes = Lanes::<8>::from_fn(|k| values.get(k).copied().unwrap_or(0.5));
                let (kept, moved) =
                    clamp_lanes(math, math.load(lanes), math.load(Lanes::splat(bound)));
                let kept = math.store(kept);
                for k in 0..8 {
                    let (want, want_moved) = clamp_channel(lanes.0[k], bound);
                    // Bits, but a zero's sign: `f32::max(-0.0, 0.0)` may be either.
                    let same = if want == 0.0 {
                        kept.0[k] == 0.0
                    } else {
                        kept.0[k].to_bits() == want.to_bits()
                    };
                    assert!(
                        same,
                        "value {}, bound {bound}, {}: {} against {want}",
                        lanes.0[k],
                        std::any::type_name::<M>(),
                        kept.0[k]
                    );
                    assert_eq!(
                        math.store(moved).0[k].to_bits(),
                        want_moved.to_bits(),
                        "value {}, bound {bound}",
                        lanes.0[k]
                    );
                }
            }
        }
    }

    #[test]
    fn the_lanes_clamp_is_the_scalar_clamp_bit_for_bit() {
        clamp_lanes_is_clamp_channel(sh_core::lanes::Portable);
        let avx2 = sh_core::avx2::Avx2::detect()
            .expect("this CPU has no AVX2: the lanes clamp cannot be compared");
        clamp_lanes_is_clamp_channel(avx2);
    }

    /// Under a sun alone, an unoccluded vertex gets `albedo / pi * E max(0, n . s)`, a vertex
    /// whose visibility is zero toward the sun gets nothing (and is not counted as clamped),
    /// and a baked vertex its transfer toward the sun.
    #[test]
    fn the_sun_lights_by_the_cosine_and_the_visibility_toward_it() {
        sun_case(None);
    }

    /// With `sun_visibility` bound, the sun reads it in place of the visibility toward the
    /// sun: a vertex whose SH visibility is zero toward the sun is lit by its sun visibility.
    #[test]
    fn a_bound_sun_visibility_replaces_the_visibility_toward_the_sun() {
        sun_case(Some([0.75, 0.5, 0.0, 0.25]));
    }

    /// Four vertices under a sun alone, each four times (the lanes of every build); with
    /// `sun_visibility`, each vertex's sun visibility.
    fn sun_case(sun_visibility: Option<[f32; 4]>) {
        let order = 4;
        let n = num_coeffs(order);
        let s = [0.0f32, 0.6, 0.8];
        let record = kernel_contract::SunLight {
            direction: s,
            irradiance: [3.0, 2.0, 1.0],
            ..Default::default()
        };
        let normals = [0.0f32, 0.0, 1.0, 0.0].repeat(16);
        let mut visibility = vec![0.0f32; 4 * n];
        for v in [0, 2, 3] {
            visibility[v * n] = (4.0 * std::f32::consts::PI).sqrt();
        }
        // Vertex 3 is baked: its transfer is a constant 0.5 Y_00, below the cosine 0.8.
        let mut transfer = vec![0.0f32; 4 * n];
        transfer[3 * n] = 0.5;
        let info = [0, 0, 0, 0, 0, 0, 0, FLAG_BAKED_TRANSFER].repeat(4);
        let albedo = [0.5f32, 0.5, 0.5, 0.0].repeat(16);
        // Sixteen vertices, the four four times, so the lanes path of every set runs them.
        let (visibility, transfer) = (visibility.repeat(4), transfer.repeat(4));
        let light = vec![0.0f32; 3 * n];
        let bound = sun_visibility.map(|v| v.repeat(4));
        // Without a bound sun visibility, vertex 1's SH visibility (zero) shadows it.
        let seen = sun_visibility.unwrap_or([1.0, 0.0, 1.0, 1.0]);
        for isa in [Isa::Scalar].into_iter().chain(Isa::lanes_to_test()) {
            let inputs = ShadeInputs {
                order,
                visibility: &visibility,
                normals: &normals,
                albedo: &albedo,
                light: &light,
                window: hanning(order),
                local: None,
                baked: Some((&info, &transfer)),
                sun: Sun::new(&record, order),
                sun_visibility: bound.as_deref(),
            };
            let (mut out, mut clamped) = (vec![0.0; 64], vec![9; 16]);
            shade(isa, &inputs, &mut out, &mut clamped);
            let y00 = 0.5 / std::f32::consts::PI.sqrt();
            for (c, out) in (0..3).flat_map(|c| out.chunks_exact(16).map(move |o| (c, o))) {
                let lit = 0.5 / std::f32::consts::PI * record.irradiance[c] * 0.8;
                assert!(
                    (out[c] - seen[0] * lit).abs() < 1e-6,
                    "{}: {out:?}",
                    isa.name()
                );
                assert!((out[4 + c] - seen[1] * lit).abs() < 1e-6, "{}", isa.name());
                assert!((out[8 + c] - seen[2] * lit).abs() < 1e-6);
                let baked = 0.5 / std::f32::consts::PI * record.irradiance[c] * 0.5 * y00;
                assert!(
                    (out[12 + c] - seen[3] * baked).abs() < 1e-6,
                    "{}: {out:?}",
                    isa.name()
                );
            }
            assert_eq!(clamped, [0; 16], "{}", isa.name());
        }
    }

    #[test]
    fn the_lanes_path_shades_as_the_scalar_path_bit_for_bit() {
        let lanes = Isa::lanes_to_test();
        for order in 2..=8 {
            for (local, sun) in [(false, false), (true, false), (false, true), (true, true)] {
                let run =
                    |isa| run_windowed(isa, order, (203, local, sun, true), hanning(order), None);
                let (a, ca) = run(Isa::Scalar);
                let case = format!("order {order}, local lights {local}, sun {sun}");
                for &isa in &lanes {
                    let (b, cb) = run(isa);
                    assert_eq!(a, b, "{}, {case}", isa.name());
                    assert_eq!(ca, cb, "{}, {case}", isa.name());
                }
                assert!(ca.iter().any(|c| *c != 0) && ca.contains(&0), "{case}");
                // A clamped word is the relative move, beyond the tolerance.
                assert!(
                    ca.iter()
                        .filter(|c| **c != 0)
                        .all(|c| f32::from_bits(*c) > CLAMP_TOLERANCE),
                    "{case}"
                );
            }
        }
    }

    /// The window scales the visibility that weights the light (the same bits as scaling it
    /// beforehand) and not the visibility toward the sun (the same bits as no window), on
    /// every instruction set.
    #[test]
    fn the_window_weights_the_light_s_visibility_and_not_the_sun_s() {
        for isa in [Isa::Scalar].into_iter().chain(Isa::lanes_to_test()) {
            for order in [3, 4, 6] {
                let window = hanning(order);
                let case = format!("{}, order {order}", isa.name());
                // The SH light and local lights, no sun.
                let windowed = run_windowed(isa, order, (96, true, false, true), window, None);
                let none = BandWindow::NONE.per_coefficient();
                let scaled = run_windowed(isa, order, (96, true, false, true), none, Some(window));
                assert_eq!(windowed, scaled, "{case}");
                let unwindowed = run_windowed(isa, order, (96, true, false, true), none, None);
                assert_ne!(
                    windowed.0, unwindowed.0,
                    "{case}: the window changed nothing"
                );
                // The sun alone.
                let windowed = run_windowed(isa, order, (96, false, true, false), window, None);
                let unwindowed = run_windowed(isa, order, (96, false, true, false), none, None);
                assert_eq!(windowed, unwindowed, "{case}: sun");
            }
        }
    }
}
