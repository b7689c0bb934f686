//! `prt view`: the scene live in a window (the `viewer` crate), on the wgpu backend or the
//! CPU backend; with `--frames N` a set run that prints its frame rate, and with
//! `--screenshot FILE` the last frame written as a PNG.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use scene::Method;
use viewer::{Options, SourceKind, ViewerError};

use crate::scene_input::{check_frame, load_scene_with, SceneArgs};
use crate::InputError;

#[derive(Args)]
pub struct ViewArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Backend computing the frames: wgpu (on the window's device, the frame stays there)
    /// or cpu (its image shown in the window).
    #[arg(long, default_value = "wgpu", value_parser = ["wgpu", "cpu"])]
    pub backend: String,
    /// Every blocker by this method at the start (default: each object as the scene says).
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// SH order at the start (default: the scene's).
    #[arg(long, value_parser = crate::orders::shadow_order, help = crate::orders::shadow_help() + "; default: the scene's")]
    pub order: Option<usize>,
    /// The frame shown first.
    #[arg(long, default_value_t = 0)]
    pub frame: usize,
    /// Play the animation from the start (Space plays and pauses).
    #[arg(long)]
    pub play: bool,
    /// Close after N drawn frames and print the frame rate (with --play, one scene frame per
    /// drawn frame).
    #[arg(long)]
    pub frames: Option<usize>,
    /// Write the last drawn frame (what the window shows) to this PNG; needs --frames.
    #[arg(long, requires = "frames")]
    pub screenshot: Option<PathBuf>,
    /// Start without the text overlay (H toggles it).
    #[arg(long)]
    pub no_overlay: bool,
    /// Do not wait for vertical sync (measures the frame rate the pipeline reaches).
    #[arg(long)]
    pub no_vsync: bool,
    /// Rays per vertex of the reference the R key traces.
    #[arg(long, default_value_t = 256)]
    pub reference_rays: usize,
    /// Keys the run presses itself, one before each drawn frame after the first, named as
    /// the F1 help names them (e.g. "M ] E R": next method, order +1, next exp, reference).
    #[arg(long)]
    pub keys: Option<String>,
}

pub fn run(args: ViewArgs) -> Result<()> {
    let scene = load_scene_with(&args.scene, args.order, args.method)?;
    check_frame(&scene, args.frame)?;
    if args.frames == Some(0) {
        return Err(InputError("--frames must be at least 1".into()).into());
    }
    if args.reference_rays == 0 || args.reference_rays > 1 << 20 {
        return Err(InputError("--reference-rays must be in 1..=1048576".into()).into());
    }
    if let Some(path) = &args.screenshot {
        if path.extension().and_then(|e| e.to_str()) != Some("png") {
            return Err(InputError(format!(
                "--screenshot {}: a screenshot is a .png file",
                path.display()
            ))
            .into());
        }
    }
    let keys = args
        .keys
        .as_deref()
        .unwrap_or("")
        .split_whitespace()
        .map(|k| {
            viewer::controls::action_named(k).ok_or_else(|| {
                InputError(format!(
                    "--keys: '{k}' is no key of the viewer's (F1 in the window lists them)"
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let source = match args.backend.as_str() {
        "cpu" => SourceKind::Cpu,
        _ => SourceKind::Wgpu,
    };
    let options = Options {
        source,
        frame: args.frame,
        play: args.play,
        frames: args.frames,
        screenshot: args.screenshot.clone(),
        overlay: !args.no_overlay,
        vsync: !args.no_vsync,
        reference_rays: args.reference_rays,
        keys,
    };
    let summary = viewer::run(scene, options).map_err(|e| match e {
        // Keep the runtime's error in the chain: a scene it cannot run is bad input.
        ViewerError::Runtime(e) => anyhow::Error::from(e),
        other => anyhow::Error::from(other),
    })?;
    let (w, h) = summary.size;
    println!("adapter: {}", summary.adapter);
    println!(
        "{} frames of {w}x{h} in {:.3} s: {:.1} ms per frame",
        summary.frames,
        summary.seconds,
        1e3 * summary.seconds / summary.frames.max(1) as f64
    );
    if summary.frames > 1 {
        let steady = summary.frames - 1;
        println!(
            "after the first frame: {:.1} ms per frame, {:.1} frames per second",
            1e3 * summary.steady_seconds / steady as f64,
            steady as f64 / summary.steady_seconds.max(1e-9)
        );
    }
    let mean = summary.stages.scaled(1.0 / summary.frames.max(1) as f64);
    let stages: Vec<String> = mean
        .iter()
        .filter(|(_, t)| *t > 0.0)
        .map(|(s, t)| format!("{} {:.2}", s.name(), t * 1e3))
        .collect();
    println!("host ms per frame by stage: {}", stages.join(", "));
    println!("{}", summary.settings);
    if let Some(p) = summary.pairs {
        println!(
            "last frame: {} pairs accumulated, {} culled; {} field pairs multiplied, {} culled; \
             {} vertices clamped",
            p.accumulated, p.culled, p.fields_multiplied, p.fields_culled, p.clamped
        );
    }
    if let Some(e) = &summary.reference {
        println!(
            "frame {} against the reference ({} rays per vertex, {:.2} s): RMSE {:.4e} under the \
             full light, {:.4e} under the projected light",
            e.frame, e.rays, e.seconds, e.full.rmse, e.projected.rmse
        );
    }
    if let Some(path) = &summary.screenshot {
        println!("screenshot: {}", path.display());
    }
    Ok(())
}
