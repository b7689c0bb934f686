//! The `--scene` argument shared by `render` and `export`, with the scene keys the command
//! line may override.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use scene::{Culling, Method, Overlap, Scene, VisibilityWindow, WindowArgument};

use crate::InputError;

#[derive(Args)]
pub struct SceneArgs {
    /// A TOML scene file (default: the embedded default scene).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// How SHEXP treats caps that overlap at a receiver (default: the scene's `[culling]
    /// overlap`): merge (drop caps inside another, merge near-coincident ones), contained
    /// (only drop), sum (every log added, Ren et al. 2006).
    #[arg(long, value_parser = ["merge", "contained", "sum"])]
    pub overlap: Option<String>,
    /// With `--overlap merge`: the growth of the larger cap's solid angle a merge may cause,
    /// in (0, 1] (default 0.1).
    #[arg(long, requires = "overlap")]
    pub merge_tolerance: Option<f64>,
    /// Level of detail (default: the scene's `[culling] lod_angle_deg`): a sphere cluster
    /// whose bound subtends a smaller half-angle, in degrees, stands for its proxy sphere;
    /// 0 turns it off.
    #[arg(long)]
    pub lod_angle: Option<f64>,
    /// Caps a receiver's overlap list holds, 1..=32 (default: the scene's `[culling]
    /// list_slots`, 32): fewer are cheaper where receivers see hundreds of spheres and ring
    /// more in crowded skies.
    #[arg(long)]
    pub list_slots: Option<usize>,
    /// The light's sun (default: the scene's `[light] sun`): separate (the image's brightest
    /// region shaded as a directional light, with the visibility toward it) or none (the whole
    /// image projected onto SH).
    #[arg(long, value_parser = ["none", "separate"])]
    pub sun: Option<String>,
    /// With `--sun separate`: the sun is the excess over this many times the image's mean
    /// luminance, in [1, 1e6] (default 4).
    #[arg(long, requires = "sun")]
    pub sun_threshold: Option<f64>,
    /// The ringing window on each vertex's visibility before it weights the light (default:
    /// the scene's `[shading] visibility_window`, auto): auto (hanning of margin 1 where the
    /// light's sun is separated, else none), none, hanning, lanczos or cosine. Fewer
    /// vertices clamped, blurrier compact shadows; the separated sun reads the visibility
    /// unwindowed.
    #[arg(long, value_parser = ["auto", "none", "hanning", "lanczos", "cosine"])]
    pub visibility_window: Option<String>,
    /// The visibility window's width in bands past the order, in [0.5, 16], for a named
    /// window (default: the scene's `[shading] visibility_window_margin`, 2).
    #[arg(long)]
    pub visibility_window_margin: Option<f64>,
    /// How a separated sun's visibility is found (default: the scene's `[shading]
    /// sun_shadows`, spheres): spheres (the fraction of its disc every blocker's fitted
    /// spheres leave uncovered: sharp shadows) or sh (the SH visibility toward it).
    #[arg(long, value_parser = scene::SunShadows::NAMED.map(|(name, _)| name))]
    pub sun_shadows: Option<String>,
}

pub fn load_scene(args: &SceneArgs) -> Result<Scene> {
    let mut scene = match &args.scene {
        None => scene::default_scene(),
        Some(path) => scene::load(path).map_err(|e| InputError(e.to_string()))?,
    };
    for note in &scene.notes {
        eprintln!("prt: note: {note}");
    }
    if let Some(mode) = &args.overlap {
        scene.culling.overlap = Overlap::parse(mode, args.merge_tolerance.unwrap_or(0.1))
            .map_err(|e| InputError(format!("--overlap {mode}: {e}")))?;
        if args.merge_tolerance.is_some() && mode != "merge" {
            return Err(InputError(format!(
                "--merge-tolerance applies to --overlap merge, not {mode}"
            ))
            .into());
        }
    }
    if let Some(degrees) = args.lod_angle {
        if !(0.0..90.0).contains(&degrees) {
            return Err(
                InputError(format!("--lod-angle {degrees}: not in [0, 90) degrees")).into(),
            );
        }
        scene.culling.lod_angle_deg = degrees;
    }
    if let Some(slots) = args.list_slots {
        Culling::check_list_slots(slots, scene.culling.overlap)
            .map_err(|e| InputError(format!("--list-slots {e}")))?;
        scene.culling.list_slots = slots;
    }
    if let Some(sun) = &args.sun {
        let threshold = args
            .sun_threshold
            .unwrap_or(scene::format::DEFAULT_SUN_THRESHOLD);
        if sun == "none" && args.sun_threshold.is_some() {
            return Err(InputError("--sun-threshold applies to --sun separate".into()).into());
        }
        scene::format::check_sun_threshold(threshold)
            .map_err(|e| InputError(format!("--sun-threshold {e}")))?;
        let separate = sun == "separate";
        if !scene.light.set_sun(separate.then_some(threshold)) && separate {
            return Err(InputError(format!(
                "--sun separate: {}: no texel is brighter than {threshold} times the mean \
                 luminance (no sun to separate)",
                scene.light.source
            ))
            .into());
        }
    }
    set_visibility_window(&mut scene, args)?;
    if let Some(name) = &args.sun_shadows {
        scene.shading.sun_shadows = scene::SunShadows::parse(name)
            .map_err(|reason| InputError(format!("--sun-shadows {reason}")))?;
    }
    Ok(scene)
}

/// `--visibility-window` and `--visibility-window-margin` over the scene's `[shading]`.
fn set_visibility_window(scene: &mut Scene, args: &SceneArgs) -> Result<()> {
    scene.shading.visibility_window = VisibilityWindow::choose(
        args.visibility_window.as_deref(),
        args.visibility_window_margin,
        scene.shading.visibility_window,
    )
    .map_err(|(argument, reason)| {
        let flag = match argument {
            WindowArgument::Window => "--visibility-window",
            WindowArgument::Margin => "--visibility-window-margin",
        };
        InputError(format!("{flag} {reason}"))
    })?;
    Ok(())
}

/// The `--method` and `--order` overrides of `render` and `report isa`.
#[derive(Args)]
pub struct ShadowArgs {
    /// Every blocker by this method (default: each object as the scene file says): psf
    /// keeps deforming blockers on SHEXP with the scene's exp method.
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// SH order (default: the scene's).
    #[arg(long, value_parser = crate::orders::shadow_order, help = crate::orders::shadow_help() + "; default: the scene's")]
    pub order: Option<usize>,
}

/// [`load_scene`] with the command line's `--order` and `--method` applied.
pub fn load_scene_with(
    args: &SceneArgs,
    order: Option<usize>,
    method: Option<Method>,
) -> Result<Scene> {
    let mut scene = load_scene(args)?;
    if let Some(order) = order {
        scene.order = order;
    }
    if let Some(method) = method {
        scene.use_method(method);
    }
    Ok(scene)
}

/// An input error unless `scene` has frame `frame` (`--frame`).
pub fn check_frame(scene: &Scene, frame: usize) -> Result<()> {
    if frame >= scene.frames {
        return Err(InputError(format!(
            "--frame {frame}: the scene has frames 0..{}",
            scene.frames
        ))
        .into());
    }
    Ok(())
}
