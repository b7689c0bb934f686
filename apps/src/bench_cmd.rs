//! `prt bench`: the error-against-run-time matrix. Methods (PSF; SHEXP with ol, hyb, ps,
//! accurate; the ray-traced reference) x orders x backends compiled in x scenes (the default
//! scene; a series in receiver vertices; a series in sphere count; sh-exp's stiff cases,
//! SHEXP methods only; a sparse scene with culling on, horizon-only and off). Every cell:
//! RMSE and max error against the ray-traced reference, time per frame by stage, ns per
//! vertex-blocker pair, peak resident memory and the pipeline's buffer bytes. Writes
//! `bench.csv` and the plots (`error_vs_time.png`, `scaling_vertices.png`,
//! `scaling_spheres.png`), prints the Pareto front at order 4, the cheapest configuration
//! per error budget, the scaling exponents, the stiff cases and the culling study.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use runtime::reference::{compare, compare_full, reference_frame, Lights, ReferenceFrame};
use runtime::timing::{Stage, StageTimes};
use runtime::{AdapterInfo, Backend, BackendError, FramePipeline, RuntimeError};
use scene::{Method, Scene};
use sh_exp::methods::ExpMethod;

use crate::backends::with_backend;
use crate::{memory, plot, InputError};

#[derive(Args)]
pub struct BenchArgs {
    /// Backends to run (default: every one compiled in).
    #[arg(long, value_delimiter = ',')]
    pub backends: Option<Vec<String>>,
    /// Output folder for bench.csv and the plots.
    #[arg(long, default_value = "bench")]
    pub out: PathBuf,
    /// The reduced matrix: orders 2, 4, 6 and three sizes per series, without the crowd.
    #[arg(long)]
    pub quick: bool,
    /// Only these series (default: all): default, vertices, spheres, stiff, culling, crowd.
    #[arg(long, value_delimiter = ',')]
    pub series: Option<Vec<String>>,
    /// Rays per vertex of the reference (its noise is the floor of every error figure).
    /// Scenes with many vertices get fewer (at most 2^26 rays a frame, at least 64 each).
    #[arg(long, default_value_t = 1024)]
    pub reference_rays: usize,
}

/// One cell of the matrix.
pub struct Row {
    pub scene: String,
    pub series: &'static str,
    pub size: usize,
    pub vertices: usize,
    pub backend: String,
    pub method: String,
    pub order: usize,
    /// `full` (the scene's culling), `horizon` (no small-angle culling, no level of detail)
    /// or `off`.
    pub culling: &'static str,
    pub reference_rays: usize,
    /// RMSE against the reference under the SH-projected light (the method's visibility error).
    pub rmse: f64,
    /// RMSE against the reference under the environment image (what the user sees).
    pub rmse_full: f64,
    /// [`Row::rmse`] and [`Row::rmse_full`] net of the reference's own noise (its standard
    /// error, from independent ray groups, taken out in quadrature).
    pub rmse_net: f64,
    /// See [`Row::rmse_net`].
    pub rmse_full_net: f64,
    pub max: f64,
    pub mean_reference: f64,
    pub frame_ms: f64,
    pub stages: StageTimes,
    /// Vertex-blocker pairs computed (spheres accumulated plus fields multiplied).
    pub pairs: u64,
    /// Pairs culled (spheres and fields).
    pub culled: u64,
    /// Vertices shading clamped into `[0, unshadowed]` in the last timed frame.
    pub clamped: u64,
    /// Peak resident memory of the process during the cell (set-up and frames).
    pub peak_rss: Option<u64>,
    /// Bytes of the pipeline's buffers on the backend.
    pub buffer_bytes: usize,
}

impl Row {
    pub fn ns_per_pair(&self) -> f64 {
        let work = self.stages[Stage::Accumulate] + self.stages[Stage::Fields];
        if self.pairs == 0 {
            0.0
        } else {
            work * 1e9 / self.pairs as f64
        }
    }

    pub fn label(&self) -> String {
        format!("{} {} order {}", self.backend, self.method, self.order)
    }
}

/// A scene of the matrix.
struct BenchScene {
    name: String,
    series: &'static str,
    size: usize,
    /// Scenes with the same geometry share one reference.
    reference: String,
    culling: &'static str,
    methods: &'static [Method],
    orders: Vec<usize>,
    scene: Scene,
}

const ALL_METHODS: &[Method] = &Method::ALL;
/// Stiff cases are SHEXP's (their blockers are hundreds of exact spheres, not fields).
const SHEXP_METHODS: &[Method] = &Method::SHEXP;
/// PSF with hundreds of fields would hold gigabytes of fields: its series stop at 64.
const MAX_PSF_FIELDS: usize = 64;

const HEADER: &str = "[camera]\neye = [0.0, -4.5, 3.5]\ntarget = [0.0, 0.0, 0.0]\nfov_deg = 45\nwidth = 320\nheight = 180\n[light]\nsky = \"default\"\n";

fn bench_scene(text: &str) -> Result<Scene> {
    Ok(scene::parse(text, "<bench scene>", Path::new("."))?)
}

fn sphere_object(k: usize, radius: f64, at: [f64; 3]) -> String {
    format!(
        "[[object]]\nname = \"s{k}\"\nmesh = \"sphere\"\nradius = {radius}\nreceiver = false\n\
         blocker = \"spheres\"\nspheres = 1\nfit = \"exact\"\nfield_face = 8\nfield_rays = 128\n\
         [[object.key]]\ntime = 0.0\ntranslate = [{}, {}, {}]\n",
        at[0], at[1], at[2]
    )
}

