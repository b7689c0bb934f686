//! A rasterizer with the rules GPUs follow, so the GPU backends can match it pixel for pixel.
//!
//! **Conventions** (those of wgpu and Vulkan with a y-up NDC as wgpu exposes it):
//! - Input vertices are in clip space `(x, y, z, w)`; visible points have `0 <= z <= w`.
//!   NDC is `(x, y, z) / w`; NDC `y` points up, framebuffer row 0 is the top.
//! - Screen position: `sx = (ndc.x + 1) / 2 * width`, `sy = (1 - ndc.y) / 2 * height`;
//!   pixel `(i, j)` has its center at `(i + 0.5, j + 0.5)`.
//! - Positions snap to a grid of 1/256 pixel (8 sub-pixel bits, the common hardware
//!   precision); edge functions are then evaluated exactly in integers.
//! - Top-left fill rule: a pixel center exactly on an edge belongs to the triangle only if the
//!   edge is a top edge (horizontal, the other vertex below it) or a left edge. Both
//!   windings are drawn (no culling).
//! - Attributes are interpolated perspective-correctly (barycentrics divided by `w`, then
//!   renormalised); depth `z / w` linearly in screen space.
//! - Depth test `less` against a buffer cleared to 1. Triangles are clipped against the near
//!   (`z >= 0`) and far (`z <= w`) planes; x and y need no clipping (edge functions and the
//!   screen bounds already confine coverage).
//! - Triangles are drawn in input order within each row band, so ties in depth keep the first.
//! - Multisampling (`samples` = 4): coverage, the fill rule and the depth test are evaluated at
//!   each of the standard sample positions (`kernel_contract::STANDARD_SAMPLE_POSITIONS_4X`,
//!   exact on the 1/256 grid); the colour is interpolated once per pixel at its center, even
//!   when the center lies outside the triangle (GPUs shade a multisampled pixel there unless
//!   asked for centroid or sample shading), and stored in every sample the triangle wins. The
//!   resolve is the mean of the samples; coverage is the fraction some triangle wrote.
//!
//! **Speed** (issue 19): bands of rows are drawn in parallel; within a band a triangle's rows
//! are scanned between exact bounds stepped from row to row (`RowSpans`), and on a CPU with
//! lanes ([`Frame::set_isa`]) a pixel's 4 samples are tested, interpolated and depth-tested
//! in the lanes of one SSE register (`Scan::run_lanes`) where the portable path
//! (`Scan::run_portable`, [`Isa::Scalar`]) loops over them: the same operations in the same
//! order, so every set draws the same bits (tested). A whole pass ([`render`]) clears no
//! colours: its resolve takes the clear colour where no triangle wrote a sample.

use rayon::prelude::*;
use sh_core::lanes::Isa;

/// A framebuffer of linear RGB and depth, `samples` of each per pixel.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Samples per pixel (1, or 4 at the standard positions).
    pub samples: usize,
    /// Per sample, row-major by pixel (row 0 at the top), then sample order. A sample no
    /// triangle wrote holds `clear` in a [`Frame::new`] frame; after [`render`] its colour is
    /// unspecified (the pass does not clear colours: its resolve, as [`Frame::resolve`],
    /// takes the clear colour wherever `covered` is false).
    pub color: Vec<[f32; 3]>,
    /// Depth per sample (NDC z), cleared to the far plane.
    pub depth: Vec<f32>,
    /// Whether a triangle wrote each sample.
    pub covered: Vec<bool>,
    /// The last draw's projected vertices, kept for the next (a fresh 48 MB per frame of the
    /// 1M-vertex plane cost more in page faults than the projection).
    screen: Vec<ScreenVertex>,
    /// The colour of the samples no triangle wrote.
    clear: [f32; 3],
    /// The instruction set the draws run on: [`Isa::Scalar`] for the portable path, any set
    /// with lanes for the one that tests a pixel's 4 samples in SSE lanes.
    isa: Isa,
}

impl Frame {
    /// A frame cleared to `clear` and the far depth.
    pub fn new(width: usize, height: usize, samples: usize, clear: [f32; 3]) -> Self {
        let n = width * height * samples;
        Self {
            width,
            height,
            samples,
            color: vec![clear; n],
            depth: vec![1.0; n],
            covered: vec![false; n],
            screen: Vec::new(),
            clear,
            isa: Isa::active(),
        }
    }

    /// This frame drawn on `isa` from now on (by default [`Isa::active`]): the same bits on
    /// every set. Panics when this CPU lacks `isa` ([`Isa::available`]).
    pub fn on(mut self, isa: Isa) -> Self {
        self.set_isa(isa);
        self
    }

    /// [`Frame::on`] in place.
    pub fn set_isa(&mut self, isa: Isa) {
        isa.assert_available();
        self.isa = isa;
    }

    /// Per pixel, the mean colour of its samples (the clear colour where no triangle wrote
    /// one) and the fraction covered.
    pub fn resolve(&self) -> (Vec<[f32; 3]>, Vec<f32>) {
        let pixels = self.width * self.height;
        let (mut color, mut coverage) = (vec![[0.0; 3]; pixels], vec![0.0; pixels]);
        let chunk = 1 << 12;
        color
            .par_chunks_mut(chunk)
            .zip(coverage.par_chunks_mut(chunk))
            .enumerate()
            .for_each(|(k, (color, coverage))| {
                let samples = k * chunk * self.samples..;
                resolve_into(
                    self.samples,
                    (&self.color[samples.clone()], &self.covered[samples]),
                    self.clear,
                    (color, coverage),
                );
            });
        (color, coverage)
    }
}

/// The resolve of the samples' colours and coverage (`samples` per pixel) into as many
/// pixels as `pixels` holds: the mean colour (a sample not covered counting as `clear`) and
/// the fraction covered.
fn resolve_into(samples: usize, band: (&[[f32; 3]], &[bool]), clear: [f32; 3], pixels: Pixels<'_>) {
    match samples {
        1 => resolve_pixels::<1>(band, clear, pixels),
        4 => resolve_pixels::<4>(band, clear, pixels),
        _ => unreachable!("1 or 4 samples per pixel"),
    }
}

/// [`resolve_into`] for `S` samples per pixel.
#[inline]
fn resolve_pixels<const S: usize>(
    (color, covered): (&[[f32; 3]], &[bool]),
    clear: [f32; 3],
    (pixels, coverage): Pixels<'_>,
) {
    let scale = 1.0 / S as f32;
    let samples = color.chunks_exact(S).zip(covered.chunks_exact(S));
    for ((pixel, coverage), (color, covered)) in pixels.iter_mut().zip(coverage).zip(samples) {
        let mut sum = [0.0f32; 3];
        let mut count = 0u32;
        for (c, covered) in color.iter().zip(covered) {
            let c = if *covered { c } else { &clear };
            for k in 0..3 {
                sum[k] += c[k];
            }
            count += *covered as u32;
        }
        *pixel = sum.map(|v| v * scale);
        *coverage = count as f32 * scale;
    }
}

/// A vertex after clipping: clip position and attributes.
#[derive(Clone, Copy, Debug)]
struct ClipVertex {
    clip: [f32; 4],
    color: [f32; 3],
}

