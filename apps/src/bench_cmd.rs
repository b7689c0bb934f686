//! `prt bench`: the error-against-run-time matrix. Methods (PSF; SHEXP with ol, hyb, ps,
//! accurate; the ray-traced reference) x orders x backends compiled in x scenes (the default
//! scene, a series in receiver vertices, a series in sphere count). Every cell: RMSE and max
//! error against the ray-traced reference, time per frame by stage, ns per vertex-blocker
//! pair. Writes `bench.csv`, prints the Pareto front at order 4 and the scaling exponents.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use runtime::reference::{compare, reference_frame, ReferenceFrame};
use runtime::timing::{Stage, StageTimes};
use runtime::{Backend, ShexpPipeline};
use scene::Scene;

use crate::backends::with_backend;
use crate::InputError;

#[derive(Args)]
pub struct BenchArgs {
    /// Backends to run (default: every one compiled in).
    #[arg(long, value_delimiter = ',')]
    pub backends: Option<Vec<String>>,
    /// Output folder for bench.csv.
    #[arg(long, default_value = "bench")]
    pub out: PathBuf,
    /// The reduced matrix: orders 2, 4, 6 and three sizes per series.
    #[arg(long)]
    pub quick: bool,
    /// Rays per vertex of the reference (its noise is the floor of every error figure).
    #[arg(long, default_value_t = 1024)]
    pub reference_rays: usize,
}

/// One cell of the matrix.
struct Row {
    scene: String,
    series: &'static str,
    size: usize,
    vertices: usize,
    backend: String,
    method: String,
    order: usize,
    rmse: f64,
    max: f64,
    frame_ms: f64,
    stages: StageTimes,
    pairs: u64,
}

impl Row {
    fn ns_per_pair(&self) -> f64 {
        let work = self.stages.seconds[2] + self.stages.seconds[4];
        if self.pairs == 0 {
            0.0
        } else {
            work * 1e9 / self.pairs as f64
        }
    }
}

const HEADER: &str = "[camera]\neye = [0.0, -4.5, 3.5]\ntarget = [0.0, 0.0, 0.0]\nfov_deg = 45\nwidth = 320\nheight = 180\n[light]\nsky = \"default\"\n";

/// A plane of `cells` x `cells` cells under `spheres` exact spheres in a grid 0.8 m up.
fn series_scene(cells: usize, spheres: usize) -> Result<Scene> {
    let mut text = format!(
        "frames = 1\n{HEADER}[[object]]\nname = \"ground\"\nmesh = \"plane\"\nsize = [4.0, 4.0]\ncells = {cells}\n"
    );
    let side = (spheres as f64).sqrt().ceil() as usize;
    let radius = (0.6 / side as f64).min(0.3);
    for k in 0..spheres {
        let (i, j) = (k % side, k / side);
        let at = |t: usize| -1.5 + 3.0 * (t as f64 + 0.5) / side as f64;
        writeln!(
            text,
            "[[object]]\nname = \"s{k}\"\nmesh = \"sphere\"\nradius = {radius}\nreceiver = false\n\
             blocker = \"spheres\"\nspheres = 1\nfit = \"exact\"\nfield_face = 8\nfield_rays = 128\n\
             [[object.key]]\ntime = 0.0\ntranslate = [{}, {}, 0.8]",
            at(i),
            at(j)
        )?;
    }
    Ok(scene::parse(
        &text,
        "<bench scene>",
        std::path::Path::new("."),
    )?)
}