/// A 4 m plane of `cells` x `cells` cells under `spheres` exact spheres in a grid 0.8 m up.
fn series_scene(cells: usize, spheres: usize) -> Result<Scene> {
    bench_scene(&series_text(cells, spheres))
}

/// The scene file of [`series_scene`].
fn series_text(cells: usize, spheres: usize) -> String {
    let mut text = format!(
        "frames = 1\n{HEADER}[[object]]\nname = \"ground\"\nmesh = \"plane\"\nsize = [4.0, 4.0]\ncells = {cells}\n"
    );
    let side = (spheres as f64).sqrt().ceil() as usize;
    let radius = (0.6 / side as f64).min(0.3);
    for k in 0..spheres {
        let (i, j) = (k % side, k / side);
        let at = |t: usize| -1.5 + 3.0 * (t as f64 + 0.5) / side as f64;
        text.push_str(&sphere_object(k, radius, [at(i), at(j), 0.8]));
    }
    text
}

/// A sparse scene: a 20 m plane (127 x 127 cells) under 256 spheres of radius 0.1 m
/// scattered 0.2-1 m up, so most vertex-sphere pairs are far apart or below the horizon.
fn sparse_scene(culling: &str) -> Result<Scene> {
    let mut text = format!(
        "frames = 1\n{HEADER}{culling}[[object]]\nname = \"ground\"\nmesh = \"plane\"\nsize = [20.0, 20.0]\ncells = 127\n"
    );
    let mut rng = sh_core::sampling::SplitMix64::new(0x5BA);
    for k in 0..256 {
        let at = [
            rng.range(-9.5, 9.5),
            rng.range(-9.5, 9.5),
            rng.range(0.2, 1.0),
        ];
        text.push_str(&sphere_object(k, 0.1, at));
    }
    bench_scene(&text)
}

/// The crowd scene file (20 glTF robots on a shared ground), shipped in the repository.
const CROWD_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/scenes/crowd.toml");

/// The series of the matrix, as `--series` names them.
const SERIES: [&str; 6] = [
    "default", "vertices", "spheres", "stiff", "culling", "crowd",
];

fn scenes(quick: bool, crowd: bool) -> Result<Vec<BenchScene>> {
    let orders: Vec<usize> = if quick {
        vec![2, 4, 6]
    } else {
        // Every order every backend runs (the GPU kernels' orders).
        runtime::kernels::GPU_ORDERS.map(|o| o as usize).collect()
    };
    let vertex_cells: &[usize] = if quick {
        &[31, 63, 127]
    } else {
        &[31, 63, 127, 255, 511, 999]
    };
    let sphere_counts: &[usize] = if quick {
        &[1, 8, 64]
    } else {
        &[1, 4, 16, 64, 256, 1024]
    };
    let entry = |name: String, series, size, methods, orders: &[usize], scene| BenchScene {
        reference: name.clone(),
        name,
        series,
        size,
        culling: "full",
        methods,
        orders: orders.to_vec(),
        scene,
    };
    let mut out = vec![entry(
        "default".into(),
        "default",
        0,
        ALL_METHODS,
        &orders,
        scene::default_scene(),
    )];
    for &cells in vertex_cells {
        let n = (cells + 1) * (cells + 1);
        let scene = series_scene(cells, 8)?;
        out.push(entry(
            format!("plane_{n}"),
            "vertices",
            n,
            ALL_METHODS,
            &orders,
            scene,
        ));
    }
    for &count in sphere_counts {
        let scene = series_scene(127, count)?;
        out.push(entry(
            format!("spheres_{count}"),
            "spheres",
            count,
            ALL_METHODS,
            &orders,
            scene,
        ));
    }
    for case in sh_exp::stiff::stiff_cases() {
        // The radius-0 case has no scene form (a scene sphere needs a radius).
        if case.spheres.iter().any(|s| s[3] <= 0.0) {
            continue;
        }
        let scene = scene::stiff::stiff_scene(case.name, &case.spheres)?;
        let name = format!("stiff_{}", case.name);
        // Quick: order 4 only (hundreds of sphere meshes make these frames raster-bound).
        let stiff_orders: &[usize] = if quick { &[4] } else { &orders };
        let count = case.spheres.len();
        out.push(entry(
            name,
            "stiff",
            count,
            SHEXP_METHODS,
            stiff_orders,
            scene,
        ));
    }
    // The crowd (full matrix only: 160k receivers, each order's reference traces ~67M rays).
    if crowd && !quick {
        let scene = scene::load(Path::new(CROWD_SCENE))?;
        // The series' size: its characters (every blocker; the ground blocks nothing).
        let characters = scene.objects.iter().filter(|o| o.blocks()).count();
        out.push(entry(
            "crowd".into(),
            "crowd",
            characters,
            SHEXP_METHODS,
            &[2, 4, 6],
            scene,
        ));
    }
    for (culling, toml) in [
        ("full", ""),
        (
            "horizon",
            "[culling]\nmin_angle_deg = 0.0\nlod_angle_deg = 0.0\n",
        ),
        (
            "off",
            "[culling]\nmin_angle_deg = 0.0\nlod_angle_deg = 0.0\nhorizon = false\n",
        ),
    ] {
        let scene = sparse_scene(toml)?;
        let mut e = entry(
            format!("sparse_{culling}"),
            "culling",
            256,
            &[Method::Shexp(ExpMethod::HYB)],
            &[4],
            scene,
        );
        e.reference = "sparse".into();
        e.culling = culling;
        out.push(e);
    }
    Ok(out)
}