fn lerp(a: &ClipVertex, b: &ClipVertex, t: f32) -> ClipVertex {
    ClipVertex {
        clip: std::array::from_fn(|k| a.clip[k] + t * (b.clip[k] - a.clip[k])),
        color: std::array::from_fn(|k| a.color[k] + t * (b.color[k] - a.color[k])),
    }
}

/// Sutherland-Hodgman against `distance(v) >= 0`.
fn clip_polygon(
    polygon: Vec<ClipVertex>,
    distance: impl Fn(&ClipVertex) -> f32,
) -> Vec<ClipVertex> {
    let mut out = Vec::with_capacity(polygon.len() + 2);
    for k in 0..polygon.len() {
        let (a, b) = (&polygon[k], &polygon[(k + 1) % polygon.len()]);
        let (da, db) = (distance(a), distance(b));
        if da >= 0.0 {
            out.push(*a);
        }
        if (da >= 0.0) != (db >= 0.0) {
            out.push(lerp(a, b, da / (da - db)));
        }
    }
    out
}

/// Sub-pixel bits of the snapped positions.
pub const SUBPIXEL_BITS: u32 = 8;
const SUBPIXEL: f32 = (1 << SUBPIXEL_BITS) as f32;

/// A draw's vertices, four floats each.
#[derive(Clone, Copy, Debug)]
pub enum Vertices<'a> {
    /// Clip-space positions.
    Clip(&'a [[f32; 4]]),
    /// Positions (`w` ignored) under a column-major view-projection, applied per vertex as
    /// a vertex shader does.
    Transformed {
        /// Positions `(x, y, z, _)`.
        positions: &'a [[f32; 4]],
        /// Column-major 4x4 matrix.
        view_projection: &'a [f32; 16],
    },
}

impl Vertices<'_> {
    fn len(&self) -> usize {
        match self {
            Vertices::Clip(clip) => clip.len(),
            Vertices::Transformed { positions, .. } => positions.len(),
        }
    }

    #[inline]
    fn clip(&self, i: usize) -> [f32; 4] {
        match self {
            Vertices::Clip(clip) => clip[i],
            Vertices::Transformed {
                positions,
                view_projection: m,
            } => {
                let p = positions[i];
                crate::kernels::transform(m, [p[0], p[1], p[2], 1.0])
            }
        }
    }
}

/// A vertex colour: `[r, g, b]`, or `[r, g, b, _]` as the GPU buffers hold it.
pub trait Rgb: Copy + Sync {
    /// The colour's `[r, g, b]`.
    fn rgb(self) -> [f32; 3];
}

impl Rgb for [f32; 3] {
    fn rgb(self) -> [f32; 3] {
        self
    }
}

impl Rgb for [f32; 4] {
    fn rgb(self) -> [f32; 3] {
        [self[0], self[1], self[2]]
    }
}

/// A vertex on screen: snapped position, `1/w`, depth, and whether it lies between the near
/// and far planes (a triangle of three such needs no clipping). Its colour over `w` is made
/// only for the triangles that reach a sample ([`ScreenVertex::color_over_w`]): a mesh finer
/// than the pixels draws few of its vertices, and the 1M-vertex plane's projection spent its
/// time writing and reading memory.
#[derive(Clone, Copy, Debug, Default)]
struct ScreenVertex {
    x: i64,
    y: i64,
    inv_w: f32,
    depth: f32,
    unclipped: bool,
}

impl ScreenVertex {
    /// `color` over this vertex's `w`.
    #[inline]
    fn color_over_w(&self, color: [f32; 3]) -> [f32; 3] {
        color.map(|c| c * self.inv_w)
    }
}

/// A triangle ready to scan: its vertices on screen and the pixels it may touch.
struct ScreenTriangle {
    x: [i64; 3],
    y: [i64; 3],
    inv_w: [f32; 3],
    depth: [f32; 3],
    color_over_w: [[f32; 3]; 3],
    /// Rows (pixel indices) the triangle may touch.
    rows: (usize, usize),
    columns: (usize, usize),
}

/// `v.round() as i64` (half away from zero) without a call into libm: the x86-64 baseline
/// has no rounding instruction, and this runs twice per vertex. Exact: `v - trunc(v)` is
/// representable for every finite `v`, and NaN gives 0 as `as` does.
#[inline]
fn round_half_away(v: f32) -> i64 {
    let whole = v as i64;
    let fraction = v - whole as f32;
    if fraction >= 0.5 {
        whole + 1
    } else if fraction <= -0.5 {
        whole - 1
    } else {
        whole
    }
}

fn project(clip: [f32; 4], width: usize, height: usize) -> ScreenVertex {
    let [cx, cy, cz, cw] = clip;
    let iw = 1.0 / cw;
    let sx = (cx * iw + 1.0) * 0.5 * width as f32;
    let sy = (1.0 - cy * iw) * 0.5 * height as f32;
    ScreenVertex {
        x: round_half_away(sx * SUBPIXEL),
        y: round_half_away(sy * SUBPIXEL),
        inv_w: iw,
        depth: cz * iw,
        // The tests the clipping makes: such a vertex passes both planes unchanged.
        unclipped: cz >= 0.0 && cw - cz >= 0.0,
    }
}

/// The bounding box `(min, max)` of snapped corners (grid units, inclusive).
#[inline(always)]
fn snapped_box(corners: [[i64; 2]; 3]) -> ([i64; 2], [i64; 2]) {
    let (x, y) = (corners.map(|c| c[0]), corners.map(|c| c[1]));
    (
        [x[0].min(x[1]).min(x[2]), y[0].min(y[1]).min(y[2])],
        [x[0].max(x[1]).max(x[2]), y[0].max(y[1]).max(y[2])],
    )
}

/// The largest sample position `k step + offset` (one pixel `step`, grid units) at most `v`:
/// the floor to a multiple of the power-of-two step by clearing the low bits, exact for
/// negative values too (this runs for every triangle of a mesh).
#[inline(always)]
fn last_sample_at_most(v: i64, offset: i64) -> i64 {
    ((v - offset) & !((1i64 << SUBPIXEL_BITS) - 1)) + offset
}

/// Whether some sample position (`offsets` from each pixel's corner, in grid units) lies in
/// the box `[min_x, max_x] x [min_y, max_y]` (grid units, inclusive).
#[inline(always)]
fn box_holds_a_sample(min: [i64; 2], max: [i64; 2], offsets: &[[i64; 2]]) -> bool {
    // Some `k step + o` in `[lo, hi]`: the largest one at most `hi` is at least `lo`.
    // Without branches (`&` and `|`, not `&&` and `any`): over a mesh finer than the pixels
    // the outcome is close to random, and an early exit would be mispredicted.
    let spans = |lo: i64, hi: i64, o: i64| last_sample_at_most(hi, o) >= lo;
    offsets.iter().fold(false, |held, &[ox, oy]| {
        held | (spans(min[0], max[0], ox) & spans(min[1], max[1], oy))
    })
}

