//! The plots of `prt bench` (PNG, drawn with plotters into a pixel buffer and written with
//! `image`): error against time per frame on the default scene with the Pareto front, and
//! time per frame against scene size on log-log axes with each series' fitted exponent.
//! Labels use a DejaVu Sans subset embedded in the binary (`apps/assets`), so the plots
//! look the same on every machine and need no system fonts.

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{anyhow, Context, Result};
use plotters::coord::combinators::WithKeyPoints;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::bench_cmd::{default_cells, exponent, pareto, scaling_series, Row, Series};

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans-ascii.ttf");
const SIZE: (u32, u32) = (1100, 760);

fn method_color(method: &str) -> RGBColor {
    match method {
        "psf" => RGBColor(31, 119, 180),
        "ol" => RGBColor(255, 127, 14),
        "hyb" => RGBColor(44, 160, 44),
        "ps" => RGBColor(214, 39, 40),
        "accurate" => RGBColor(148, 103, 189),
        _ => RGBColor(90, 90, 90),
    }
}

const BACKENDS: [&str; 3] = ["cpu", "wgpu", "vulkan"];

/// A marker per backend: circle (cpu), triangle (wgpu), cross (vulkan).
fn marker<DB: DrawingBackend, C: Clone + 'static>(
    backend: &str,
    at: C,
    color: RGBColor,
) -> DynElement<'static, DB, C> {
    match backend {
        "wgpu" => TriangleMarker::new(at, 7, color.filled()).into_dyn(),
        "vulkan" => Cross::new(at, 6, color.stroke_width(2)).into_dyn(),
        _ => Circle::new(at, 5, color.filled()).into_dyn(),
    }
}

/// `[lo, hi]` of positive values, widened for log axes by a factor that grows with their
/// spread (1.05 to 1.5), so that values close together are not squeezed into a line.
fn log_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| *v > 0.0 && v.is_finite())
        .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return 0.1..10.0;
    }
    let pad = (hi / lo).powf(0.08).clamp(1.05, 1.5);
    (lo / pad)..(hi * pad)
}

/// The ticks of a log axis over `range` and their labels: 1, 2 and 5 times each power of
/// ten where it spans a decade or more; within a decade, where there may be none of those
/// (and plotters' own log axis then draws no tick at all), up to 7 evenly spaced round
/// values, labelled to the step's digits.
fn log_ticks(range: &std::ops::Range<f64>) -> (Vec<f64>, impl Fn(&f64) -> String) {
    let (lo, hi) = (range.start, range.end);
    let mut ticks = Vec::new();
    // Digits after the point: the step's within a decade, else each tick's own.
    let mut decimals = None;
    if hi >= 10.0 * lo {
        for k in lo.log10().floor() as i32..=hi.log10().ceil() as i32 {
            for m in [1.0, 2.0, 5.0] {
                let tick = m * 10f64.powi(k);
                if (lo..=hi).contains(&tick) {
                    ticks.push(tick);
                }
            }
        }
    } else {
        // The finest round step that leaves at most 7 ticks.
        let magnitude = 10f64.powf(((hi - lo) / 10.0).log10().floor());
        let step = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
            .iter()
            .map(|m| m * magnitude)
            .find(|step| (hi / step).floor() - (lo / step).ceil() < 7.0)
            .unwrap_or(100.0 * magnitude);
        let mut k = (lo / step).ceil();
        while k * step <= hi {
            ticks.push(k * step);
            k += 1.0;
        }
        decimals = Some((-step.log10().floor()).max(0.0) as usize);
    }
    let label = move |v: &f64| {
        let decimals = decimals.unwrap_or((-v.log10().floor()).max(0.0) as usize);
        format!("{v:.decimals$}")
    };
    (ticks, label)
}