/// Per (reference scene, order), the ray-traced frame and its rays per receiver.
type References = HashMap<(String, usize), (ReferenceFrame, usize)>;

/// Rays per receiver vertex of a reference: as asked, but at most 2^26 a frame (at least 64).
fn reference_rays(requested: usize, receivers: usize) -> usize {
    requested.min(((1usize << 26) / receivers.max(1)).max(64))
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
    if args.reference_rays == 0 {
        return Err(InputError("--reference-rays must be at least 1".into()).into());
    }
    if let Some(series) = &args.series {
        for name in series {
            if !SERIES.contains(&name.as_str()) {
                return Err(InputError(format!(
                    "--series {name}: no such series (series: {})",
                    SERIES.join(", ")
                ))
                .into());
            }
            if args.quick && name == "crowd" {
                return Err(InputError(
                    "--series crowd: the crowd is in the full matrix only (drop --quick)".into(),
                )
                .into());
            }
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let wanted = |series: &str| {
        args.series
            .as_ref()
            .is_none_or(|list| list.iter().any(|name| name == series))
    };
    let mut scenes = scenes(args.quick, wanted("crowd"))?;
    scenes.retain(|s| wanted(s.series));
    let cells: usize = scenes
        .iter()
        .map(|s| s.methods.len() * s.orders.len())
        .sum();
    let progress = indicatif::ProgressBar::new((cells * backends.len()) as u64);
    let mut references = References::new();
    let mut rows = Vec::new();
    // Cells a device cannot hold (a buffer beyond its storage-binding limit).
    let mut left_out = Vec::new();
    let mut devices = Vec::new();
    for backend in &backends {
        // Benches time the pipelines, not the validation layer.
        let result = with_backend!(backend.as_str(), validation = Some(false), |b| {
            devices.push(b.adapter_info());
            matrix(
                &b,
                backend,
                &scenes,
                &args,
                &mut references,
                &progress,
                &mut left_out,
            )
        });
        rows.extend(result?);
    }
    progress.finish_and_clear();
    for ((name, order), (reference, rays)) in &references {
        let s = scenes.iter().find(|s| &s.reference == name).unwrap();
        rows.push(Row {
            scene: name.clone(),
            series: s.series,
            size: s.size,
            vertices: reference.radiance.len(),
            backend: "cpu".into(),
            method: "reference".into(),
            order: *order,
            culling: "full",
            reference_rays: *rays,
            rmse: 0.0,
            rmse_full: 0.0,
            rmse_net: 0.0,
            rmse_full_net: 0.0,
            max: 0.0,
            mean_reference: 0.0,
            frame_ms: reference.seconds * 1e3,
            stages: StageTimes::default(),
            pairs: 0,
            culled: 0,
            clamped: 0,
            peak_rss: None,
            buffer_bytes: 0,
        });
    }
    rows.sort_by(|a, b| {
        (&a.series, a.size, &a.scene, &a.backend, &a.method, a.order)
            .cmp(&(&b.series, b.size, &b.scene, &b.backend, &b.method, b.order))
    });
    let csv = args.out.join("bench.csv");
    write_csv(&csv, &rows)?;
    let document = report(&rows, &args, &devices, &left_out);
    println!("\n{document}");
    let readme = args.out.join("README.md");
    field_bake::format::write_atomically(&readme, document.as_bytes())
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", readme.display()))?;
    println!("wrote {}", csv.display());
    println!("wrote {}", readme.display());
    for written in plot::plots(&rows, &args.out)? {
        println!("wrote {}", written.display());
    }
    Ok(())
}

fn matrix<B: Backend>(
    backend: &B,
    name: &str,
    scenes: &[BenchScene],
    args: &BenchArgs,
    references: &mut References,
    progress: &indicatif::ProgressBar,
    left_out: &mut Vec<String>,
) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for entry in scenes {
        let blockers = entry.scene.objects.iter().filter(|o| o.blocks()).count();
        // Only receivers are traced; the others get the closed form.
        let receivers: usize = entry
            .scene
            .objects
            .iter()
            .filter(|o| o.receiver)
            .map(|o| o.mesh.positions.len())
            .sum();
        let rays = reference_rays(args.reference_rays, receivers);
        for &order in &entry.orders {
            let key = (entry.reference.clone(), order);
            if !references.contains_key(&key) {
                let mut at_order = entry.scene.clone();
                at_order.order = order;
                let reference =
                    reference_frame(&at_order, 0, rays, 0xBE7C, Lights::ProjectedAndFull);
                references.insert(key.clone(), (reference, rays));
            }
            for method in entry.methods {
                progress.inc(1);
                let mut scene = entry.scene.clone();
                scene.order = order;
                if *method == Method::Psf && blockers > MAX_PSF_FIELDS {
                    continue;
                }
                scene.use_method(*method);
                let exp = runtime::Kernel::Exp {
                    order: order as u32,
                    method: scene.method,
                };
                if !backend.supports(&exp) {
                    continue;
                }
                memory::reset_peak();
                let mut pipeline = match FramePipeline::new(backend, &scene) {
                    Err(RuntimeError::Backend(e @ BackendError::TooLarge { .. })) => {
                        left_out.push(format!("{name} {method} order {order} {}: {e}", entry.name));
                        continue;
                    }
                    pipeline => pipeline?,
                };
                // The matrix reports every stage (and ns per pair), so GPU frames wait after
                // each stage; `prt render` shows the one-submission frame (a few % faster on
                // llvmpipe).
                pipeline.set_sync_stages(true);
                // One warm-up frame (shader compilation, first-touch), then timed frames
                // until a quarter second has passed (at least one, at most 2 or 5).
                pipeline.render(backend, &scene, 0)?;
                let most = if args.quick { 2 } else { 5 };
                let (mut stages, mut repeats) = (StageTimes::default(), 0);
                let mut last = None;
                while repeats < most && (repeats == 0 || stages.total() < 0.25) {
                    let result = pipeline.render(backend, &scene, 0)?;
                    stages.accumulate(&result.times);
                    last = Some(result.pairs);
                    repeats += 1;
                }
                let stages = stages.scaled(1.0 / repeats as f64);
                let pairs = last.expect("one timed frame");
                let vertex_data = pipeline.vertices(backend)?;
                let stats = compare(&vertex_data.radiance, &references[&key].0);
                let full = compare_full(&vertex_data.radiance, &references[&key].0)
                    .expect("the bench traces the full light");
                let peak = memory::peak_bytes();
                rows.push(Row {
                    scene: entry.name.clone(),
                    series: entry.series,
                    size: entry.size,
                    vertices: pipeline.layout.vertices,
                    backend: name.to_string(),
                    method: method.to_string(),
                    order,
                    culling: entry.culling,
                    reference_rays: rays,
                    rmse: stats.rmse,
                    rmse_full: full.rmse,
                    rmse_net: stats.rmse_net,
                    rmse_full_net: full.rmse_net,
                    max: stats.max,
                    mean_reference: stats.mean_reference,
                    frame_ms: stages.total() * 1e3,
                    stages,
                    pairs: pairs.accumulated + pairs.fields_multiplied,
                    culled: pairs.culled + pairs.fields_culled,
                    clamped: pairs.clamped,
                    peak_rss: peak,
                    buffer_bytes: pipeline.buffer_bytes(),
                });
            }
        }
    }
    Ok(rows)
}

fn write_csv(path: &Path, rows: &[Row]) -> Result<()> {
    let mut csv = String::from(
        "scene,series,size,vertices,backend,method,order,culling,reference_rays,rmse,max,mean_reference,frame_ms",
    );
    for stage in Stage::ALL {
        let name = stage.name().replace(' ', "_").replace(['(', ')'], "");
        write!(csv, ",{name}_ms")?;
    }
    csv.push_str(
        ",pairs,culled_pairs,ns_per_pair,peak_rss_mb,buffers_mb,clamped_vertices,rmse_full_light,rmse_net,rmse_full_light_net\n",
    );
    for r in rows {
        write!(
            csv,
            "{},{},{},{},{},{},{},{},{},{:.6e},{:.6e},{:.6e},{:.4}",
            r.scene,
            r.series,
            r.size,
            r.vertices,
            r.backend,
            r.method,
            r.order,
            r.culling,
            r.reference_rays,
            r.rmse,
            r.max,
            r.mean_reference,
            r.frame_ms
        )?;
        for (_, s) in r.stages.iter() {
            write!(csv, ",{:.4}", s * 1e3)?;
        }
        let mb = |b: Option<u64>| b.map(|b| format!("{:.1}", b as f64 / 1e6));
        writeln!(
            csv,
            ",{},{},{:.2},{},{:.3},{},{:.6e},{:.6e},{:.6e}",
            r.pairs,
            r.culled,
            r.ns_per_pair(),
            mb(r.peak_rss).unwrap_or_default(),
            r.buffer_bytes as f64 / 1e6,
            r.clamped,
            r.rmse_full,
            r.rmse_net,
            r.rmse_full_net
        )?;
    }
    let temporary = path.with_extension("csv.partial");
    std::fs::write(&temporary, csv).with_context(|| format!("writing {}", temporary.display()))?;
    std::fs::rename(&temporary, path).with_context(|| format!("writing {}", path.display()))
}

/// Least-squares slope of `ln y` against `ln x`.
pub fn exponent(points: &[(f64, f64)]) -> Option<f64> {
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

/// RMSEs closer than this fraction of themselves are the same error to the Pareto front:
/// one method on two backends differs by f32 rounding (~1e-5 of the RMSE on the default
/// scene), methods and orders by percents. Without it a backend 6x slower stood on the
/// front for an error 5e-6 of itself lower.
pub const RMSE_TIE: f64 = 1e-3;

/// The rows no other row beats: none is faster at an error within [`RMSE_TIE`] of theirs
/// or lower, nor as fast at a lower error.
pub fn pareto<'a>(rows: &[&'a Row]) -> Vec<&'a Row> {
    // Acyclic (a chain of beats never gets slower and gets faster or more accurate at
    // each step), so some row is always left.
    let beats = |o: &Row, r: &Row| {
        (o.frame_ms < r.frame_ms && o.rmse <= r.rmse * (1.0 + RMSE_TIE))
            || (o.frame_ms <= r.frame_ms && o.rmse < r.rmse)
    };
    rows.iter()
        .filter(|r| !rows.iter().any(|o| beats(o, r)))
        .copied()
        .collect()
}