/// A triangle's three edge functions, oriented counter-clockwise in screen space (y down)
/// so that all three are positive inside: the scan's and [`covers_a_sample`]'s one
/// definition of which samples a triangle covers.
#[derive(Clone, Copy)]
struct Edges {
    /// The permutation of the corners (for the attributes).
    order: [usize; 3],
    /// The corners in that order.
    x: [i64; 3],
    y: [i64; 3],
    /// Edge `k` runs from corner `k + 1` to `k + 2` and weighs corner `k`: its value at
    /// `(cx, cy)` is `a[k] (cx - x0) + b[k] (cy - y0)`, `(x0, y0)` its start.
    a: [i64; 3],
    b: [i64; 3],
    /// The fill rule: -1 for an edge whose samples on it are outside.
    bias: [i64; 3],
    /// Twice the area (positive).
    area: i64,
}

impl Edges {
    /// The edges of the triangle with snapped corners `(x[k], y[k])` (grid units).
    #[inline(always)]
    fn of(x: [i64; 3], y: [i64; 3]) -> Self {
        let area = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0]);
        let order: [usize; 3] = if area > 0 { [0, 1, 2] } else { [0, 2, 1] };
        let (px, py) = (order.map(|k| x[k]), order.map(|k| y[k]));
        let ends = |k: usize| ((k + 1) % 3, (k + 2) % 3);
        // Top-left rule: with y down and this orientation, a top edge goes right (dy = 0,
        // dx > 0) and a left edge goes up (dy < 0). Other edges exclude their samples.
        let bias: [i64; 3] = std::array::from_fn(|k| {
            let (s, e) = ends(k);
            let (dx, dy) = (px[e] - px[s], py[e] - py[s]);
            if (dy == 0 && dx > 0) || dy < 0 {
                0
            } else {
                -1
            }
        });
        // Edge functions are affine in the sample position: e(x, y) = a x + b y + c.
        Edges {
            order,
            x: px,
            y: py,
            a: std::array::from_fn(|k| -(py[ends(k).1] - py[ends(k).0])),
            b: std::array::from_fn(|k| px[ends(k).1] - px[ends(k).0]),
            bias,
            area: area.abs(),
        }
    }

    /// Edge `k`'s value at `(cx, cy)` (positive to the right of its direction).
    #[inline(always)]
    fn value(&self, k: usize, cx: i64, cy: i64) -> i64 {
        let start = (k + 1) % 3;
        self.b[k] * (cy - self.y[start]) + self.a[k] * (cx - self.x[start])
    }
}

/// Whether a triangle (snapped corners) whose bounding box holds a sample covers one:
/// for a box narrower than a pixel both ways (at most one sample of each of the pixel's
/// `offsets` in it), each such sample tested against the three edges with the scan's fill
/// rule ([`Edges`]), so `false` only where the scan would write nothing; `true` for larger
/// boxes. On a mesh finer than the pixels most triangles whose box holds a sample cover none,
/// and assembling and scanning each (once per band it touches) cost several times this
/// test, made once when binning.
#[inline(always)]
fn covers_a_sample(corners: [[i64; 2]; 3], offsets: &[[i64; 2]]) -> bool {
    let (min, max) = snapped_box(corners);
    let pixel = 1i64 << SUBPIXEL_BITS;
    if max[0] - min[0] >= pixel || max[1] - min[1] >= pixel {
        return true;
    }
    let edges = Edges::of(corners.map(|c| c[0]), corners.map(|c| c[1]));
    offsets.iter().fold(false, |covered, &[ox, oy]| {
        // The one sample of this offset at most `max`, on both axes.
        let (sx, sy) = (
            last_sample_at_most(max[0], ox),
            last_sample_at_most(max[1], oy),
        );
        let biased = |k: usize| edges.value(k, sx, sy) + edges.bias[k];
        covered | ((sx >= min[0]) & (sy >= min[1]) & ((biased(0) | biased(1) | biased(2)) >= 0))
    })
}

/// The triangle of three projected vertices, `None` when it has no area or its bounding box
/// holds no sample (most triangles of a mesh finer than the pixels: measured, 2M triangles
/// over 320 x 180 pixels).
#[inline]
fn assemble(
    v: [ScreenVertex; 3],
    colors: [[f32; 3]; 3],
    width: usize,
    height: usize,
    offsets: &[[i64; 2]],
) -> Option<ScreenTriangle> {
    let (rows, columns) = bounds(v.map(|v| [v.x, v.y]), width, height, offsets)?;
    Some(ScreenTriangle {
        x: v.map(|v| v.x),
        y: v.map(|v| v.y),
        inv_w: v.map(|v| v.inv_w),
        depth: v.map(|v| v.depth),
        color_over_w: [0, 1, 2].map(|k| v[k].color_over_w(colors[k])),
        rows,
        columns,
    })
}

/// The rows and columns a triangle with these snapped corners may touch, `None` when it has
/// no area or its bounding box holds no sample.
#[inline(always)]
fn bounds(
    corners: [[i64; 2]; 3],
    width: usize,
    height: usize,
    offsets: &[[i64; 2]],
) -> Option<((usize, usize), (usize, usize))> {
    let x = corners.map(|c| c[0]);
    let y = corners.map(|c| c[1]);
    let ([min_x, min_y], [max_x, max_y]) = snapped_box(corners);
    // The box first: it rejects most triangles of a mesh finer than the pixels.
    if !box_holds_a_sample([min_x, min_y], [max_x, max_y], offsets) {
        return None;
    }
    let area = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0]);
    if area == 0 {
        return None;
    }
    // The pixels whose centers lie within half a pixel of the box, in integers (this runs
    // twice per triangle; a float-to-usize conversion per bound showed in the profile):
    // `floor(v - 1/2)` and `ceil(v + 1/2)` in pixels by arithmetic shifts of grid units.
    let half = half_step();
    let below =
        |v: i64, limit: usize| ((v - half) >> SUBPIXEL_BITS).clamp(0, limit as i64) as usize;
    let above = |v: i64, limit: usize| {
        ((v + half + (1 << SUBPIXEL_BITS) - 1) >> SUBPIXEL_BITS).clamp(0, limit as i64) as usize
    };
    let columns = (below(min_x, width), above(max_x, width));
    let rows = (below(min_y, height), above(max_y, height));
    if rows.0 >= rows.1 || columns.0 >= columns.1 {
        return None;
    }
    Some((rows, columns))
}

