//! `prt render`: renders a scene's frames on a backend, prints time per stage, and with
//! `--reference` the error against ray-traced ground truth per frame.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use runtime::reference::{compare, compare_full, reference_frame, ErrorStats, Lights};
use runtime::timing::StageTimes;
use runtime::{Backend, FramePipeline, ImageFile, PairStats};
use scene::{Method, Scene};

use crate::backends::with_backend;
use crate::scene_input::{load_scene_with, SceneArgs, ShadowArgs};
use crate::InputError;

#[derive(Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Backend: one of those compiled in (cargo features).
    #[arg(long, default_value = "cpu", help = crate::backends::backend_help())]
    pub backend: String,
    #[command(flatten)]
    pub shadow: ShadowArgs,
    /// Render frames 0..N-1 (default: all of the scene's).
    #[arg(long, conflicts_with = "frame")]
    pub frames: Option<usize>,
    /// Render only frame K.
    #[arg(long)]
    pub frame: Option<usize>,
    /// A folder (one PNG per frame), or a .png or .exr file for a single frame.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Also ray trace the same frames and print RMSE and max error per frame.
    #[arg(long)]
    pub reference: bool,
    /// Rays per vertex of the reference.
    #[arg(long, default_value_t = 1024)]
    pub reference_rays: usize,
    /// Pick the cheapest method and order whose RMSE against a ray-traced reference (measured
    /// now, on frame 0 of the scene, 1024 rays) is at most this (radiance units).
    #[arg(long, conflicts_with_all = ["method", "order"])]
    pub error_budget: Option<f64>,
    /// The light `--error-budget` measures against: the environment image itself (what you
    /// see, SH truncation of the light included) or its SH projection (visibility alone).
    #[arg(long, value_enum, default_value = "full", requires = "error_budget")]
    pub budget_light: BudgetLight,
    /// Write the last frame's receiver vertices (positions, normals, albedo, radiance) here.
    #[arg(long)]
    pub dump_vertices: Option<PathBuf>,
    /// Wait for the device after every stage, so each stage's time includes its device
    /// work (GPU backends otherwise record the whole frame and submit it once).
    #[arg(long)]
    pub sync_stages: bool,
}

/// The light an error budget is measured against.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BudgetLight {
    /// The environment image.
    Full,
    /// Its SH projection at each candidate's order.
    Projected,
}

/// Where frames go: a folder (created when the first frame is written, so an early error
/// leaves nothing behind) or one image file.
enum Output {
    Folder(PathBuf),
    File(PathBuf),
}

impl Output {
    /// The output `--out path` names for `frames` frames: a `.png` or `.exr` file for one
    /// frame, else a folder; any other extension is refused (a folder name has none, unless
    /// the folder exists already).
    fn for_path(path: &Path, frames: usize) -> Result<Output> {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match extension.as_deref() {
            Some("png") | Some("exr") if frames == 1 => Ok(Output::File(path.to_path_buf())),
            Some("png") | Some("exr") => Err(InputError(format!(
                "--out {}: a single file needs a single frame (--frame K)",
                path.display()
            ))
            .into()),
            Some(other) if !path.is_dir() => Err(InputError(format!(
                "--out {}: .{other} is not an image type prt writes (.png or .exr); a folder \
                 name has no extension",
                path.display()
            ))
            .into()),
            _ => Ok(Output::Folder(path.to_path_buf())),
        }
    }

    /// Where frame `frame`'s image goes (`suffix`: `""` or `"_reference"`).
    fn image_path(&self, frame: usize, suffix: &str) -> PathBuf {
        match self {
            Output::Folder(dir) => dir.join(format!("frame_{frame:04}{suffix}.png")),
            Output::File(path) if suffix.is_empty() => path.clone(),
            Output::File(path) => {
                let stem = path.file_stem().unwrap_or_default().to_string_lossy();
                let extension = path.extension().unwrap_or_default().to_string_lossy();
                path.with_file_name(format!("{stem}{suffix}.{extension}"))
            }
        }
    }
}