/// The default scene's cells of the pipelines (not the reference).
pub fn default_cells(rows: &[Row]) -> Vec<&Row> {
    rows.iter()
        .filter(|r| r.series == "default" && r.method != "reference")
        .collect()
}

/// A (backend, method) line of a scaling series: its `(size, ms per frame)` points.
pub type Series = ((String, String), Vec<(f64, f64)>);

/// Per series, per (backend, method), the order-4 points `(size, ms per frame)`.
pub fn scaling_series(rows: &[Row], series: &str) -> Vec<Series> {
    let mut keys: Vec<(String, String)> = rows
        .iter()
        .filter(|r| r.series == series && r.order == 4)
        .map(|r| (r.backend.clone(), r.method.clone()))
        .collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .map(|(backend, method)| {
            let points = series_cells(rows, series, &backend, &method)
                .map(|r| (r.size as f64, r.frame_ms))
                .collect();
            ((backend, method), points)
        })
        .collect()
}

/// The order-4 cells of one line of a scaling series. The reference's time counts only at
/// sizes traced with the full ray count (big scenes get fewer rays).
fn series_cells<'a>(
    rows: &'a [Row],
    series: &'a str,
    backend: &'a str,
    method: &'a str,
) -> impl Iterator<Item = &'a Row> {
    let full_rays = rows
        .iter()
        .filter(|r| r.series == series)
        .map(|r| r.reference_rays)
        .max()
        .unwrap_or(0);
    rows.iter().filter(move |r| {
        r.series == series
            && r.order == 4
            && r.backend == backend
            && r.method == method
            && (method != "reference" || r.reference_rays == full_rays)
    })
}