fn save(buffer: Vec<u8>, path: &Path) -> Result<PathBuf> {
    let image = image::RgbImage::from_raw(SIZE.0, SIZE.1, buffer)
        .ok_or_else(|| anyhow!("plot buffer of the wrong size"))?;
    let temporary = path.with_extension("png.partial");
    image
        .save_with_format(&temporary, image::ImageFormat::Png)
        .with_context(|| format!("writing {}", temporary.display()))?;
    std::fs::rename(&temporary, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(path.to_path_buf())
}

fn plot_error(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("drawing a plot: {e}")
}

/// Writes the plots the rows have data for into `folder`; returns their paths.
pub fn plots(rows: &[Row], folder: &Path) -> Result<Vec<PathBuf>> {
    static FONT_ONCE: Once = Once::new();
    let mut registered = Ok(());
    FONT_ONCE.call_once(|| {
        registered = register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| anyhow!("the embedded plot font is not a font"));
    });
    registered?;
    let mut written = Vec::new();
    let cells = default_cells(rows);
    if !cells.is_empty() {
        written.push(save(
            error_vs_time(&cells)?,
            &folder.join("error_vs_time.png"),
        )?);
    }
    for (series, what) in [("vertices", "receiver vertices"), ("spheres", "spheres")] {
        let lines = scaling_series(rows, series);
        if !lines.is_empty() {
            let path = folder.join(format!("scaling_{series}.png"));
            written.push(save(scaling(&lines, what)?, &path)?);
        }
    }
    Ok(written)
}

/// A log axis with the ticks [`log_ticks`] chose.
type LogAxis = WithKeyPoints<LogCoord<f64>>;

type LogChart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<LogAxis, LogAxis>>;

/// A log-log chart on a white canvas with its axes and captions.
fn log_log_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    caption: &str,
    (x, x_desc): (std::ops::Range<f64>, &str),
    (y, y_desc): (std::ops::Range<f64>, &str),
) -> Result<LogChart<'a, 'b>> {
    root.fill(&WHITE).map_err(plot_error)?;
    let ((x_ticks, x_label), (y_ticks, y_label)) = (log_ticks(&x), log_ticks(&y));
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(84)
        .build_cartesian_2d(
            x.log_scale().with_key_points(x_ticks),
            y.log_scale().with_key_points(y_ticks),
        )
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 16))
        .x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(plot_error)?;
    Ok(chart)
}

/// Draws the legend and writes the canvas out.
fn finish<'a, 'b: 'a>(
    chart: &mut LogChart<'a, 'b>,
    root: &DrawingArea<BitMapBackend<'b>, Shift>,
    (at, size): (SeriesLabelPosition, u32),
) -> Result<()> {
    chart
        .configure_series_labels()
        .position(at)
        .label_font(("sans-serif", size))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error)?;
    root.present().map_err(plot_error)
}

fn error_vs_time(cells: &[&Row]) -> Result<Vec<u8>> {
    let mut buffer = vec![255u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, SIZE).into_drawing_area();
        let mut chart = log_log_chart(
            &root,
            "Default scene: RMSE against time per frame (numbers: SH order; line: Pareto front)",
            (
                log_range(cells.iter().map(|r| r.frame_ms)),
                "time per frame (ms, all stages, backend synced)",
            ),
            (
                log_range(cells.iter().map(|r| r.rmse)),
                "RMSE of radiance against ray tracing",
            ),
        )?;
        {
            let mut front: Vec<&Row> = pareto(cells);
            front.sort_by(|a, b| a.frame_ms.total_cmp(&b.frame_ms));
            chart
                .draw_series(LineSeries::new(
                    front.iter().map(|r| (r.frame_ms, r.rmse)),
                    BLACK.stroke_width(2),
                ))
                .map_err(plot_error)?
                .label("Pareto front")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2))
                });
            for r in cells {
                let color = method_color(&r.method);
                chart
                    .draw_series(std::iter::once(marker(
                        &r.backend,
                        (r.frame_ms, r.rmse),
                        color,
                    )))
                    .map_err(plot_error)?;
                // The order beside its marker, offset in pixels (an offset in data units
                // moves with the axes' spans).
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at((r.frame_ms, r.rmse))
                            + Text::new(
                                r.order.to_string(),
                                (5, -18),
                                ("sans-serif", 13).into_font().color(&color),
                            ),
                    ))
                    .map_err(plot_error)?;
            }
            let mut methods: Vec<&str> = cells.iter().map(|r| r.method.as_str()).collect();
            methods.sort();
            methods.dedup();
            for method in methods {
                let color = method_color(method);
                chart
                    .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                    .map_err(plot_error)?
                    .label(method)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled())
                    });
            }
            for backend in BACKENDS {
                if !cells.iter().any(|r| r.backend == backend) {
                    continue;
                }
                chart
                    .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                    .map_err(plot_error)?
                    .label(backend)
                    .legend(move |(x, y)| marker(backend, (x + 7, y), BLACK));
            }
        }
        finish(&mut chart, &root, (SeriesLabelPosition::UpperRight, 16))?;
    }
    Ok(buffer)
}