impl ScreenTriangle {
    /// Draws the triangle's samples in rows `band_rows` (`band_rows.0..band_rows.1`) of the
    /// band's samples (`offsets`: the sample positions in 1/256 pixel from the pixel's
    /// corner).
    fn draw_band(
        &self,
        width: usize,
        band_rows: (usize, usize),
        offsets: &[[i64; 2]],
        band: Band<'_>,
        isa: Isa,
    ) {
        let samples = offsets.len();
        let band_start = band_rows.0;
        let (row_lo, row_hi) = (self.rows.0.max(band_start), self.rows.1.min(band_rows.1));
        if row_lo >= row_hi {
            return;
        }
        let edges = Edges::of(self.x, self.y);
        let Edges {
            order,
            x: px,
            y: py,
            a,
            b,
            bias,
            area,
        } = edges;
        // On the stack: this runs per triangle and band.
        let mut steps = [[0i64; 3]; 4];
        for (step, [ox, oy]) in steps.iter_mut().zip(offsets) {
            *step = std::array::from_fn(|k| a[k] * ox + b[k] * oy);
        }
        let center_step: [i64; 3] = std::array::from_fn(|k| (a[k] + b[k]) * half_step());
        let step = 1i64 << SUBPIXEL_BITS;
        let scan = Scan {
            width,
            band_start,
            rows: (row_lo, row_hi),
            columns: self.columns,
            corner_at_origin: std::array::from_fn(|k| edges.value(k, 0, 0)),
            per_row: b.map(|b| b * step),
            per_column: a.map(|a| a * step),
            center_step,
            bias,
            area: area as f32,
            fits_i32: edge_values_fit_i32(px, py),
            depth: order.map(|k| self.depth[k]),
            inv_w: order.map(|k| self.inv_w[k]),
            color_over_w: order.map(|k| self.color_over_w[k]),
        };
        match samples {
            1 => scan.run::<1>([steps[0]], band, isa),
            4 => scan.run::<4>([steps[0], steps[1], steps[2], steps[3]], band, isa),
            _ => unreachable!("1 or 4 samples per pixel"),
        }
    }
}

/// A band's samples: colour, depth and whether a triangle wrote each.
type Band<'a> = (&'a mut [[f32; 3]], &'a mut [f32], &'a mut [bool]);

/// One triangle's scan of one band's rows, its edges oriented so all three are positive
/// inside and its attributes in the same (permuted) vertex order.
struct Scan {
    width: usize,
    band_start: usize,
    /// Rows of the band the triangle may touch, `rows.0..rows.1`.
    rows: (usize, usize),
    columns: (usize, usize),
    /// Each edge function at the grid's origin (the frame's top-left corner).
    corner_at_origin: [i64; 3],
    /// Each edge function's step per pixel down and across.
    per_row: [i64; 3],
    per_column: [i64; 3],
    /// From a pixel's corner to its center.
    center_step: [i64; 3],
    /// The fill rule: -1 for an edge whose samples on it are outside.
    bias: [i64; 3],
    area: f32,
    /// Whether every edge value the scan meets, at any sample of a pixel it visits and with
    /// its bias, fits in `i32`.
    fits_i32: bool,
    depth: [f32; 3],
    inv_w: [f32; 3],
    color_over_w: [[f32; 3]; 3],
}

impl Scan {
    /// The samples (each `sample_step` from a pixel's corner) the triangle covers and wins
    /// the depth test at: on a set with lanes, 4 samples whose edge values fit in `i32`
    /// ([`Scan::fits_i32`]: all but triangles over a hundred pixels across) run
    /// [`Scan::run_lanes`], the rest [`Scan::run_portable`]; the same bits either way.
    #[inline]
    fn run<const S: usize>(&self, sample_step: [[i64; 3]; S], band: Band<'_>, isa: Isa) {
        #[cfg(target_arch = "x86_64")]
        if let (true, true, Ok(four)) = (isa.has_lanes(), self.fits_i32, sample_step[..].try_into())
        {
            // SAFETY: the frame's `isa` is one this CPU has (`Frame::set_isa`), and every
            // set with lanes has AVX2 and FMA.
            unsafe { self.run_lanes(four, band) };
            return;
        }
        // Only x86-64 has a lanes build.
        #[cfg(not(target_arch = "x86_64"))]
        let _ = isa;
        self.run_portable(sample_step, band)
    }

    /// [`Scan::run_portable`] for 4 samples whose edge values fit in `i32`, the samples of
    /// a pixel in the 4 lanes of SSE registers (in VEX encodings): per pixel 3 integer adds
    /// step the edge values, one compare finds the samples inside, 3 conversions and
    /// divisions make their barycentrics, the depth test of the 4 is one compare and one
    /// blend, and a pixel's colour 2 divisions. The same operations per sample in the same
    /// order as the portable path (an `i32` converts to the f32 its `i64` converts to), so
    /// the same bits. (The per-sample loop it replaced spent its time in scalar conversions
    /// and divisions, 12 of each per pixel, and in branches on each sample.)
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_lanes(&self, sample_step: [[i64; 3]; 4], (color, depth, covered): Band<'_>) {
        use std::arch::x86_64::*;
        let best: [i64; 3] =
            std::array::from_fn(|k| sample_step.iter().map(|d| d[k]).max().unwrap_or(0));
        let lanes =
            |v: [i64; 4]| _mm_setr_epi32(v[0] as i32, v[1] as i32, v[2] as i32, v[3] as i32);
        let steps: [__m128i; 3] = std::array::from_fn(|k| lanes(sample_step.map(|d| d[k])));
        let bias = self.bias.map(|b| _mm_set1_epi32(b as i32));
        let per_column = self.per_column.map(|a| _mm_set1_epi32(a as i32));
        let area = _mm_set1_ps(self.area);
        let depths = self.depth.map(|d| _mm_set1_ps(d));
        let (zero, one, outside) = (_mm_setzero_ps(), _mm_set1_ps(1.0), _mm_set1_epi32(-1));
        // The pixel's colour as `Scan::center_color` makes it, the channels in lanes 0-2.
        let center_step = lanes([0, 1, 2, 0].map(|k| self.center_step[k]));
        let inv_w = self.inv_w.map(|v| _mm_set1_ps(v));
        let color_over_w = self.color_over_w.map(|[r, g, b]| _mm_setr_ps(r, g, b, 0.0));
        let center_color = |corner: [i64; 3]| -> [f32; 3] {
            let corner = _mm_add_epi32(lanes([corner[0], corner[1], corner[2], 0]), center_step);
            let bary = _mm_div_ps(_mm_cvtepi32_ps(corner), area);
            let b: [__m128; 3] = [
                _mm_shuffle_ps::<0b00_00_00_00>(bary, bary),
                _mm_shuffle_ps::<0b01_01_01_01>(bary, bary),
                _mm_shuffle_ps::<0b10_10_10_10>(bary, bary),
            ];
            let weighted = |v: [__m128; 3]| {
                _mm_add_ps(
                    _mm_add_ps(_mm_mul_ps(b[0], v[0]), _mm_mul_ps(b[1], v[1])),
                    _mm_mul_ps(b[2], v[2]),
                )
            };
            let rgb = _mm_div_ps(weighted(color_over_w), weighted(inv_w));
            let mut out = [0.0f32; 4];
            // SAFETY: `out` is 4 f32.
            unsafe { _mm_storeu_ps(out.as_mut_ptr(), rgb) };
            [out[0], out[1], out[2]]
        };
        let first = self.columns.0;
        for (row, start, (lo, hi)) in self.row_spans(best) {
            let mut corner: [i64; 3] = std::array::from_fn(|k| start[k] + self.per_column[k] * lo);
            let mut w: [__m128i; 3] =
                std::array::from_fn(|k| _mm_add_epi32(_mm_set1_epi32(corner[k] as i32), steps[k]));
            let row_slot = (row - self.band_start) * self.width;
            for col in first + lo as usize..first + hi as usize {
                let (here, here_w) = (corner, w);
                for k in 0..3 {
                    corner[k] += self.per_column[k];
                    w[k] = _mm_add_epi32(w[k], per_column[k]);
                }
                let biased = _mm_or_si128(
                    _mm_or_si128(
                        _mm_add_epi32(here_w[0], bias[0]),
                        _mm_add_epi32(here_w[1], bias[1]),
                    ),
                    _mm_add_epi32(here_w[2], bias[2]),
                );
                let inside = _mm_castsi128_ps(_mm_cmpgt_epi32(biased, outside));
                let bary = here_w.map(|w| _mm_div_ps(_mm_cvtepi32_ps(w), area));
                let z = _mm_add_ps(
                    _mm_add_ps(
                        _mm_mul_ps(bary[0], depths[0]),
                        _mm_mul_ps(bary[1], depths[1]),
                    ),
                    _mm_mul_ps(bary[2], depths[2]),
                );
                let slot = (row_slot + col) * 4;
                let pixel_depths: &mut [f32; 4] =
                    (&mut depth[slot..slot + 4]).try_into().expect("4 samples");
                // SAFETY: `pixel_depths` is 4 f32 (an unaligned load is allowed).
                let old = unsafe { _mm_loadu_ps(pixel_depths.as_ptr()) };
                // Written so a NaN depth fails the test.
                let in_range = _mm_and_ps(_mm_cmpge_ps(z, zero), _mm_cmple_ps(z, one));
                let wins = _mm_and_ps(_mm_and_ps(inside, _mm_cmplt_ps(z, old)), in_range);
                let won = _mm_movemask_ps(wins);
                if won == 0 {
                    continue;
                }
                let new = _mm_or_ps(_mm_and_ps(wins, z), _mm_andnot_ps(wins, old));
                // SAFETY: as the load.
                unsafe { _mm_storeu_ps(pixel_depths.as_mut_ptr(), new) };
                let rgb = center_color(here);
                for s in 0..4 {
                    if won & (1 << s) != 0 {
                        color[slot + s] = rgb;
                        covered[slot + s] = true;
                    }
                }
            }
        }
    }