fn megabytes(bytes: Option<u64>) -> String {
    bytes
        .map(|b| format!("{:.0}", b as f64 / 1e6))
        .unwrap_or_default()
}

/// The results document (Markdown): what was measured, on what, and every table; printed
/// by `prt bench` and written as `README.md` beside the CSV and the plots.
fn report(rows: &[Row], args: &BenchArgs, devices: &[AdapterInfo], left_out: &[String]) -> String {
    let mut doc = String::new();
    let command = std::env::args()
        .map(|a| if a.contains(' ') { format!("'{a}'") } else { a })
        .collect::<Vec<_>>()
        .join(" ");
    let _ = writeln!(
        doc,
        "# prt bench results\n\n\
         Written by `prt bench` (`{}`); do not edit: run it again instead.\n\n\
         - Matrix: {}; references trace {} rays per receiver (capped as bench.csv's \
         `reference_rays` says).\n- CPU: {}, {} threads.\n- Devices:",
        command.trim_start_matches(|c: char| c != ' ').trim(),
        if args.quick { "quick" } else { "full" },
        args.reference_rays,
        cpu_model(),
        std::thread::available_parallelism().map_or(0, |n| n.get()),
    );
    for d in devices {
        let _ = writeln!(doc, "  - {}: {} ({})", d.backend, d.device, d.driver);
    }
    let _ = writeln!(
        doc,
        "\nFiles: [bench.csv](bench.csv) (every cell), \
         [error against time](error_vs_time.png), [scaling in vertices](scaling_vertices.png), \
         [scaling in spheres](scaling_spheres.png).\n\n\
         ![error against time](error_vs_time.png)\n"
    );
    // Only the sections of the series that ran (`--series`).
    let ran = |series: &str| rows.iter().any(|r| r.series == series);
    if ran("default") {
        doc.push_str(&front_section(rows, args.reference_rays));
        doc.push_str(&light_section(rows));
        doc.push_str(&budget_section(rows));
    }
    if ran("vertices") || ran("spheres") {
        doc.push_str(&scaling_section(rows));
    }
    if ran("stiff") {
        doc.push_str(&stiff_section(rows));
    }
    if ran("culling") {
        doc.push_str(&culling_section(rows));
    }
    if ran("crowd") {
        doc.push_str(&crowd_section(rows));
    }
    if !left_out.is_empty() {
        let _ = writeln!(
            doc,
            "\n## Cells left out ({}): the device cannot hold them\n",
            left_out.len()
        );
        for cell in left_out {
            let _ = writeln!(doc, "- {cell}");
        }
    }
    doc
}

/// The CPU's model name (Linux), or "unknown".
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, name)| name.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// The stages the default scene's table times, in its column order: all but the host's
/// animation and the skinning.
fn front_stages() -> impl Iterator<Item = Stage> {
    Stage::ALL
        .into_iter()
        .filter(|s| !matches!(s, Stage::Animate | Stage::Skin))
}