/// What each blocker of `scene` shadows by: `walker spheres (hyb), crate field (psf)`.
fn blocker_methods(scene: &Scene) -> String {
    let blockers: Vec<String> = scene
        .objects
        .iter()
        .filter_map(|o| match o.kind {
            scene::BlockerKind::None => None,
            scene::BlockerKind::Spheres => {
                Some(format!("{} spheres ({})", o.name, scene.method.name()))
            }
            scene::BlockerKind::Field => Some(format!("{} field (psf)", o.name)),
        })
        .collect();
    if blockers.is_empty() {
        "none".into()
    } else {
        blockers.join(", ")
    }
}

pub fn run(args: RenderArgs) -> Result<()> {
    let scene = load_scene_with(&args.scene, args.shadow.order, args.shadow.method)?;
    if let Some(budget) = args.error_budget {
        if !(budget.is_finite() && budget > 0.0) {
            return Err(InputError(format!("--error-budget {budget} must be positive")).into());
        }
    }
    let frames: Vec<usize> = match (args.frame, args.frames) {
        (Some(k), _) if k < scene.frames => vec![k],
        (Some(k), _) => {
            return Err(InputError(format!(
                "--frame {k}: the scene has frames 0..{}",
                scene.frames
            ))
            .into())
        }
        (None, Some(0)) => return Err(InputError("--frames must be at least 1".into()).into()),
        (None, Some(n)) => (0..n).collect(),
        (None, None) => (0..scene.frames).collect(),
    };
    if args.reference_rays == 0 || args.reference_rays > 1 << 20 {
        return Err(InputError("--reference-rays must be in 1..=1048576".into()).into());
    }
    let output = Output::for_path(&args.out, frames.len())?;
    with_backend!(args.backend.as_str(), validation = None, |backend| {
        render(&backend, &scene, &frames, &output, &args)
    })
}