    /// The portable path: per pixel, the coverage and depths of all `S` samples, then the
    /// pixel skipped or its colour made once and stored in the samples it won.
    #[inline]
    fn run_portable<const S: usize>(
        &self,
        sample_step: [[i64; 3]; S],
        (color, depth, covered): Band<'_>,
    ) {
        // The most any sample adds to an edge: a pixel whose best sample is outside an edge
        // is skipped whole.
        let best: [i64; 3] =
            std::array::from_fn(|k| sample_step.iter().map(|d| d[k]).max().unwrap_or(0));
        let bias = self.bias;
        let first = self.columns.0;
        let [d0, d1, d2] = self.depth;
        let area = self.area;
        for (row, start, (lo, hi)) in self.row_spans(best) {
            let mut corner: [i64; 3] = std::array::from_fn(|k| start[k] + self.per_column[k] * lo);
            let row_slot = (row - self.band_start) * self.width;
            for col in first + lo as usize..first + hi as usize {
                let here = corner;
                for (corner, per_column) in corner.iter_mut().zip(self.per_column) {
                    *corner += per_column;
                }
                debug_assert!((0..3).all(|k| here[k] + best[k] + self.bias[k] >= 0));
                let slot = (row_slot + col) * S;
                let depths: &mut [f32; S] =
                    (&mut depth[slot..slot + S]).try_into().expect("S samples");
                let mut z = [0.0f32; S];
                let wins: [bool; S] = std::array::from_fn(|s| {
                    let w: [i64; 3] = std::array::from_fn(|k| here[k] + sample_step[s][k]);
                    // Inside every edge: no sign bit in any biased edge value.
                    let inside = ((w[0] + bias[0]) | (w[1] + bias[1]) | (w[2] + bias[2])) >= 0;
                    let bary = w.map(|v| v as f32 / area);
                    z[s] = bary[0] * d0 + bary[1] * d1 + bary[2] * d2;
                    // Written so a NaN depth fails the test.
                    inside & (z[s] < depths[s]) & (z[s] >= 0.0) & (z[s] <= 1.0)
                });
                if !wins.contains(&true) {
                    continue;
                }
                let rgb = self.center_color(here);
                for s in 0..S {
                    if wins[s] {
                        depths[s] = z[s];
                        color[slot + s] = rgb;
                        covered[slot + s] = true;
                    }
                }
            }
        }
    }

    /// The colour at the center of the pixel whose corner has edge values `corner`
    /// (extrapolated when the center lies outside the triangle), perspective-correct.
    #[inline]
    fn center_color(&self, corner: [i64; 3]) -> [f32; 3] {
        let bary: [f32; 3] =
            std::array::from_fn(|k| (corner[k] + self.center_step[k]) as f32 / self.area);
        let inv_w = bary[0] * self.inv_w[0] + bary[1] * self.inv_w[1] + bary[2] * self.inv_w[2];
        std::array::from_fn(|c| {
            (bary[0] * self.color_over_w[0][c]
                + bary[1] * self.color_over_w[1][c]
                + bary[2] * self.color_over_w[2][c])
                / inv_w
        })
    }
}

/// Whether every edge function of the triangle with these corners (grid units) fits in
/// `i32`, biased, at every sample of a pixel a scan visits: those pixels lie in the
/// triangle's bounding box widened by half a pixel, their samples within a pixel of it, so
/// every sample is within 2 pixels of a corner along each axis while every edge's steps
/// per grid unit are at most the box's height and width: `|e| <= h (w + 2 px) + w (h + 2
/// px)`.
fn edge_values_fit_i32(x: [i64; 3], y: [i64; 3]) -> bool {
    let margin = 2 << SUBPIXEL_BITS;
    let w = x.iter().max().unwrap_or(&0) - x.iter().min().unwrap_or(&0);
    let h = y.iter().max().unwrap_or(&0) - y.iter().min().unwrap_or(&0);
    let bound = h
        .saturating_mul(w + margin)
        .saturating_add(w.saturating_mul(h + margin));
    bound < i32::MAX as i64 - 1
}

/// The rows of a scan that hold pixels to visit, each with its edge values at the corner of
/// its first column and its span `[lo, hi)` of columns (from the first): those where every
/// edge `k` may hold a sample, `start[k] + per_column[k] t + best[k] + bias[k] >= 0`
/// (`best[k]`: the most a sample adds to edge `k`). Exact integer bounds, so the columns are
/// those a test per pixel keeps, found without a division per row: per edge, the floor of
/// its value at the first column over its slope is stepped from row to row as a quotient
/// and a remainder (the three divisions per row it replaced were a tenth of the default
/// scene's raster pass).
struct RowSpans {
    rows: std::ops::Range<usize>,
    columns: i64,
    /// Each edge's value at the current row's first column.
    start: [i64; 3],
    per_row: [i64; 3],
    edges: [EdgeSpan; 3],
}

/// One edge's bound on a row's span: with `d` its slope per column's size (1 for a flat
/// edge), `q = floor(v / d)` and `r = v - q d` of its biased best value `v` at the first
/// column; a rising edge bounds `lo` by `-q`, a falling one `hi` by `q + 1`, and a flat one
/// empties the row when `q < 0`.
#[derive(Clone, Copy)]
struct EdgeSpan {
    slope: std::cmp::Ordering,
    q: i64,
    r: i64,
    d: i64,
    step_q: i64,
    step_r: i64,
}