/// Every method and backend at order 4 on the default scene, the Pareto front marked.
fn front_section(rows: &[Row], rays: usize) -> String {
    let mut doc = String::new();
    let cells = default_cells(rows);
    let mut at4: Vec<&Row> = cells.iter().copied().filter(|r| r.order == 4).collect();
    at4.sort_by(|a, b| a.frame_ms.total_cmp(&b.frame_ms));
    let front = pareto(&at4);
    let stage_names: Vec<&str> = front_stages().map(Stage::name).collect();
    let columns = ["backend", "method", "frame ms"]
        .into_iter()
        .chain(stage_names)
        .chain([
            "rmse",
            "rmse full light",
            "max",
            "clamped vertices",
            "peak MB",
            "buffers MB",
            "Pareto",
        ])
        .collect::<Vec<_>>();
    let alignment: Vec<&str> = (0..columns.len())
        .map(|k| match k {
            0 | 1 => "---",
            k if k + 1 == columns.len() => "---",
            _ => "---:",
        })
        .collect();
    let _ = writeln!(
        doc,
        "## Default scene, order 4 (error against a {rays}-ray reference)\n\n| {} |\n| {} |",
        columns.join(" | "),
        alignment.join(" | ")
    );
    for r in &at4 {
        let on_front = front.iter().any(|f| std::ptr::eq(*f, *r));
        let _ = writeln!(
            doc,
            "| {} | {} | {:.2} | {} | {:.3e} | {:.3e} | {:.3e} | {} | {} | {:.2} | {} |",
            r.backend,
            r.method,
            r.frame_ms,
            front_stages()
                .map(|stage| format!("{:.2}", r.stages[stage] * 1e3))
                .collect::<Vec<_>>()
                .join(" | "),
            r.rmse,
            r.rmse_full,
            r.max,
            r.clamped,
            megabytes(r.peak_rss),
            r.buffer_bytes as f64 / 1e6,
            if on_front { "*" } else { "" }
        );
    }
    if let Some(reference) = rows
        .iter()
        .find(|r| r.series == "default" && r.method == "reference" && r.order == 4)
    {
        // Its frame time alone, the other cells empty.
        let _ = writeln!(
            doc,
            "| cpu | reference (ray tracing, both lights) | {:.2} |{}",
            reference.frame_ms,
            " |".repeat(columns.len() - 3)
        );
    }
    doc
}

/// The cheapest configuration per error budget, overall and among SHEXP alone.
/// The default scene's error against the full light (what the user sees) and against the
/// SH-projected light (what the method controls), per method and order, on the CPU backend.
fn light_section(rows: &[Row]) -> String {
    let cells: Vec<&Row> = default_cells(rows)
        .into_iter()
        .filter(|r| r.backend == "cpu")
        .collect();
    let mut orders: Vec<usize> = cells.iter().map(|r| r.order).collect();
    orders.sort_unstable();
    orders.dedup();
    let mut doc = String::new();
    let _ = writeln!(
        doc,
        "\n## Default scene: RMSE against the full light / against the SH-projected light (cpu)\n\n\
         The full light is the environment image itself (importance-sampled), so its error also \
         holds the SH truncation of the light; the projected light is what the method controls.\n\n\
         | method | {} |\n| --- |{}",
        orders.iter().map(|o| format!("order {o}")).collect::<Vec<_>>().join(" | "),
        " ---: |".repeat(orders.len())
    );
    let mut methods: Vec<&str> = cells.iter().map(|r| r.method.as_str()).collect();
    methods.dedup();
    methods.sort_unstable();
    methods.dedup();
    for method in methods {
        let row: Vec<String> = orders
            .iter()
            .map(|&o| {
                cells
                    .iter()
                    .find(|r| r.method == method && r.order == o)
                    .map_or("-".into(), |r| {
                        format!("{:.3e} / {:.3e}", r.rmse_full, r.rmse)
                    })
            })
            .collect();
        let _ = writeln!(doc, "| {method} | {} |", row.join(" | "));
    }
    doc
}

/// `a` and `b` in scientific notation with as few digits (3 to 9) as tell them apart: two
/// backends' errors of one method can differ in the fifth digit only (f32 rounding).
fn distinct_digits(a: f64, b: f64) -> (String, String) {
    for digits in 3..=9 {
        let (x, y) = (format!("{a:.digits$e}"), format!("{b:.digits$e}"));
        if x != y || digits == 9 {
            return (x, y);
        }
    }
    unreachable!("the loop returns at 9 digits")
}

fn budget_section(rows: &[Row]) -> String {
    let mut doc = String::new();
    let cells = default_cells(rows);
    // The cheapest configuration within a budget is a point of the front over every
    // order and backend: each front point wins from its own error up to the next cheaper
    // point's.
    let _ = writeln!(
        doc,
        "\n## Error budgets, default scene, every order and backend\n\n\
         | budget (RMSE) | the cheapest within it | ms per frame |\n| --- | --- | ---: |"
    );
    let mut front = pareto(&cells);
    front.sort_by(|a, b| a.frame_ms.total_cmp(&b.frame_ms));
    for (k, r) in front.iter().enumerate() {
        let range = match k.checked_sub(1).map(|j| front[j]) {
            Some(cheaper) => {
                let (low, high) = distinct_digits(r.rmse, cheaper.rmse);
                format!("{low} <= budget < {high}")
            }
            None => format!("{:.3e} <= budget", r.rmse),
        };
        let _ = writeln!(doc, "| {range} | {} | {:.2} |", r.label(), r.frame_ms);
    }
    if let Some(best) = front.last() {
        let _ = writeln!(
            doc,
            "| budget < {:.3e} | none (the reference's noise bounds what is measurable) | |",
            best.rmse
        );
    }
    // Three budgets from the measured errors (everything passes; the median; just above
    // the best), each with the winner overall and among SHEXP alone (for scenes whose
    // blockers deform, where PSF is no option).
    let mut errors: Vec<f64> = cells.iter().map(|r| r.rmse).collect();
    errors.sort_by(f64::total_cmp);
    if !errors.is_empty() {
        let cheapest = |budget: f64, shexp_only: bool| {
            cells
                .iter()
                .filter(|r| r.rmse <= budget && !(shexp_only && r.method == "psf"))
                .min_by(|a, b| a.frame_ms.total_cmp(&b.frame_ms))
                .map_or("none".to_string(), |r| {
                    format!("{} ({:.2} ms, {:.3e})", r.label(), r.frame_ms, r.rmse)
                })
        };
        let _ = writeln!(
            doc,
            "\n| budget | winner overall | winner by SHEXP alone (deforming blockers) |\n\
             | --- | --- | --- |"
        );
        let (loose, middle, tight) = (
            errors[errors.len() - 1],
            errors[errors.len() / 2],
            errors[0] * 1.02,
        );
        for budget in [loose, middle, tight] {
            let _ = writeln!(
                doc,
                "| rmse <= {budget:.3e} | {} | {} |",
                cheapest(budget, false),
                cheapest(budget, true)
            );
        }
    }
    doc
}

