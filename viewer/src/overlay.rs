//! The text overlay: lines drawn on the host with ab_glyph into an RGBA panel (white text on
//! a translucent dark box), uploaded as a texture when the text changes. The font is the
//! one `prt`'s plots embed (DejaVu Sans, ASCII subset), so no system font is needed.

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};

const FONT: &[u8] = include_bytes!("../../apps/assets/DejaVuSans-ascii.ttf");
/// Text height in pixels.
const TEXT_PX: f32 = 13.0;
/// Margin inside the box.
const MARGIN: u32 = 6;
/// The box's opacity.
const BOX_ALPHA: f32 = 0.6;

/// An RGBA8 image, straight alpha, row 0 at the top.
pub struct Panel {
    /// Pixels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `4 * width * height` bytes.
    pub rgba: Vec<u8>,
}

/// Lays text out and draws it.
pub struct TextPainter {
    font: FontRef<'static>,
}

impl TextPainter {
    /// The embedded font.
    pub fn new() -> Self {
        Self {
            font: FontRef::try_from_slice(FONT).expect("the embedded font parses"),
        }
    }

    /// `lines` in a box as wide as the longest, at most `max_width` pixels (longer lines are
    /// cut).
    pub fn panel(&self, lines: &[String], max_width: u32) -> Panel {
        let scaled = self.font.as_scaled(PxScale::from(TEXT_PX));
        let line_height = (scaled.ascent() - scaled.descent() + scaled.line_gap()).ceil();
        let advance = |line: &str| -> f32 {
            let mut x = 0.0;
            let mut last = None;
            for c in line.chars() {
                let id = self.font.glyph_id(c);
                if let Some(previous) = last {
                    x += scaled.kern(previous, id);
                }
                x += scaled.h_advance(id);
                last = Some(id);
            }
            x
        };
        let text_width = lines.iter().map(|l| advance(l)).fold(0.0, f32::max);
        let width = (text_width.ceil() as u32 + 2 * MARGIN).clamp(1, max_width.max(1));
        let height = (line_height as u32 * lines.len() as u32 + 2 * MARGIN).max(1);
        let mut coverage = vec![0.0_f32; (width * height) as usize];
        for (row, line) in lines.iter().enumerate() {
            let baseline = MARGIN as f32 + row as f32 * line_height + scaled.ascent();
            let mut x = MARGIN as f32;
            let mut last = None;
            for c in line.chars() {
                let id = self.font.glyph_id(c);
                if let Some(previous) = last {
                    x += scaled.kern(previous, id);
                }
                let glyph = id.with_scale_and_position(TEXT_PX, point(x, baseline));
                x += scaled.h_advance(id);
                last = Some(id);
                let Some(outline) = self.font.outline_glyph(glyph) else {
                    continue;
                };
                let bounds = outline.px_bounds();
                outline.draw(|gx, gy, c| {
                    let px = bounds.min.x as i64 + gx as i64;
                    let py = bounds.min.y as i64 + gy as i64;
                    if (0..width as i64).contains(&px) && (0..height as i64).contains(&py) {
                        let cell = &mut coverage[(py as u32 * width + px as u32) as usize];
                        *cell = cell.max(c);
                    }
                });
            }
        }
        let rgba = coverage
            .iter()
            .flat_map(|&c| {
                // White text over the dark box, composited here; the pass blends the result.
                let alpha = c + BOX_ALPHA * (1.0 - c);
                let value = if alpha > 0.0 { c / alpha } else { 0.0 };
                let byte = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
                [byte(value), byte(value), byte(value), byte(alpha)]
            })
            .collect();
        Panel {
            width,
            height,
            rgba,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_drawn_and_the_box_fits_it() {
        let painter = TextPainter::new();
        let short = painter.panel(&["ab".into()], 1000);
        let long = painter.panel(&["a longer line of text".into(), "two".into()], 1000);
        assert!(long.width > short.width && long.height > short.height);
        assert_eq!(long.rgba.len(), (4 * long.width * long.height) as usize);
        // Some pixels are text (bright), the rest the box (dark, translucent).
        let bright = long.rgba.chunks_exact(4).filter(|p| p[0] > 200).count();
        let dark = long.rgba.chunks_exact(4).filter(|p| p[0] == 0).count();
        assert!(bright > 20 && dark > bright, "{bright} {dark}");
        assert!(long.rgba.chunks_exact(4).all(|p| p[3] >= 150));
        // The width limit holds.
        assert!(painter.panel(&["x".repeat(500)], 300).width <= 300);
    }
}