fn render<B: Backend>(
    backend: &B,
    scene: &Scene,
    frames: &[usize],
    output: &Output,
    args: &RenderArgs,
) -> Result<()> {
    let chosen;
    let scene = match args.error_budget {
        Some(budget) => {
            chosen = choose_for_budget(backend, scene, budget, args.budget_light)?;
            &chosen
        }
        None => scene,
    };
    let setup = Instant::now();
    let mut pipeline = FramePipeline::new(backend, scene).context("setting up the pipeline")?;
    pipeline.set_sync_stages(args.sync_stages);
    print_setup(
        backend,
        scene,
        &pipeline,
        frames.len(),
        setup.elapsed().as_secs_f64(),
    );
    if let Output::Folder(dir) = output {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let totals = render_frames(backend, scene, &pipeline, frames, output, args)?;
    totals.print(frames.len(), args.reference_rays);
    if let Some(path) = &args.dump_vertices {
        let vertices = pipeline.vertices(backend)?;
        let receivers = pipeline.receivers();
        crate::npz::write_vertices(path, &vertices, &receivers)?;
        println!(
            "wrote {} receiver vertices to {}",
            receivers.iter().filter(|r| **r).count(),
            path.display()
        );
    }
    let references = if args.reference {
        " and their ray-traced references (_reference)"
    } else {
        ""
    };
    match output {
        Output::File(path) => println!("wrote {}{references}", path.display()),
        Output::Folder(dir) => println!(
            "wrote {} frame(s){references} to {}",
            frames.len(),
            dir.display()
        ),
    }
    Ok(())
}

/// The scene, backend, plan and field provenance lines before the first frame.
fn print_setup<B: Backend>(
    backend: &B,
    scene: &Scene,
    pipeline: &FramePipeline<B>,
    frames: usize,
    setup_seconds: f64,
) {
    let info = backend.adapter_info();
    let layout = &pipeline.layout;
    println!(
        "scene {}: {} vertices, {} triangles, {} spheres in {} clusters, {} bones",
        scene.source,
        layout.vertices,
        layout.triangles,
        layout.spheres,
        layout.clusters,
        layout.bones
    );
    println!(
        "backend {} ({}), order {}, {} frame(s), setup {:.1} ms",
        info.backend,
        info.device,
        scene.order,
        frames,
        setup_seconds * 1e3
    );
    println!("blockers: {}", blocker_methods(scene));
    println!("light: {}", light_summary(&scene.light));
    println!(
        "shading: visibility window {}; sun shadows {}",
        visibility_window_summary(scene),
        scene.shading.sun_shadows.name()
    );
    println!(
        "plan: shexp {} ({} spheres, overlap {}, level of detail {}), psf {} ({} fields, {:.2} MB), srf {} ({} local lights, {:.2} MB), sun visibility {}",
        if pipeline.plan.spheres { "on" } else { "off" },
        layout.shexp_spheres,
        match scene.culling.overlap {
            scene::Overlap::Merge { tolerance } => {
                format!("merge {tolerance}, {} slots", scene.culling.list_slots)
            }
            scene::Overlap::Contained => format!("contained, {} slots", scene.culling.list_slots),
            scene::Overlap::Sum => "sum".to_string(),
        },
        match scene.culling.lod_angle_deg {
            0.0 => "off".to_string(),
            degrees => format!("below {degrees} deg"),
        },
        if pipeline.plan.fields { "on" } else { "off" },
        pipeline.fields().map_or(0, |f| f.len()),
        pipeline.fields().map_or(0, |f| f.bytes) as f64 / 1e6,
        if pipeline.plan.sources { "on" } else { "off" },
        pipeline.sources().map_or(0, |s| s.len()),
        pipeline.sources().map_or(0, |s| s.bytes) as f64 / 1e6,
        if pipeline.plan.sun {
            format!(
                "past every blocker's spheres ({} of them)",
                layout.spheres
            )
        } else {
            "off".to_string()
        },
    );
    let names = |list: &[String]| {
        if list.is_empty() {
            "none".to_string()
        } else {
            list.join(", ")
        }
    };
    println!(
        "self-shadowing: {}; left out (flat or convex): {}",
        names(&pipeline.plan.self_shadowed),
        names(&pipeline.plan.self_shadow_left_out)
    );
    let provenance = pipeline
        .fields()
        .into_iter()
        .chain(pipeline.sources())
        .flat_map(|set| &set.provenance);
    for (name, provenance) in provenance {
        match provenance {
            runtime::fields::Provenance::Cached(path) => {
                println!("field of '{name}': cached {}", path.display())
            }
            runtime::fields::Provenance::File(path) => {
                println!("field of '{name}': field_file {}", path.display())
            }
            runtime::fields::Provenance::Baked { rejected: None } => {
                println!("field of '{name}': baked")
            }
            runtime::fields::Provenance::Baked {
                rejected: Some(reason),
            } => println!("field of '{name}': baked again (cached file rejected: {reason})"),
        }
    }
}

/// Renders and writes every frame (with its reference under `--reference`).
fn render_frames<B: Backend>(
    backend: &B,
    scene: &Scene,
    pipeline: &FramePipeline<B>,
    frames: &[usize],
    output: &Output,
    args: &RenderArgs,
) -> Result<Totals> {
    let progress = if args.reference || frames.len() < 2 {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(frames.len() as u64)
    };
    let mut totals = Totals::default();
    if args.reference {
        println!(
            "frame  rmse full  rmse proj  max full   mean ref   ref s.e.   visible  buried  pipeline ms  reference ms"
        );
    }
    for &frame in frames {
        let result = pipeline.render(backend, scene, frame)?;
        let write = Instant::now();
        write_image(&result.image, &output.image_path(frame, ""), scene)?;
        totals.write_seconds += write.elapsed().as_secs_f64();
        if args.reference {
            let vertices = pipeline.vertices(backend)?;
            let reference = reference_frame(
                scene,
                frame,
                args.reference_rays,
                0x5EED + frame as u64,
                Lights::ProjectedAndFull,
            );
            let projected = compare(&vertices.radiance, &reference);
            let full =
                compare_full(&vertices.radiance, &reference).expect("the full light was traced");
            let shading = result.times.shading();
            println!(
                "{frame:5}  {:.3e}  {:.3e}  {:.3e}  {:.3e}  {:.3e}  {:7}  {:6}  {:11.2}  {:12.1}",
                full.rmse,
                projected.rmse,
                full.max,
                full.mean_reference,
                full.mean_standard_error,
                full.vertices,
                full.buried,
                shading * 1e3,
                reference.seconds * 1e3
            );
            // The reference image is what the user would see: the full light.
            let traced = reference.full.as_ref().expect("the full light was traced");
            for (radiance, suffix) in [
                (&traced.radiance, "_reference"),
                (&reference.radiance, "_reference_projected"),
            ] {
                let colors: Vec<[f32; 3]> = radiance.iter().map(|c| c.map(|v| v as f32)).collect();
                let image = pipeline.raster_colors(backend, scene, &colors)?;
                write_image(&image, &output.image_path(frame, suffix), scene)?;
            }
            totals.errors.push(FrameErrors {
                full,
                projected,
                shading,
                traced: reference.seconds,
            });
        }
        totals.times.accumulate(&result.times);
        totals.host.accumulate(&result.host);
        // The clock of the frames (one backend and mode: the same for all but a frame whose
        // work was split); an untimed frame makes the table untimed.
        totals.clock = match (totals.clock, result.clock) {
            (None, clock) => Some(clock),
            (Some(a), b) if a == b => Some(a),
            _ => Some(runtime::StageClock::Untimed),
        };
        totals.submits.submissions += result.submits.submissions;
        totals.submits.waits += result.submits.waits;
        totals.pairs.accumulated += result.pairs.accumulated;
        totals.pairs.culled += result.pairs.culled;
        totals.pairs.fields_multiplied += result.pairs.fields_multiplied;
        totals.pairs.fields_culled += result.pairs.fields_culled;
        // The mean move over every clamped vertex of every frame, weighted by the counts.
        let clamped = totals.pairs.clamped + result.pairs.clamped;
        if clamped > 0 {
            totals.pairs.clamped_mean_move = ((totals.pairs.clamped_mean_move as f64
                * totals.pairs.clamped as f64
                + result.pairs.clamped_mean_move as f64 * result.pairs.clamped as f64)
                / clamped as f64) as f32;
        }
        totals.pairs.clamped = clamped;
        totals.pairs.clamped_largest_move = totals
            .pairs
            .clamped_largest_move
            .max(result.pairs.clamped_largest_move);
        progress.inc(1);
    }
    progress.finish_and_clear();
    Ok(totals)
}

/// Sums over the rendered frames.
#[derive(Default)]
struct Totals {
    times: StageTimes,
    /// How the frames' stage times were taken (`None` before the first frame).
    clock: Option<runtime::StageClock>,
    /// The host's clock per stage (its total: the frames' wall time).
    host: StageTimes,
    submits: runtime::SubmitCounts,
    pairs: PairStats,
    write_seconds: f64,
    /// Per frame with a reference: its errors, shading seconds and ray tracing seconds.
    errors: Vec<FrameErrors>,
}

/// One frame's errors against the reference under both lights, and its times.
struct FrameErrors {
    full: ErrorStats,
    projected: ErrorStats,
    shading: f64,
    traced: f64,
}

impl Totals {
    /// The stage table, the pair counts and the reference summary.
    fn print(&self, frames: usize, reference_rays: usize) {
        let Totals {
            times,
            clock,
            host,
            submits,
            pairs,
            write_seconds,
            errors,
        } = self;
        let count = frames as f64;
        let clock = clock.unwrap_or(runtime::StageClock::Host);
        if clock.per_stage() {
            println!(
                "\nstage            ms/frame   share   ({})",
                clock.describe()
            );
            for (stage, seconds) in times.iter() {
                println!(
                    "{:<15} {:9.3}  {:5.1}%",
                    stage.name(),
                    seconds / count * 1e3,
                    100.0 * seconds / times.total().max(1e-12)
                );
            }
        } else {
            println!(
                "\nstages recorded into one submission: the device's work is timed only as \
                 a whole (--sync-stages times each stage)"
            );
        }
        println!("{:<15} {:9.3}", "total", times.total() / count * 1e3);
        if clock == runtime::StageClock::DeviceTimestamps {
            println!(
                "{:<15} {:9.3}  (host: recording {:.3}, waiting for the image {:.3})",
                "frame wall",
                host.total() / count * 1e3,
                (host.total() - host[runtime::timing::Stage::Raster]) / count * 1e3,
                host[runtime::timing::Stage::Raster] / count * 1e3
            );
        }
        println!(
            "device submissions per frame: {:.1}, host waits: {:.1} (the image readback included)",
            submits.submissions as f64 / count,
            submits.waits as f64 / count
        );
        println!(
            "{:<15} {:9.3}  (not in total)",
            "write image",
            write_seconds / count * 1e3
        );
        let all = pairs.accumulated + pairs.culled;
        println!(
            "vertex-sphere pairs per frame: {:.0} accumulated, {:.0} culled ({:.1}% culled)",
            pairs.accumulated as f64 / count,
            pairs.culled as f64 / count,
            100.0 * pairs.culled as f64 / all.max(1) as f64
        );
        let all_fields = pairs.fields_multiplied + pairs.fields_culled;
        println!(
            "vertex-field pairs per frame: {:.0} multiplied, {:.0} culled ({:.1}% culled)",
            pairs.fields_multiplied as f64 / count,
            pairs.fields_culled as f64 / count,
            100.0 * pairs.fields_culled as f64 / all_fields.max(1) as f64
        );
        println!(
            "vertices clamped into [0, unshadowed] per frame: {:.1} (shading's safety net against ringing){}",
            pairs.clamped as f64 / count,
            if pairs.clamped == 0 {
                String::new()
            } else {
                format!(
                    "; moved by {:.1}% of their unshadowed radiance on average, {:.1}% at most",
                    100.0 * pairs.clamped_mean_move,
                    100.0 * pairs.clamped_largest_move
                )
            }
        );
        if !errors.is_empty() {
            let n = errors.len() as f64;
            let summary = |stats: &dyn Fn(&FrameErrors) -> ErrorStats| {
                let rmse = (errors.iter().map(|e| stats(e).rmse.powi(2)).sum::<f64>() / n).sqrt();
                let max = errors.iter().map(|e| stats(e).max).fold(0.0, f64::max);
                let mean_ref = errors.iter().map(|e| stats(e).mean_reference).sum::<f64>() / n;
                let noise = errors
                    .iter()
                    .map(|e| stats(e).mean_standard_error)
                    .sum::<f64>()
                    / n;
                let net = (errors
                    .iter()
                    .map(|e| stats(e).rmse_net.powi(2))
                    .sum::<f64>()
                    / n)
                    .sqrt();
                format!(
                    "rmse {rmse:.3e} ({:.2}% of mean radiance {mean_ref:.3e}; {net:.3e} net of \
                     the reference's noise), max {max:.3e}, reference s.e. {noise:.1e}",
                    100.0 * rmse / mean_ref.max(1e-300)
                )
            };
            let shading = errors.iter().map(|e| e.shading).sum::<f64>();
            let traced = errors.iter().map(|e| e.traced).sum::<f64>();
            println!(
                "reference ({reference_rays} rays), full light (what you see): {}",
                summary(&|e| e.full)
            );
            println!(
                "reference, SH-projected light (visibility alone): {}",
                summary(&|e| e.projected)
            );
            println!(
                "ray tracing {:.1} ms/frame (both lights) vs pipeline shading {:.2} ms/frame: {:.0}x",
                traced / n * 1e3,
                shading / n * 1e3,
                traced / shading.max(1e-12)
            );
        }
    }
}

fn write_image(image: &runtime::image::Image, path: &Path, scene: &Scene) -> Result<()> {
    let is_exr = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if is_exr {
        image.write_exr(path)?;
    } else {
        image.write_png(path, scene.exposure as f32)?;
    }
    Ok(())
}

/// The cheapest configuration (shading time of frame 0) whose RMSE against the ray-traced
/// reference is within `budget`, among PSF and the SHEXP exp methods at orders 2..=8 the
/// backend supports; prints every candidate and the reason for the pick.
fn choose_for_budget<B: Backend>(
    backend: &B,
    scene: &Scene,
    budget: f64,
    light: BudgetLight,
) -> Result<Scene> {
    let name = match light {
        BudgetLight::Full => "the full light",
        BudgetLight::Projected => "the SH-projected light",
    };
    // The full light does not depend on the order: one reference serves every candidate.
    let full_reference = (light == BudgetLight::Full)
        .then(|| reference_frame(scene, 0, 1024, 0xB0D6, Lights::ProjectedAndFull));
    println!(
        "error budget {budget:.3e} against {name}: measuring candidates on frame 0 (1024-ray reference)"
    );
    println!("method     order  shading ms  rmse");
    let mut best: Option<(f64, Scene, String)> = None;
    let mut closest: Option<(f64, String)> = None;
    for order in 2..=sh_core::MAX_ORDER {
        let mut at_order = scene.clone();
        at_order.order = order;
        let mut reference = None;
        for method in Method::ALL {
            let mut candidate = at_order.clone();
            candidate.use_method(method);
            let exp = runtime::Kernel::Exp {
                order: order as u32,
                method: candidate.method,
            };
            if !backend.supports(&exp) {
                continue;
            }
            let pipeline = FramePipeline::new(backend, &candidate)?;
            pipeline.render(backend, &candidate, 0)?;
            let timed = pipeline.render(backend, &candidate, 0)?;
            let radiance = pipeline.vertices(backend)?.radiance;
            let stats = match &full_reference {
                Some(full) => compare_full(&radiance, full).expect("the full light was traced"),
                None => compare(
                    &radiance,
                    reference.get_or_insert_with(|| {
                        reference_frame(&at_order, 0, 1024, 0xB0D6, Lights::Projected)
                    }),
                ),
            };
            let ms = timed.times.shading() * 1e3;
            println!("{method:<10} {order:>5}  {ms:>10.2}  {:.3e}", stats.rmse);
            let label = format!("{method} at order {order}");
            if closest.as_ref().is_none_or(|(e, _)| stats.rmse < *e) {
                closest = Some((stats.rmse, label.clone()));
            }
            if stats.rmse <= budget && best.as_ref().is_none_or(|(t, _, _)| ms < *t) {
                best = Some((ms, candidate, label));
            }
        }
    }
    match best {
        Some((ms, scene, label)) => {
            println!(
                "picked {label}: the cheapest candidate ({ms:.2} ms of shading) within the budget"
            );
            Ok(scene)
        }
        None => {
            let (error, label) = closest.expect("at least one candidate ran");
            Err(InputError(format!(
                "--error-budget {budget:.3e}: no method and order meets it here; the closest is {label} with RMSE {error:.3e} (the reference's own noise bounds what is reachable)"
            ))
            .into())
        }
    }
}

/// The light in one line: its source and its sun, if separated.
fn light_summary(light: &scene::Light) -> String {
    match light.sun {
        None => format!("{} (the whole image by SH)", light.source),
        Some(sun) => {
            let [x, y, z] = sun.direction;
            format!(
                "{}; sun separated (a directional light, the rest by SH) toward ({x:.2}, {y:.2}, \
                 {z:.2}), {:.0} deg up, irradiance [{:.3}, {:.3}, {:.3}] from {:.3} sr \
                 (mean spread {:.1} deg)",
                light.source,
                z.clamp(-1.0, 1.0).asin().to_degrees(),
                sun.irradiance[0],
                sun.irradiance[1],
                sun.irradiance[2],
                sun.solid_angle,
                sun.spread.to_degrees()
            )
        }
    }
}

/// The visibility window as `render` prints it: the function, its width and the factors
/// (and `auto:` where the scene left the choice to the sun's separation).
fn visibility_window_summary(scene: &scene::Scene) -> String {
    let auto = match scene.shading.visibility_window {
        scene::WindowChoice::Auto => "auto: ",
        scene::WindowChoice::Fixed(_) => "",
    };
    match scene.visibility_window() {
        None => format!("{auto}none"),
        Some(w) => {
            let factors: Vec<String> = scene
                .visibility_factors(scene.order)
                .iter()
                .map(|f| format!("{f:.3}"))
                .collect();
            format!(
                "{auto}{} of width order + {} (band factors {})",
                w.window.name(),
                w.margin,
                factors.join(" ")
            )
        }
    }
}