/// Fitted scaling exponents of time per frame in receiver vertices and in spheres.
fn scaling_section(rows: &[Row]) -> String {
    let mut doc = String::new();
    for (series, what) in [("vertices", "receiver vertices"), ("spheres", "spheres")] {
        let _ = writeln!(
            doc,
            "\n## Scaling in {what} (order 4): time per frame ~ size^k\n\n\
             | backend | method | k, all sizes | sizes | k, largest 3 | k, shading alone |\n\
             | --- | --- | ---: | ---: | ---: | ---: |"
        );
        for ((backend, method), points) in scaling_series(rows, series) {
            let shading: Vec<(f64, f64)> = series_cells(rows, series, &backend, &method)
                .map(|r| (r.size as f64, r.stages.shading()))
                .collect();
            let show = |k: Option<f64>| k.map_or("-".to_string(), |k| format!("{k:.2}"));
            if let Some(k) = exponent(&points) {
                // The largest three sizes: the slope once fixed costs stop mattering.
                let largest = &points[points.len().saturating_sub(3)..];
                let _ = writeln!(
                    doc,
                    "| {backend} | {method} | {k:.2} | {} | {} | {} |",
                    points.len(),
                    show(exponent(largest)),
                    show(exponent(&shading)),
                );
            }
        }
    }
    doc
}

/// RMSE of radiance in sh-exp's stiff cases, per exp method.
fn stiff_section(rows: &[Row]) -> String {
    let mut doc = String::new();
    let _ = writeln!(
        doc,
        "\n## Stiff cases (order 4, cpu): RMSE of radiance\n\n\
         | case | ol | hyb | ps | accurate | reference's mean |\n\
         | --- | ---: | ---: | ---: | ---: | ---: |"
    );
    let stiff: Vec<&Row> = rows
        .iter()
        .filter(|r| r.series == "stiff" && r.order == 4 && r.backend == "cpu")
        .collect();
    let mut names: Vec<&str> = stiff.iter().map(|r| r.scene.as_str()).collect();
    names.dedup();
    for name in names {
        let cell = |m: &str| {
            stiff
                .iter()
                .find(|r| r.scene == name && r.method == m)
                .map(|r| format!("{:.3e}", r.rmse))
                .unwrap_or_else(|| "-".into())
        };
        let mean = stiff
            .iter()
            .find(|r| r.scene == name)
            .map_or(0.0, |r| r.mean_reference);
        let _ = writeln!(
            doc,
            "| {} | {} | {} | {} | {} | {mean:.3e} |",
            name.trim_start_matches("stiff_"),
            cell("ol"),
            cell("hyb"),
            cell("ps"),
            cell("accurate"),
        );
    }
    doc
}

/// Pairs and accumulate time with culling full, horizon-only and off.
fn culling_section(rows: &[Row]) -> String {
    let mut doc = String::new();
    let _ = writeln!(
        doc,
        "\n## Culling, sparse scene (16384 vertices, 256 spheres, HYB order 4)\n\n\
         | backend | culling | pairs | culled | accumulate ms | frame ms | rmse | saved against off |\n\
         | --- | --- | ---: | ---: | ---: | ---: | ---: | --- |"
    );
    let culling: Vec<&Row> = rows
        .iter()
        .filter(|r| r.series == "culling" && r.method != "reference")
        .collect();
    for r in &culling {
        let off = culling
            .iter()
            .find(|o| o.backend == r.backend && o.culling == "off");
        let saved = off
            .map(|o| {
                format!(
                    "{:.1}% pairs, {:.1}% accumulate time",
                    100.0 * (1.0 - r.pairs as f64 / o.pairs.max(1) as f64),
                    100.0
                        * (1.0
                            - r.stages[Stage::Accumulate] / o.stages[Stage::Accumulate].max(1e-12))
                )
            })
            .unwrap_or_default();
        let _ = writeln!(
            doc,
            "| {} | {} | {} | {} | {:.3} | {:.2} | {:.3e} | {} |",
            r.backend,
            r.culling,
            r.pairs,
            r.culled,
            r.stages[Stage::Accumulate] * 1e3,
            r.frame_ms,
            r.rmse,
            saved
        );
    }
    doc
}