fn scaling(lines: &[Series], what: &str) -> Result<Vec<u8>> {
    let mut buffer = vec![255u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, SIZE).into_drawing_area();
        let mut chart = log_log_chart(
            &root,
            &format!("Time per frame against {what}, order 4 (k: fitted exponent)"),
            (
                log_range(lines.iter().flat_map(|l| l.1.iter().map(|p| p.0))),
                what,
            ),
            (
                log_range(lines.iter().flat_map(|l| l.1.iter().map(|p| p.1))),
                "time per frame (ms)",
            ),
        )?;
        {
            for ((backend, method), points) in lines {
                let color = method_color(method);
                let largest = &points[points.len().saturating_sub(3)..];
                let k = match (exponent(points), exponent(largest)) {
                    (Some(k), Some(top)) if points.len() > 3 => {
                        format!("k = {k:.2} (largest 3: {top:.2})")
                    }
                    (Some(k), _) => format!("k = {k:.2}"),
                    _ => "k: one size".into(),
                };
                let style = match backend.as_str() {
                    "cpu" => color.stroke_width(2),
                    _ => color.mix(0.6).stroke_width(1),
                };
                chart
                    .draw_series(LineSeries::new(points.iter().copied(), style))
                    .map_err(plot_error)?
                    .label(format!("{backend} {method}: {k}"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
                chart
                    .draw_series(points.iter().map(|p| marker(backend, *p, color)))
                    .map_err(plot_error)?;
            }
        }
        finish(&mut chart, &root, (SeriesLabelPosition::UpperLeft, 14))?;
    }
    Ok(buffer)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_font_registers_and_draws_text() {
        assert!(register_font("sans-serif", FontStyle::Normal, FONT).is_ok());
        let mut buffer = vec![255u8; 200 * 60 * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buffer, (200, 60)).into_drawing_area();
            root.draw(&Text::new("k = 1.02", (10, 10), ("sans-serif", 30)))
                .unwrap();
            root.present().unwrap();
        }
        let dark = buffer.iter().filter(|&&b| b < 128).count();
        assert!(dark > 100, "text left {dark} dark channel values");
    }

    /// A log axis within a decade (the default scene's RMSEs, 4.9e-2 to 5.7e-2) gets round
    /// ticks with labels, where plotters' own log axis has none; one over decades keeps 1,
    /// 2 and 5 times the powers of ten.
    #[test]
    fn every_log_axis_gets_labelled_ticks() {
        let range = log_range([4.914e-2, 5.679e-2].into_iter());
        let own: LogCoord<f64> = range.clone().log_scale().into();
        assert!(own.key_points(12).is_empty(), "plotters now has ticks here");
        let (ticks, label) = log_ticks(&range);
        let labels: Vec<String> = ticks.iter().map(&label).collect();
        assert!((3..=7).contains(&ticks.len()), "{labels:?}");
        assert!(ticks.iter().all(|t| range.contains(t)), "{labels:?}");
        assert!(labels.contains(&"0.050".to_string()), "{labels:?}");
        let (ticks, label) = log_ticks(&log_range([2.0, 2000.0].into_iter()));
        let labels: Vec<String> = ticks.iter().map(&label).collect();
        assert_eq!(labels[..4], ["2", "5", "10", "20"], "{labels:?}");
        assert_eq!(
            labels.last().map(String::as_str),
            Some("2000"),
            "{labels:?}"
        );
    }
}