pub fn run(args: BenchArgs) -> Result<()> {
    let compiled = crate::backends::COMPILED_BACKENDS;
    let backends: Vec<String> = match &args.backends {
        None => compiled.iter().map(|s| s.to_string()).collect(),
        Some(list) => {
            for b in list {
                if !compiled.contains(&b.as_str()) {
                    return Err(InputError(format!(
                        "--backends {b}: not compiled in (compiled in: {})",
                        compiled.join(", ")
                    ))
                    .into());
                }
            }
            list.clone()
        }
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let orders: Vec<usize> = if args.quick {
        vec![2, 4, 6]
    } else {
        (2..=6).collect()
    };
    let vertex_cells: Vec<usize> = if args.quick {
        vec![31, 63, 127]
    } else {
        vec![31, 63, 127, 255, 511, 999]
    };
    let sphere_counts: Vec<usize> = if args.quick {
        vec![1, 16, 256]
    } else {
        vec![1, 4, 16, 64, 256, 1024]
    };
    let mut scenes: Vec<(String, &'static str, usize, Scene)> =
        vec![("default".into(), "default", 0, scene::default_scene())];
    for &cells in &vertex_cells {
        let n = (cells + 1) * (cells + 1);
        scenes.push((format!("plane_{n}"), "vertices", n, series_scene(cells, 8)?));
    }
    for &count in &sphere_counts {
        scenes.push((
            format!("spheres_{count}"),
            "spheres",
            count,
            series_scene(127, count)?,
        ));
    }
    let methods = ["psf", "ol", "hyb", "ps", "accurate"];
    let cells = scenes.len() * orders.len() * backends.len() * methods.len();
    let progress = indicatif::ProgressBar::new(cells as u64);
    let mut references: HashMap<(String, usize), (ReferenceFrame, f64)> = HashMap::new();
    let mut rows = Vec::new();
    for backend in &backends {
        // Benches time the pipelines, not the validation layer.
        let result = with_backend!(backend.as_str(), validation = Some(false), |b| {
            matrix(
                &b,
                backend,
                &scenes,
                &orders,
                &methods,
                &args,
                &mut references,
                &progress,
            )
        });
        rows.extend(result?);
    }
    progress.finish_and_clear();
    for ((name, order), (reference, seconds)) in &references {
        let (_, series, size, _) = scenes.iter().find(|s| &s.0 == name).unwrap();
        rows.push(Row {
            scene: name.clone(),
            series,
            size: *size,
            vertices: reference.radiance.len(),
            backend: "cpu".into(),
            method: "reference".into(),
            order: *order,
            rmse: 0.0,
            max: 0.0,
            frame_ms: seconds * 1e3,
            stages: StageTimes::default(),
            pairs: 0,
        });
    }
    write_csv(&args.out.join("bench.csv"), &rows)?;
    report(&rows, args.reference_rays);
    println!("wrote {}", args.out.join("bench.csv").display());
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn matrix<B: Backend>(
    backend: &B,
    name: &str,
    scenes: &[(String, &'static str, usize, Scene)],
    orders: &[usize],
    methods: &[&str],
    args: &BenchArgs,
    references: &mut HashMap<(String, usize), (ReferenceFrame, f64)>,
    progress: &indicatif::ProgressBar,
) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for (scene_name, series, size, base) in scenes {
        for &order in orders {
            let key = (scene_name.clone(), order);
            if !references.contains_key(&key) {
                let mut at_order = base.clone();
                at_order.order = order;
                let start = Instant::now();
                let reference = reference_frame(&at_order, 0, args.reference_rays, 0xBE7C);
                references.insert(key.clone(), (reference, start.elapsed().as_secs_f64()));
            }
            for method in methods {
                progress.inc(1);
                let mut scene = base.clone();
                scene.order = order;
                if *method == "psf" {
                    scene.use_psf();
                } else {
                    scene.method = method.parse().map_err(anyhow::Error::msg)?;
                    scene.use_spheres();
                }
                // PSF with hundreds of fields would hold gigabytes; the series stops at 64.
                if *method == "psf" && *series == "spheres" && *size > 64 {
                    continue;
                }
                let exp = runtime::Kernel::Exp {
                    order: order as u32,
                    method: scene.method,
                };
                if !backend.supports(&exp) {
                    continue;
                }
                let pipeline = ShexpPipeline::new(backend, &scene)?;
                // One warm-up frame (shader compilation, first-touch), then the timed ones.
                pipeline.render(backend, &scene, 0)?;
                let repeats = if args.quick { 2 } else { 5 };
                let mut stages = StageTimes::default();
                let mut pairs = 0;
                for _ in 0..repeats {
                    let result = pipeline.render(backend, &scene, 0)?;
                    stages.accumulate(&result.times);
                    pairs = result.pairs.accumulated + result.pairs.fields_multiplied;
                }
                for s in stages.seconds.iter_mut() {
                    *s /= repeats as f64;
                }
                let vertices = pipeline.vertices(backend)?;
                let stats = compare(&vertices.radiance, &references[&key].0);
                rows.push(Row {
                    scene: scene_name.clone(),
                    series,
                    size: *size,
                    vertices: pipeline.layout.vertices,
                    backend: name.to_string(),
                    method: method.to_string(),
                    order,
                    rmse: stats.rmse,
                    max: stats.max,
                    frame_ms: stages.total() * 1e3,
                    stages,
                    pairs,
                });
            }
        }
    }
    Ok(rows)
}

fn write_csv(path: &std::path::Path, rows: &[Row]) -> Result<()> {
    let mut csv = String::from("scene,series,size,vertices,backend,method,order,rmse,max,frame_ms");
    for stage in Stage::ALL {
        write!(
            csv,
            ",{}_ms",
            stage.name().replace(' ', "_").replace(['(', ')'], "")
        )?;
    }
    csv.push_str(",pairs,ns_per_pair\n");
    for r in rows {
        write!(
            csv,
            "{},{},{},{},{},{},{},{:.6e},{:.6e},{:.4}",
            r.scene,
            r.series,
            r.size,
            r.vertices,
            r.backend,
            r.method,
            r.order,
            r.rmse,
            r.max,
            r.frame_ms
        )?;
        for s in r.stages.seconds {
            write!(csv, ",{:.4}", s * 1e3)?;
        }
        writeln!(csv, ",{},{:.2}", r.pairs, r.ns_per_pair())?;
    }
    std::fs::write(path, csv).with_context(|| format!("writing {}", path.display()))
}

/// Least-squares slope of `ln y` against `ln x`.
fn exponent(points: &[(f64, f64)]) -> Option<f64> {
    let points: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let (mx, my) = (
        points.iter().map(|p| p.0).sum::<f64>() / n,
        points.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

fn report(rows: &[Row], rays: usize) {
    println!("\nPareto front, default scene, order 4 (error against a {rays}-ray reference):");
    println!("backend   method     frame ms   rmse        max         pareto");
    let mut cells: Vec<&Row> = rows
        .iter()
        .filter(|r| r.scene == "default" && r.order == 4)
        .collect();
    cells.sort_by(|a, b| a.frame_ms.total_cmp(&b.frame_ms));
    for r in &cells {
        let dominated = cells.iter().any(|o| {
            o.frame_ms <= r.frame_ms
                && o.rmse <= r.rmse
                && (o.frame_ms < r.frame_ms || o.rmse < r.rmse)
        });
        println!(
            "{:<9} {:<10} {:>9.2}   {:.3e}   {:.3e}   {}",
            r.backend,
            r.method,
            r.frame_ms,
            r.rmse,
            r.max,
            if dominated { "" } else { "*" }
        );
    }
    for (series, what) in [("vertices", "receiver vertices"), ("spheres", "spheres")] {
        println!("\nscaling in {what} (order 4): time per frame ~ size^k");
        let mut keys: Vec<(String, String)> = rows
            .iter()
            .filter(|r| r.series == series && r.order == 4)
            .map(|r| (r.backend.clone(), r.method.clone()))
            .collect();
        keys.sort();
        keys.dedup();
        for (backend, method) in keys {
            let points: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| {
                    r.series == series && r.order == 4 && r.backend == backend && r.method == method
                })
                .map(|r| (r.size as f64, r.frame_ms))
                .collect();
            if let Some(k) = exponent(&points) {
                println!(
                    "  {backend:<8} {method:<10} k = {k:.2} over {} sizes",
                    points.len()
                );
            }
        }
    }
}