/// The stages the crowd's table times, in its column order: all but the host's animation and
/// the field stages (its robots block by their spheres).
fn crowd_stages() -> impl Iterator<Item = Stage> {
    Stage::ALL
        .into_iter()
        .filter(|s| !matches!(s, Stage::Animate | Stage::Fields | Stage::Sources))
}

fn crowd_section(rows: &[Row]) -> String {
    let mut doc = String::new();
    let crowd: Vec<&Row> = rows.iter().filter(|r| r.series == "crowd").collect();
    let Some(first) = crowd.first() else {
        return doc;
    };
    let reference = |order: usize| {
        crowd
            .iter()
            .find(|r| r.method == "reference" && r.order == order)
            .map_or(0.0, |r| r.frame_ms)
    };
    let _ = writeln!(
        doc,
        "\n## Crowd: {} walking glTF robots on a shared ground\n\n\
         `assets/scenes/crowd.toml`, frame 0: {} vertices, each robot blocking by its fitted \
         sphere set, self-shadowing and shadowing the ground and the others (the workload of Sloan et al. \
         2007: 20 characters at 85 fps on a GeForce 8800 GTX). Milliseconds per frame by \
         stage; rmse against the ray-traced reference under the full light ({} rays per \
         receiver).\n",
        first.size, first.vertices, first.reference_rays,
    );
    let columns: Vec<&str> = ["backend", "method", "order", "frame ms", "fps"]
        .into_iter()
        .chain(crowd_stages().map(Stage::name))
        .chain([
            "pairs",
            "culled",
            "rmse full",
            "rmse projected",
            "clamped",
            "reference s",
        ])
        .collect();
    let alignment: Vec<&str> = (0..columns.len())
        .map(|k| if k < 2 { "---" } else { "---:" })
        .collect();
    let _ = writeln!(
        doc,
        "| {} |\n| {} |",
        columns.join(" | "),
        alignment.join(" | ")
    );
    for r in crowd.iter().filter(|r| r.method != "reference") {
        let _ = writeln!(
            doc,
            "| {} | {} | {} | {:.1} | {:.2} | {} | {} | {:.1}% | {:.3e} | {:.3e} | {} | {:.1} |",
            r.backend,
            r.method,
            r.order,
            r.frame_ms,
            1e3 / r.frame_ms.max(1e-9),
            crowd_stages()
                .map(|stage| format!("{:.1}", r.stages[stage] * 1e3))
                .collect::<Vec<_>>()
                .join(" | "),
            r.pairs,
            100.0 * r.culled as f64 / (r.pairs + r.culled).max(1) as f64,
            r.rmse_full,
            r.rmse,
            r.clamped,
            reference(r.order) / 1e3,
        );
    }
    doc
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_shipped_million_receiver_scene_is_the_series_cell() {
        // assets/scenes/bench/plane_1m.toml times the 1M cell of the vertex series by hand:
        // the same text but its comments and 10 frames instead of 1.
        let shipped = include_str!("../../assets/scenes/bench/plane_1m.toml");
        let body: String = shipped
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_eq!(
            body.replacen("frames = 10", "frames = 1", 1),
            super::series_text(999, 8)
        );
    }

    /// A cell of the default scene at `frame_ms` and `rmse`, the rest empty.
    fn cell(backend: &str, frame_ms: f64, rmse: f64) -> super::Row {
        super::Row {
            scene: "default".into(),
            series: "default",
            size: 0,
            vertices: 0,
            backend: backend.into(),
            method: "psf".into(),
            order: 2,
            culling: "full",
            reference_rays: 0,
            rmse,
            rmse_full: rmse,
            rmse_net: rmse,
            rmse_full_net: rmse,
            max: rmse,
            mean_reference: 1.0,
            frame_ms,
            stages: Default::default(),
            pairs: 0,
            culled: 0,
            clamped: 0,
            peak_rss: None,
            buffer_bytes: 0,
        }
    }

    #[test]
    fn the_front_ties_errors_within_rounding_and_keeps_real_gains() {
        let cpu = cell("cpu", 15.0, 3.65312e-2);
        // The same method on a slower backend, lower by f32 rounding alone: not on the front.
        let rounding = cell("vulkan", 86.0, 3.65310e-2);
        // Slower and lower by 1%: a real gain, on the front.
        let better = cell("wgpu", 90.0, 3.6166e-2);
        // Slower and worse: beaten.
        let worse = cell("wgpu", 95.0, 4.0e-2);
        let rows = [&cpu, &rounding, &better, &worse];
        let front: Vec<&str> = super::pareto(&rows)
            .iter()
            .map(|r| r.backend.as_str())
            .collect();
        assert_eq!(front, ["cpu", "wgpu"]);
        assert_eq!(super::pareto(&rows)[1].frame_ms, 90.0);
        // Equal times: the lower error alone stands, however close.
        let twin = cell("vulkan", 15.0, 3.65311e-2);
        let front = super::pareto(&[&cpu, &twin]);
        assert_eq!(front.len(), 1);
        assert_eq!(front[0].backend, "vulkan");
    }

    #[test]
    fn budget_bounds_get_the_digits_that_tell_them_apart() {
        assert_eq!(
            super::distinct_digits(3.6532e-2, 4.1e-2),
            ("3.653e-2".to_string(), "4.100e-2".to_string())
        );
        assert_eq!(
            super::distinct_digits(3.65301e-2, 3.65325e-2),
            ("3.6530e-2".to_string(), "3.6533e-2".to_string())
        );
    }
}