impl EdgeSpan {
    /// The bound at the first row; with `more_rows`, stepped to the next rows (a scan of one
    /// row, most of a fine mesh's, spares the division).
    fn new(value: i64, per_column: i64, per_row: i64, more_rows: bool) -> Self {
        let d = per_column.abs().max(1);
        let per_row = if more_rows { per_row } else { 0 };
        Self {
            slope: per_column.cmp(&0),
            q: value.div_euclid(d),
            r: value.rem_euclid(d),
            d,
            step_q: per_row.div_euclid(d),
            step_r: per_row.rem_euclid(d),
        }
    }

    /// To the next row: the value grows by `per_row`.
    #[inline]
    fn step(&mut self) {
        self.q += self.step_q;
        self.r += self.step_r;
        if self.r >= self.d {
            self.r -= self.d;
            self.q += 1;
        }
    }
}

impl Scan {
    /// The rows to visit (`RowSpans`), given the most a sample adds to each edge.
    fn row_spans(&self, best: [i64; 3]) -> RowSpans {
        let (row, first) = (self.rows.0 as i64, self.columns.0 as i64);
        let more_rows = self.rows.1 > self.rows.0 + 1;
        let start: [i64; 3] = std::array::from_fn(|k| {
            self.corner_at_origin[k] + self.per_row[k] * row + self.per_column[k] * first
        });
        RowSpans {
            rows: self.rows.0..self.rows.1,
            columns: (self.columns.1 - self.columns.0) as i64,
            start,
            per_row: self.per_row,
            edges: std::array::from_fn(|k| {
                let value = start[k] + best[k] + self.bias[k];
                EdgeSpan::new(value, self.per_column[k], self.per_row[k], more_rows)
            }),
        }
    }
}

impl Iterator for RowSpans {
    /// The row, its edge values at its first column, and its span.
    type Item = (usize, [i64; 3], (i64, i64));

    #[inline]
    fn next(&mut self) -> Option<Self::Item> {
        use std::cmp::Ordering;
        for row in self.rows.by_ref() {
            let start = self.start;
            let (mut lo, mut hi, mut empty) = (0i64, self.columns, false);
            for (k, edge) in self.edges.iter_mut().enumerate() {
                match edge.slope {
                    Ordering::Greater => lo = lo.max(-edge.q),
                    Ordering::Less => hi = hi.min(edge.q + 1),
                    Ordering::Equal => empty |= edge.q < 0,
                }
                edge.step();
                self.start[k] += self.per_row[k];
            }
            if !empty && lo < hi {
                return Some((row, start, (lo, hi)));
            }
        }
        None
    }
}

/// Half a pixel in grid units.
const fn half_step() -> i64 {
    1i64 << (SUBPIXEL_BITS - 1)
}

/// Triangles of one band in one run of the input, in input order.
#[derive(Clone, Copy)]
enum Binned {
    /// An input triangle that needs no clipping, by index: assembled again when drawn (cheap
    /// from its projected vertices, and the frame never holds a record per triangle).
    Whole(u32),
    /// A piece of a clipped triangle, by index into its run's pieces.
    Piece(u32),
}

/// A run of input triangles binned to bands, and the pieces of those it had to clip.
struct Run {
    bins: Vec<Vec<Binned>>,
    pieces: Vec<ScreenTriangle>,
}

/// What the binning of triangles to bands reads.
struct Binning<'a, C: Rgb> {
    screen: &'a [ScreenVertex],
    vertices: Vertices<'a>,
    colors: &'a [C],
    width: usize,
    height: usize,
    offsets: &'a [[i64; 2]],
    bands: usize,
}

impl<C: Rgb> Binning<'_, C> {
    /// The run of triangles `chunk` (the first one input triangle `first`) binned, on `isa`.
    fn run(&self, isa: Isa, first: usize, chunk: &[[u32; 3]]) -> Run {
        #[cfg(target_arch = "x86_64")]
        if isa.has_lanes() {
            // SAFETY: the frame's `isa` is one this CPU has (`Frame::set_isa`), and every
            // set with lanes has AVX2 and FMA.
            return unsafe { self.run_avx2(first, chunk) };
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = isa;
        self.run_portable(first, chunk)
    }

    /// [`Binning::run_portable`] compiled for AVX2: the same integer operations (the same
    /// bins), its 64-bit compares and selects in one instruction each, which the baseline
    /// x86-64 build emulates in several (the box test over 2M triangles of a mesh finer than
    /// the pixels was a third of that raster pass).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_avx2(&self, first: usize, chunk: &[[u32; 3]]) -> Run {
        self.run_portable(first, chunk)
    }

    #[inline(always)]
    fn run_portable(&self, first: usize, chunk: &[[u32; 3]]) -> Run {
        let (width, height, offsets) = (self.width, self.height, self.offsets);
        let mut run = Run {
            bins: (0..self.bands).map(|_| Vec::new()).collect(),
            pieces: Vec::new(),
        };
        let bin = |rows: (usize, usize), entry: Binned, bins: &mut [Vec<Binned>]| {
            for b in &mut bins[rows.0 / BAND..=(rows.1 - 1) / BAND] {
                b.push(entry);
            }
        };
        let vertex = |i: u32| ClipVertex {
            clip: self.vertices.clip(i as usize),
            color: self.colors[i as usize].rgb(),
        };
        for (k, t) in chunk.iter().enumerate() {
            let corners = t.map(|i| self.screen[i as usize]);
            if corners.iter().all(|v| v.unclipped) {
                let snapped = corners.map(|c| [c.x, c.y]);
                if let Some((rows, _)) = bounds(snapped, width, height, offsets) {
                    if covers_a_sample(snapped, offsets) {
                        bin(rows, Binned::Whole((first + k) as u32), &mut run.bins);
                    }
                }
                continue;
            }
            // Clipped against the near and far planes, drawn as the fan of its polygon.
            let polygon = clip_polygon(t.map(vertex).to_vec(), |v| v.clip[2]);
            let polygon = clip_polygon(polygon, |v| v.clip[3] - v.clip[2]);
            for k in 1..polygon.len().saturating_sub(1) {
                let piece = [polygon[0], polygon[k], polygon[k + 1]];
                let corners = piece.map(|v| project(v.clip, width, height));
                if let Some(s) = assemble(corners, piece.map(|v| v.color), width, height, offsets) {
                    let rows = s.rows;
                    run.pieces.push(s);
                    bin(
                        rows,
                        Binned::Piece(run.pieces.len() as u32 - 1),
                        &mut run.bins,
                    );
                }
            }
        }
        run
    }
}

/// Input triangles per run of the parallel binning.
const RUN: usize = 1 << 14;
/// Rows per band of the parallel drawing.
const BAND: usize = 16;

/// Draws indexed triangles with per-vertex colors into `frame`.
pub fn draw<C: Rgb>(
    frame: &mut Frame,
    vertices: Vertices<'_>,
    colors: &[C],
    triangles: &[[u32; 3]],
) {
    draw_bands(frame, vertices, colors, triangles, None);
}

