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

use rayon::prelude::*;

/// A framebuffer of linear RGB and depth.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major, row 0 at the top.
    pub color: Vec<[f32; 3]>,
    /// Depth per pixel (NDC z), cleared to the far plane.
    pub depth: Vec<f32>,
}

impl Frame {
    /// A frame cleared to `clear` and the far depth.
    pub fn new(width: usize, height: usize, clear: [f32; 3]) -> Self {
        Self {
            width,
            height,
            color: vec![clear; width * height],
            depth: vec![1.0; width * height],
        }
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

/// A triangle ready to scan: snapped screen positions, `1/w`, depth, attributes over `w`.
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

fn setup(v: [ClipVertex; 3], width: usize, height: usize) -> Option<ScreenTriangle> {
    let mut x = [0i64; 3];
    let mut y = [0i64; 3];
    let mut inv_w = [0f32; 3];
    let mut depth = [0f32; 3];
    let mut color_over_w = [[0f32; 3]; 3];
    for k in 0..3 {
        let [cx, cy, cz, cw] = v[k].clip;
        let iw = 1.0 / cw;
        let sx = (cx * iw + 1.0) * 0.5 * width as f32;
        let sy = (1.0 - cy * iw) * 0.5 * height as f32;
        x[k] = (sx * SUBPIXEL).round() as i64;
        y[k] = (sy * SUBPIXEL).round() as i64;
        inv_w[k] = iw;
        depth[k] = cz * iw;
        color_over_w[k] = v[k].color.map(|c| c * iw);
    }
    let area = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0]);
    if area == 0 {
        return None;
    }
    let to_pixel = |v: i64| v as f32 / SUBPIXEL;
    let (min_x, max_x) = (x.iter().min().copied()?, x.iter().max().copied()?);
    let (min_y, max_y) = (y.iter().min().copied()?, y.iter().max().copied()?);
    let clamp_col = |v: f32| (v.max(0.0) as usize).min(width);
    let clamp_row = |v: f32| (v.max(0.0) as usize).min(height);
    let columns = (
        clamp_col(to_pixel(min_x) - 0.5),
        clamp_col((to_pixel(max_x) + 0.5).ceil()),
    );
    let rows = (
        clamp_row(to_pixel(min_y) - 0.5),
        clamp_row((to_pixel(max_y) + 0.5).ceil()),
    );
    Some(ScreenTriangle {
        x,
        y,
        inv_w,
        depth,
        color_over_w,
        rows,
        columns,
    })
}

impl ScreenTriangle {
    /// Draws the triangle's pixels in rows `row_start..` of the band `color`/`depth`.
    fn draw_band(
        &self,
        width: usize,
        band_start: usize,
        color: &mut [[f32; 3]],
        depth: &mut [f32],
    ) {
        let band_rows = depth.len() / width;
        let (row_lo, row_hi) = (
            self.rows.0.max(band_start),
            self.rows.1.min(band_start + band_rows),
        );
        let (x, y) = (self.x, self.y);
        let area = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0]);
        // Orient counter-clockwise in screen space (y down) so all edge functions are positive
        // inside; remember the permutation for the attributes.
        let order: [usize; 3] = if area > 0 { [0, 1, 2] } else { [0, 2, 1] };
        let (px, py) = (order.map(|k| x[k]), order.map(|k| y[k]));
        let area = area.abs();
        // Edge k runs from vertex k+1 to k+2 and weighs vertex k.
        let edges: [(i64, i64, i64, i64); 3] = std::array::from_fn(|k| {
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            (px[a], py[a], px[b], py[b])
        });
        // Top-left rule: with y down and this orientation, a top edge goes right (dy = 0,
        // dx > 0) and a left edge goes up (dy < 0). Other edges exclude their pixels.
        let bias: [i64; 3] = edges.map(|(x0, y0, x1, y1)| {
            let (dx, dy) = (x1 - x0, y1 - y0);
            let top_left = (dy == 0 && dx > 0) || dy < 0;
            if top_left {
                0
            } else {
                -1
            }
        });
        let half = 1i64 << (SUBPIXEL_BITS - 1);
        let step = 1i64 << SUBPIXEL_BITS;
        for row in row_lo..row_hi {
            let cy = row as i64 * step + half;
            for col in self.columns.0..self.columns.1 {
                let cx = col as i64 * step + half;
                let mut w = [0i64; 3];
                let mut inside = true;
                for k in 0..3 {
                    let (x0, y0, x1, y1) = edges[k];
                    // Positive to the right of the edge's direction in y-down screen space.
                    let e = (x1 - x0) * (cy - y0) - (y1 - y0) * (cx - x0);
                    if e + bias[k] < 0 {
                        inside = false;
                        break;
                    }
                    w[k] = e;
                }
                if !inside {
                    continue;
                }
                let b = w.map(|v| v as f32 / area as f32);
                let (b0, b1, b2) = (b[0], b[1], b[2]);
                let (o0, o1, o2) = (order[0], order[1], order[2]);
                let z = b0 * self.depth[o0] + b1 * self.depth[o1] + b2 * self.depth[o2];
                let slot = (row - band_start) * width + col;
                // Written so a NaN depth fails the test.
                let passes = z < depth[slot] && (0.0..=1.0).contains(&z);
                if !passes {
                    continue;
                }
                let inv_w = b0 * self.inv_w[o0] + b1 * self.inv_w[o1] + b2 * self.inv_w[o2];
                let rgb = std::array::from_fn(|c| {
                    (b0 * self.color_over_w[o0][c]
                        + b1 * self.color_over_w[o1][c]
                        + b2 * self.color_over_w[o2][c])
                        / inv_w
                });
                depth[slot] = z;
                color[slot] = rgb;
            }
        }
    }
}

/// Draws indexed triangles with per-vertex colors into `frame`.
pub fn draw(frame: &mut Frame, clip: &[[f32; 4]], colors: &[[f32; 3]], triangles: &[[u32; 3]]) {
    let (width, height) = (frame.width, frame.height);
    let mut prepared = Vec::with_capacity(triangles.len());
    for t in triangles {
        let polygon: Vec<ClipVertex> = t
            .iter()
            .map(|&i| ClipVertex {
                clip: clip[i as usize],
                color: colors[i as usize],
            })
            .collect();
        let polygon = clip_polygon(polygon, |v| v.clip[2]);
        let polygon = clip_polygon(polygon, |v| v.clip[3] - v.clip[2]);
        for k in 1..polygon.len().saturating_sub(1) {
            if let Some(s) = setup([polygon[0], polygon[k], polygon[k + 1]], width, height) {
                prepared.push(s);
            }
        }
    }
    // Bands of rows in parallel; within a band triangles keep their input order.
    const BAND: usize = 16;
    frame
        .color
        .par_chunks_mut(BAND * width)
        .zip(frame.depth.par_chunks_mut(BAND * width))
        .enumerate()
        .for_each(|(band, (color, depth))| {
            for t in &prepared {
                t.draw_band(width, band * BAND, color, depth);
            }
        });
}