/// A whole raster pass: `frame` made `width` x `height` at `samples` per pixel (its memory
/// reused) and cleared to `clear`, the triangles drawn as [`draw`] does, and the resolve
/// returned as [`Frame::resolve`] gives it. Each band of rows is cleared (depths and
/// coverage), drawn and resolved in turn while its samples are in cache: separate passes over
/// the 640 x 360 frame's 16 MB of samples took a fifth of the default scene's raster time.
pub fn render<C: Rgb>(
    frame: &mut Frame,
    (width, height, samples): (usize, usize, usize),
    clear: [f32; 3],
    vertices: Vertices<'_>,
    colors: &[C],
    triangles: &[[u32; 3]],
) -> (Vec<[f32; 3]>, Vec<f32>) {
    let n = width * height * samples;
    (frame.width, frame.height, frame.samples) = (width, height, samples);
    // Sized, not filled: every band clears its own depths and coverage (and no colour).
    frame.clear = clear;
    frame.color.resize(n, clear);
    frame.depth.resize(n, 1.0);
    frame.covered.resize(n, false);
    let (mut color, mut coverage) = (vec![[0.0; 3]; width * height], vec![0.0; width * height]);
    draw_bands(
        frame,
        vertices,
        colors,
        triangles,
        Some((&mut color, &mut coverage)),
    );
    (color, coverage)
}

/// Resolved pixels: colour and coverage.
type Pixels<'a> = (&'a mut [[f32; 3]], &'a mut [f32]);

/// [`draw`]; with `pass` (the resolve's pixels), each band's depths and coverage are first
/// cleared and the band then resolved into its pixels.
fn draw_bands<C: Rgb>(
    frame: &mut Frame,
    vertices: Vertices<'_>,
    colors: &[C],
    triangles: &[[u32; 3]],
    pass: Option<Pixels<'_>>,
) {
    let (width, height) = (frame.width, frame.height);
    let step = SUBPIXEL;
    let offsets: Vec<[i64; 2]> = kernel_contract::sample_positions(frame.samples as u32)
        .iter()
        .map(|[sx, sy]| [(sx * step) as i64, (sy * step) as i64])
        .collect();
    assert_eq!(offsets.len(), frame.samples, "1 or 4 samples per pixel");
    let offsets = &offsets[..];
    let count = vertices.len().min(colors.len());
    let mut screen = std::mem::take(&mut frame.screen);
    screen.resize(count, ScreenVertex::default());
    screen
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, v)| *v = project(vertices.clip(i), width, height));
    let screen_ref = &screen;
    let bands = height.div_ceil(BAND);
    // Runs of triangles binned in parallel; each band then reads the runs in order, so
    // triangles keep their input order within a band.
    let binning = Binning {
        screen: screen_ref,
        vertices,
        colors,
        width,
        height,
        offsets,
        bands,
    };
    let isa = frame.isa;
    let runs: Vec<Run> = triangles
        .par_chunks(RUN)
        .enumerate()
        .map(|(r, chunk)| binning.run(isa, r * RUN, chunk))
        .collect();
    let frame_samples = frame.samples;
    let frame_clear = frame.clear;
    let chunk = BAND * width * frame_samples;
    // Each band's pixels of the resolve, for a whole pass.
    let passes: Vec<Option<Pixels<'_>>> = match pass {
        Some((color, coverage)) => color
            .chunks_mut(BAND * width)
            .zip(coverage.chunks_mut(BAND * width))
            .map(Some)
            .collect(),
        None => (0..bands).map(|_| None).collect(),
    };
    frame
        .color
        .par_chunks_mut(chunk)
        .zip(frame.depth.par_chunks_mut(chunk))
        .zip(frame.covered.par_chunks_mut(chunk))
        .zip(passes)
        .enumerate()
        .for_each(|(band, (((color, depth), covered), pass))| {
            let resolved = pass.inspect(|_| {
                depth.fill(1.0);
                covered.fill(false);
            });
            // (Once per band: a division per triangle and band showed in the draw's profile.)
            let band_rows = (
                band * BAND,
                band * BAND + depth.len() / (width * frame_samples),
            );
            for run in &runs {
                for entry in &run.bins[band] {
                    let whole;
                    let triangle = match *entry {
                        Binned::Whole(t) => {
                            let t = triangles[t as usize];
                            let corners = t.map(|i| screen_ref[i as usize]);
                            let colors = t.map(|i| colors[i as usize].rgb());
                            whole =
                                assemble(corners, colors, width, height, offsets).expect("binned");
                            &whole
                        }
                        Binned::Piece(p) => &run.pieces[p as usize],
                    };
                    triangle.draw_band(
                        width,
                        band_rows,
                        offsets,
                        (&mut *color, &mut *depth, &mut *covered),
                        isa,
                    );
                }
            }
            if let Some(pixels) = resolved {
                resolve_into(frame_samples, (color, covered), frame_clear, pixels);
            }
        });
    frame.screen = screen;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integers uniform in `[-range, range]` from a xorshift generator seeded with `seed`.
    fn uniform_integers(seed: u64) -> impl FnMut(i64) -> i64 {
        let mut state = seed;
        move |range| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % (2 * range as u64 + 1)) as i64 - range
        }
    }

    /// The columns `t` in `0..columns` of a row where every edge `k` may hold a sample,
    /// `start[k] + per_column[k] t + best[k] + bias[k] >= 0`, as `[lo, hi)`; `None` when there
    /// are none. Exact integer bounds, so the columns are those a test per pixel keeps.
    fn span(
        start: [i64; 3],
        best: [i64; 3],
        bias: [i64; 3],
        per_column: [i64; 3],
        columns: usize,
    ) -> Option<(i64, i64)> {
        let (mut lo, mut hi) = (0i64, columns as i64);
        for k in 0..3 {
            let at_first = start[k] + best[k] + bias[k];
            let slope = per_column[k];
            match slope.signum() {
                // t >= ceil(-at_first / slope)
                1 => lo = lo.max(-(at_first.div_euclid(slope))),
                // t <= floor(at_first / -slope)
                -1 => hi = hi.min(at_first.div_euclid(-slope) + 1),
                _ if at_first < 0 => return None,
                _ => {}
            }
        }
        (lo < hi).then_some((lo, hi))
    }

    /// The solved span keeps exactly the columns the per-column test keeps, for random edges
    /// of every slope sign, near zero and far from it.
    #[test]
    fn a_row_span_is_the_columns_the_per_column_test_keeps() {
        let mut next = uniform_integers(0x9E37_79B9_7F4A_7C15u64);
        for case in 0..20_000 {
            let scale = [10, 1000, 1 << 20][case % 3];
            let start = [next(scale * 40), next(scale * 40), next(scale * 40)];
            let best = [next(scale), next(scale), next(scale)].map(i64::abs);
            let bias = [next(1).min(0), next(1).min(0), 0];
            let per_column = [
                next(scale),
                next(scale),
                if case % 7 == 0 { 0 } else { next(scale) },
            ];
            let columns = (next(30) + 31) as usize;
            let kept: Vec<i64> = (0..columns as i64)
                .filter(|&t| (0..3).all(|k| start[k] + per_column[k] * t + best[k] + bias[k] >= 0))
                .collect();
            let solved: Vec<i64> = span(start, best, bias, per_column, columns)
                .map_or(Vec::new(), |(lo, hi)| (lo..hi).collect());
            assert_eq!(
                solved, kept,
                "case {case}: {start:?} {best:?} {bias:?} {per_column:?}"
            );
        }
    }

    /// The integer bounds are those of the pixel centers within half a pixel of the box as
    /// floats find them (`floor(x / 256 - 0.5)`, `ceil(x / 256 + 0.5)`, clamped), on and off
    /// the screen, at every sub-pixel phase.
    #[test]
    fn integer_bounds_are_the_float_bounds() {
        let (width, height) = (97, 61);
        let offsets = [[128, 128]];
        let clamp = |v: f32, limit: usize| (v.max(0.0) as usize).min(limit);
        let float = |lo: i64, hi: i64, limit: usize| {
            let to_pixel = |v: i64| v as f32 / SUBPIXEL;
            (
                clamp(to_pixel(lo) - 0.5, limit),
                clamp((to_pixel(hi) + 0.5).ceil(), limit),
            )
        };
        let mut next = uniform_integers(0x9E37_79B9_7F4A_7C15u64);
        let mut checked = 0;
        for case in 0..50_000 {
            let reach = [120 << SUBPIXEL_BITS, 1 << 22, 1 << 23][case % 3];
            let corners = [
                [next(reach), next(reach)],
                [next(reach), next(reach)],
                [0, 0],
            ];
            let corners = [
                corners[0],
                corners[1],
                [corners[0][0] + next(600), corners[1][1] + next(600)],
            ];
            let (x, y) = (corners.map(|c| c[0]), corners.map(|c| c[1]));
            let min_max = |v: [i64; 3]| (*v.iter().min().unwrap(), *v.iter().max().unwrap());
            let ((x0, x1), (y0, y1)) = (min_max(x), min_max(y));
            let area = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0]);
            let (rows, columns) = (float(y0, y1, height), float(x0, x1, width));
            let expected = (box_holds_a_sample([x0, y0], [x1, y1], &offsets)
                && area != 0
                && rows.0 < rows.1
                && columns.0 < columns.1)
                .then_some((rows, columns));
            assert_eq!(
                bounds(corners, width, height, &offsets),
                expected,
                "case {case}: {corners:?}"
            );
            checked += expected.is_some() as usize;
        }
        assert!(checked > 5_000, "{checked} boxes on the screen");
    }

    /// A triangle narrower than a pixel covers a sample by [`covers_a_sample`] exactly when
    /// its scan writes one (random triangles of up to a pixel and a half across, every
    /// orientation and the fill rule's edges on sample positions, 1 and 4 samples); a wider
    /// one always counts as covering.
    #[test]
    fn covers_a_sample_is_what_the_scan_writes() {
        let (width, height) = (12, 10);
        let mut next = uniform_integers(0x2545_F491_4F6C_DD1D);
        let (mut rejected, mut kept) = (0, 0);
        for samples in [1, 4] {
            let offsets: Vec<[i64; 2]> = kernel_contract::sample_positions(samples)
                .iter()
                .map(|[sx, sy]| [(sx * SUBPIXEL) as i64, (sy * SUBPIXEL) as i64])
                .collect();
            for case in 0..40_000 {
                // Corners on the sample grid's multiples of 32 now and then, so edges pass
                // through samples and the fill rule decides.
                let grain = if case % 3 == 0 { 32 } else { 1 };
                let spread = [300, 200, 100][case % 3] / grain;
                let center = [next(4) + 6, next(4) + 5].map(|c| c << SUBPIXEL_BITS);
                let corners: [[i64; 2]; 3] =
                    std::array::from_fn(|_| [0, 1].map(|a| center[a] + grain * next(spread)));
                let vertices = corners.map(|[x, y]| ScreenVertex {
                    x,
                    y,
                    inv_w: 1.0,
                    depth: 0.5,
                    unclipped: true,
                });
                let Some(triangle) = assemble(vertices, [[1.0; 3]; 3], width, height, &offsets)
                else {
                    continue;
                };
                let n = width * height * offsets.len();
                let (mut color, mut depth, mut covered) =
                    (vec![[0.0; 3]; n], vec![1.0; n], vec![false; n]);
                triangle.draw_band(
                    width,
                    (0, height),
                    &offsets,
                    (&mut color, &mut depth, &mut covered),
                    Isa::Scalar,
                );
                let written = covered.contains(&true);
                let claimed = covers_a_sample(corners, &offsets);
                assert!(claimed || !written, "case {case}: {corners:?} was drawn");
                let (x, y) = (corners.map(|c| c[0]), corners.map(|c| c[1]));
                let narrow = x.iter().max().unwrap() - x.iter().min().unwrap() < 256
                    && y.iter().max().unwrap() - y.iter().min().unwrap() < 256;
                assert!(
                    written || !claimed || !narrow,
                    "case {case}: {corners:?} claimed and not drawn"
                );
                rejected += usize::from(!claimed);
                kept += usize::from(claimed && narrow);
            }
        }
        assert!(
            rejected > 2_000 && kept > 2_000,
            "{rejected} rejected, {kept} kept"
        );
    }

    /// The rows stepped from one to the next give each row the span solved for it alone,
    /// and skip exactly the rows with none, for random edges of every slope sign.
    #[test]
    fn stepped_row_spans_are_the_spans_solved_per_row() {
        let mut next = uniform_integers(0x2545_F491_4F6C_DD1Du64);
        for case in 0..5_000 {
            let scale = [10, 1000, 1 << 16][case % 3];
            let flat = |case: usize, v: i64| if case.is_multiple_of(5) { 0 } else { v };
            let per_column = [next(scale), flat(case, next(scale)), next(scale)];
            let per_row = [flat(case + 1, next(scale)), next(scale), next(scale)];
            let best = [next(scale), next(scale), next(scale)].map(i64::abs);
            let rows = ((next(20) + 20) as usize, 0);
            let rows = (rows.0, rows.0 + next(10).unsigned_abs() as usize + 1);
            let columns = (next(5).unsigned_abs() as usize, 0);
            let columns = (columns.0, columns.0 + next(20).unsigned_abs() as usize + 1);
            let scan = Scan {
                width: 64,
                band_start: 0,
                rows,
                columns,
                corner_at_origin: [next(scale * 60), next(scale * 60), next(scale * 60)],
                per_row,
                per_column,
                center_step: [0; 3],
                bias: [next(1).min(0), next(1).min(0), 0],
                area: 1.0,
                fits_i32: false,
                depth: [0.0; 3],
                inv_w: [1.0; 3],
                color_over_w: [[0.0; 3]; 3],
            };
            let solved: Vec<_> = (rows.0..rows.1)
                .filter_map(|row| {
                    let start: [i64; 3] = std::array::from_fn(|k| {
                        scan.corner_at_origin[k]
                            + per_row[k] * row as i64
                            + per_column[k] * columns.0 as i64
                    });
                    let span = span(start, best, scan.bias, per_column, columns.1 - columns.0);
                    span.map(|span| (row, start, span))
                })
                .collect();
            let stepped: Vec<_> = scan.row_spans(best).collect();
            assert_eq!(stepped, solved, "case {case}");
        }
    }
}
