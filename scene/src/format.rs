//! The TOML scene format.
//!
//! ```toml
//! order = 4            # SH order n (2..=8): n*n coefficients per vector      (default 4)
//! method = "hyb"       # exp method: ol | hyb | ps | accurate                 (default hyb)
//! frames = 72          # animation frames 0..frames-1                          (default 60)
//! fps = 24             # frames per second                                     (default 24)
//! exposure = 1.0       # tone-mapping exposure                                 (default 1)
//!
//! [camera]             # required
//! eye = [3.2, -4.2, 2.6]
//! target = [0.0, 0.0, 0.8]
//! up = [0.0, 0.0, 1.0]  # (default +z)
//! fov_deg = 40          # vertical field of view, degrees, in (0, 180)
//! width = 640           # pixels, 1..=8192
//! height = 360
//! near = 0.05           # clip planes (defaults 0.05 and 100)
//! far = 100.0
//! samples = 4           # anti-aliasing: 4 (4x MSAA, standard sample positions) or 1
//!                       # (default 4)
//!
//! [light]              # required: exactly one of `sky` and `file`
//! sky = "default"      # the built-in sky (scene::builtin::sky), or "high-sun" (the first
//!                      # default, a weaker sun 53 degrees up: scene::builtin::high_sun_sky)
//! # file = "env.hdr"   # a lat-long .hdr, .exr or .pfm (z up, row 0 at the zenith)
//! intensity = 1.0      # radiance scale (default 1)
//! rotate_deg = 0.0     # turn the light about z (default 0)
//! window = "none"      # ringing window on the light's SH: none | hanning | lanczos | cosine
//!                      # (default none), applied once at load to every order
//! window_width = 5.0   # its width h in bands (bands >= h zeroed; default: the order in use)
//! sun = "none"         # "separate": the image's brightest region becomes a directional
//!                      # light shaded with the visibility in its direction (no SH ringing
//!                      # from it), the rest is projected (default none)
//! sun_threshold = 4.0  # the sun is the excess over this many times the mean luminance
//!
//! [culling]            # optional
//! min_angle_deg = 1.0  # skip spheres subtending a smaller half-angle
//! self_margin = 0.1    # skip an own sphere within (1 + margin) r of the receiver point
//! cluster_size = 8     # spheres per cluster of the sphere-tree cut
//! lod_angle_deg = 20.0 # a cluster whose bound subtends a smaller half-angle stands for
//!                      # its proxy sphere (level of detail; default 20, 0 = off)
//! horizon = true       # skip spheres wholly below the receiver's tangent plane
//! overlap = "merge"    # caps overlapping at a receiver: merge (drop caps inside another,
//!                      # merge near-coincident ones) | contained (only drop) | sum (add
//!                      # every log, Ren et al. 2006) (default merge; see sh_exp::overlap)
//! merge_tolerance = 0.1  # merge: growth of the larger cap's solid angle allowed, (0, 1]
//! list_slots = 32      # contained / merge: caps a receiver's list holds, 1..=32 (default
//!                      # 32); fewer are cheaper where receivers see hundreds of spheres
//!                      # and ring more in crowded skies (see sh_exp::overlap::MERGE_SLOTS)
//!
//! [shading]            # optional
//! visibility_window = "auto"  # ringing window on each vertex's visibility before it
//!                      # weights the light: auto | none | hanning | lanczos | cosine
//!                      # (default auto: hanning of margin 1 where the light's sun is
//!                      # separated, else none; the separated sun reads the visibility
//!                      # unwindowed; see scene::AUTO_VISIBILITY_WINDOW)
//! visibility_window_margin = 2.0  # bands past the order: width h = order + margin,
//!                      # in [0.5, 16] (default 2)
//! sun_shadows = "spheres"  # a separated sun's visibility: spheres (the fraction of its
//!                      # disc every blocker's fitted spheres leave uncovered) | sh (the
//!                      # SH visibility toward it) (default spheres; see scene::SunShadows)
//!
//! [[object]]           # one or more
//! name = "walker"      # unique
//! mesh = "humanoid"    # plane | sphere | cuboid | capsule | torus | humanoid | path/to.obj
//!                      # | path/to.gltf | path/to.glb (glTF 2.0: meshes, skins, clips and
//!                      # base colours; y-up turned z-up, see gltf-import)
//! mesh_scale = 0.4     # file meshes: uniform scale at load (default 1)
//! mesh_turn_deg = 180  # file meshes: turn about z at load (a glTF character's front,
//!                      # -y after import, faces +y at 180) (default 0)
//! size = [6.0, 6.0]    # plane: [x, y]; cuboid: [x, y, z] (full extents)
//! cells = 64           # plane: cells per side (default 32)
//! radius = 0.5         # sphere, capsule; torus: tube radius
//! length = 1.0         # capsule: cylinder length
//! major_radius = 1.0   # torus
//! albedo = [0.8, 0.8, 0.8]  # diffuse albedo in [0, 1] (default 0.8)
//! receiver = true      # shaded with shadows (default true; false for lights)
//! emit = [4.0, 3.5, 3.0]  # a local light of this radiance: its mesh is the light's shape,
//!                      # its source radiance field is baked like an occlusion field
//!                      # (field_* keys); it moves by its keys and blocks nothing
//! blocker = "spheres"  # none | spheres (SHEXP) | field (PSF; rigid objects) (default none);
//!                      # every blocker gets a sphere set, rigid ones a field too, so
//!                      # `prt render --method` can switch all of them
//! field_face = 16      # field: texels per cube-face edge per shell (default 16)
//! field_rays = 512     # field: rays per sample (default 512)
//! field_shells = 16    # field: shells from 0.2 R to 8 R (default 16)
//! spheres = 32         # sphere count of the fitted set (default 16); fits are cached in
//!                      # the field cache folder, keyed by everything the fit reads
//! spheres_file = "robot.spheres.json"  # or a `prt fit` file of this object's mesh file
//!                      # (its fnv1a64 checked; its bindings used, else the mesh's weights)
//! fit = "medial"       # medial | variational | coverage (default medial); "exact": a built-in
//!                      # sphere blocks as its own sphere (with spheres = 1)
//! fit_resolution = 48  # sample grid of the fit (default 48)
//! self_shadow = true   # its own spheres shadow it (needs blocker = "spheres")
//! transfer_file = "bunny.prtbake"  # a rigid self-shadowing field blocker: its `prt bake
//!                      # transfer` file instead of the set-up bake (same order, shadowed)
//! field_file = "bunny.oof"  # a field blocker's `prt bake oof` file (a light's `prt bake
//!                      # srf`) instead of the set-up bake; both are checked at set-up for
//!                      # kind, order and source (the FNV-1a 64 of this object's mesh file)
//! rig = "humanoid"     # the built-in skeleton; weights are computed from bone distance
//! clip = "walk"        # walk | rest, or give `[[object.pose]]` keys instead; for a glTF:
//!                      # a clip of the file by name or index (default: its rest pose)
//! clip_loop = true     # glTF clips: loop (default) or hold the last pose
//! clip_speed = 1.0     # glTF clips: clip seconds per scene second
//! clip_offset = 0.0    # glTF clips: clip seconds at scene time 0 (default 0)
//! clip_period = 1.0    # seconds per cycle (default 1)
//! circle = { radius = 0.7, keys = 36, height = 0.0 }  # go round once over the animation
//!                      # (facing the way it goes), counter-clockwise about `center = [x, y]`
//!                      # (default the origin) from `phase_deg` (from +x, default 0), or:
//! # [[object.key]]     # keyframes of the object's placement
//! # time = 0.0
//! # translate = [0, 0, 0]
//! # rotate = [0, 0, 1, 90]   # axis x, y, z and angle in degrees
//! # scale = 1.0
//! # [[object.pose]]    # keyframes of one bone of the rig (rotation about its head)
//! # time = 0.0
//! # bone = "thigh.l"
//! # rotate = [1, 0, 0, 30]
//! # translate = [0, 0, 0]
//! ```
//!
//! Relative mesh, sphere-file and light paths are relative to the scene file's folder. Errors name the
//! file and the key (or the line, for TOML syntax errors).

use std::path::Path;
use std::sync::Arc;

use glam::{DMat4, DQuat, DVec3};
use serde::Deserialize;
use sh_core::env::LatLongImage;
use sh_core::window::Window;
use sphere_fit::{FitParams, Mesh, Method};

use crate::animation::{BoneKey, Clip, Track, TransformKey};
use crate::builtin::{self, degrees_to_quat};
use crate::sphere_file::{self, SphereFile};
use crate::{
    circle_walk, Albedo, Animator, BakedFiles, BlockerKind, Camera, Culling, GltfRig, Light,
    LightWindow, Object, Overlap, Rig, Scene, SceneError, Shading, SphereBlocker, SunShadows,
    VisibilityWindow, WindowArgument, WindowChoice,
};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneToml {
    order: Option<usize>,
    method: Option<String>,
    frames: Option<usize>,
    fps: Option<f64>,
    exposure: Option<f64>,
    camera: CameraToml,
    light: LightToml,
    culling: Option<CullingToml>,
    shading: Option<ShadingToml>,
    #[serde(default)]
    object: Vec<ObjectToml>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ShadingToml {
    visibility_window: Option<String>,
    visibility_window_margin: Option<f64>,
    sun_shadows: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraToml {
    eye: [f64; 3],
    target: [f64; 3],
    up: Option<[f64; 3]>,
    fov_deg: f64,
    width: usize,
    height: usize,
    near: Option<f64>,
    far: Option<f64>,
    samples: Option<u32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LightToml {
    sky: Option<String>,
    file: Option<String>,
    intensity: Option<f64>,
    rotate_deg: Option<f64>,
    window: Option<String>,
    window_width: Option<f64>,
    sun: Option<String>,
    sun_threshold: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CullingToml {
    min_angle_deg: Option<f64>,
    self_margin: Option<f64>,
    cluster_size: Option<usize>,
    lod_angle_deg: Option<f64>,
    horizon: Option<bool>,
    overlap: Option<String>,
    merge_tolerance: Option<f64>,
    list_slots: Option<usize>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CircleToml {
    radius: f64,
    keys: Option<usize>,
    height: Option<f64>,
    center: Option<[f64; 2]>,
    phase_deg: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct KeyToml {
    time: f64,
    translate: Option<[f64; 3]>,
    rotate: Option<[f64; 4]>,
    scale: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseToml {
    time: f64,
    bone: String,
    rotate: Option<[f64; 4]>,
    translate: Option<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectToml {
    name: String,
    mesh: String,
    size: Option<Vec<f64>>,
    cells: Option<usize>,
    radius: Option<f64>,
    length: Option<f64>,
    major_radius: Option<f64>,
    albedo: Option<[f64; 3]>,
    emit: Option<[f64; 3]>,
    receiver: Option<bool>,
    blocker: Option<String>,
    spheres: Option<usize>,
    spheres_file: Option<String>,
    transfer_file: Option<String>,
    field_file: Option<String>,
    fit: Option<String>,
    fit_resolution: Option<usize>,
    self_shadow: Option<bool>,
    field_face: Option<usize>,
    field_rays: Option<usize>,
    field_shells: Option<usize>,
    rig: Option<String>,
    clip: Option<String>,
    clip_period: Option<f64>,
    clip_loop: Option<bool>,
    clip_speed: Option<f64>,
    clip_offset: Option<f64>,
    mesh_scale: Option<f64>,
    mesh_turn_deg: Option<f64>,
    circle: Option<CircleToml>,
    #[serde(default)]
    key: Vec<KeyToml>,
    #[serde(default)]
    pose: Vec<PoseToml>,
}

/// Reads and checks a scene file.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError {
        file: path.display().to_string(),
        key: "(file)".into(),
        reason: e.to_string(),
    })?;
    let folder = path.parent().unwrap_or(Path::new("."));
    parse(&text, &path.display().to_string(), folder)
}

/// Parses and checks scene text; `file` names it in errors, `folder` resolves relative paths.
pub fn parse(text: &str, file: &str, folder: &Path) -> Result<Scene, SceneError> {
    let fail = |key: &str, reason: String| SceneError {
        file: file.into(),
        key: key.into(),
        reason,
    };
    let raw: SceneToml = toml::from_str(text).map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].lines().count().max(1));
        let key = line.map_or("(syntax)".to_string(), |l| format!("line {l}"));
        fail(&key, e.message().to_string())
    })?;
    let order = raw.order.unwrap_or(4);
    if !(2..=sh_core::MAX_ORDER).contains(&order) {
        return Err(fail(
            "order",
            format!("{order} is not in 2..={}", sh_core::MAX_ORDER),
        ));
    }
    let method = raw
        .method
        .as_deref()
        .unwrap_or("hyb")
        .parse()
        .map_err(|e: String| fail("method", e))?;
    let frames = raw.frames.unwrap_or(60);
    if !(1..=100_000).contains(&frames) {
        return Err(fail("frames", format!("{frames} is not in 1..=100000")));
    }
    let fps = positive(raw.fps.unwrap_or(24.0), "fps", file)?;
    let exposure = positive(raw.exposure.unwrap_or(1.0), "exposure", file)?;
    let camera = camera(&raw.camera, file)?;
    let light = light(&raw.light, file, folder)?;
    let shading = shading(raw.shading.as_ref(), file)?;
    let culling = match &raw.culling {
        None => Culling::default(),
        Some(c) => {
            let d = Culling::default();
            let min_angle_deg = c.min_angle_deg.unwrap_or(d.min_angle_deg);
            if !(0.0..90.0).contains(&min_angle_deg) {
                return Err(fail(
                    "culling.min_angle_deg",
                    format!("{min_angle_deg} is not in [0, 90)"),
                ));
            }
            let self_margin = c.self_margin.unwrap_or(d.self_margin);
            if !(0.0..=10.0).contains(&self_margin) {
                return Err(fail(
                    "culling.self_margin",
                    format!("{self_margin} is not in [0, 10]"),
                ));
            }
            let cluster_size = c.cluster_size.unwrap_or(d.cluster_size);
            if !(1..=256).contains(&cluster_size) {
                return Err(fail(
                    "culling.cluster_size",
                    format!("{cluster_size} is not in 1..=256"),
                ));
            }
            let lod_angle_deg = c.lod_angle_deg.unwrap_or(d.lod_angle_deg);
            if !(0.0..90.0).contains(&lod_angle_deg) {
                return Err(fail(
                    "culling.lod_angle_deg",
                    format!("{lod_angle_deg} is not in [0, 90)"),
                ));
            }
            let default_tolerance = match d.overlap {
                Overlap::Merge { tolerance } => tolerance,
                _ => 0.1,
            };
            let overlap = Overlap::parse(
                c.overlap.as_deref().unwrap_or(d.overlap.name()),
                c.merge_tolerance.unwrap_or(default_tolerance),
            )
            .map_err(|e| fail("culling.overlap", e))?;
            if c.merge_tolerance.is_some() && !matches!(overlap, Overlap::Merge { .. }) {
                return Err(fail(
                    "culling.merge_tolerance",
                    format!(
                        "only applies to overlap = \"merge\", not \"{}\"",
                        overlap.name()
                    ),
                ));
            }
            if let Some(slots) = c.list_slots {
                Culling::check_list_slots(slots, overlap)
                    .map_err(|e| fail("culling.list_slots", e))?;
            }
            let list_slots = c.list_slots.unwrap_or(d.list_slots);
            Culling {
                min_angle_deg,
                self_margin,
                cluster_size,
                lod_angle_deg,
                horizon: c.horizon.unwrap_or(d.horizon),
                overlap,
                list_slots,
            }
        }
    };
    if raw.object.is_empty() {
        return Err(fail(
            "object",
            "a scene needs at least one [[object]]".into(),
        ));
    }
    let duration = frames as f64 / fps;
    let mut objects: Vec<Object> = Vec::new();
    let mut notes = Vec::new();
    for (k, o) in raw.object.iter().enumerate() {
        let object = object(o, k, file, folder, duration, &mut notes)?;
        if objects.iter().any(|p| p.name == object.name) {
            return Err(fail(
                &format!("object[{k}].name"),
                format!("'{}' is used twice", object.name),
            ));
        }
        objects.push(object);
    }
    Ok(Scene {
        source: file.into(),
        order,
        method,
        frames,
        fps,
        exposure,
        camera,
        light,
        culling,
        shading,
        objects,
        notes,
    })
}

/// `[shading]`: the visibility window (a window name, `none` or `auto`, and its margin).
fn shading(raw: Option<&ShadingToml>, file: &str) -> Result<Shading, SceneError> {
    let Some(raw) = raw else {
        return Ok(Shading::default());
    };
    let visibility_window = VisibilityWindow::choose(
        raw.visibility_window.as_deref(),
        raw.visibility_window_margin,
        WindowChoice::Auto,
    )
    .map_err(|(argument, reason)| SceneError {
        file: file.into(),
        key: match argument {
            WindowArgument::Window => "shading.visibility_window",
            WindowArgument::Margin => "shading.visibility_window_margin",
        }
        .into(),
        reason,
    })?;
    let sun_shadows = match raw.sun_shadows.as_deref() {
        None => SunShadows::default(),
        Some(name) => SunShadows::parse(name).map_err(|reason| SceneError {
            file: file.into(),
            key: "shading.sun_shadows".into(),
            reason,
        })?,
    };
    Ok(Shading {
        visibility_window,
        sun_shadows,
    })
}

/// The visibility window's margin when a scene names a window and no margin.
pub const DEFAULT_VISIBILITY_WINDOW_MARGIN: f64 = 2.0;

fn positive(v: f64, key: &str, file: &str) -> Result<f64, SceneError> {
    if v.is_finite() && v > 0.0 && v < 1e12 {
        Ok(v)
    } else {
        Err(SceneError {
            file: file.into(),
            key: key.into(),
            reason: format!("{v} must be a positive finite number"),
        })
    }
}

fn finite3(v: [f64; 3], key: &str, file: &str) -> Result<DVec3, SceneError> {
    if v.iter().all(|x| x.is_finite() && x.abs() < 1e12) {
        Ok(DVec3::from(v))
    } else {
        Err(SceneError {
            file: file.into(),
            key: key.into(),
            reason: format!("{v:?} must be finite"),
        })
    }
}

fn camera(c: &CameraToml, file: &str) -> Result<Camera, SceneError> {
    let fail = |key: &str, reason: String| SceneError {
        file: file.into(),
        key: format!("camera.{key}"),
        reason,
    };
    let eye = finite3(c.eye, "camera.eye", file)?;
    let target = finite3(c.target, "camera.target", file)?;
    let up = finite3(c.up.unwrap_or([0.0, 0.0, 1.0]), "camera.up", file)?;
    let view = target - eye;
    if view.length() < 1e-9 {
        return Err(fail("target", "coincides with the eye".into()));
    }
    if up.cross(view).length() < 1e-9 * view.length() * up.length().max(1e-300) {
        return Err(fail(
            "up",
            "is zero or parallel to the view direction".into(),
        ));
    }
    if !(c.fov_deg > 0.0 && c.fov_deg < 180.0) {
        return Err(fail("fov_deg", format!("{} is not in (0, 180)", c.fov_deg)));
    }
    for (key, v) in [("width", c.width), ("height", c.height)] {
        if !(1..=8192).contains(&v) {
            return Err(fail(key, format!("{v} is not in 1..=8192")));
        }
    }
    let near = c.near.unwrap_or(0.05);
    let far = c.far.unwrap_or(100.0);
    if !(near.is_finite() && far.is_finite() && near > 0.0 && far > near) {
        return Err(fail(
            "near",
            format!("near {near} and far {far} need 0 < near < far"),
        ));
    }
    let samples = c.samples.unwrap_or(4);
    if !matches!(samples, 1 | 4) {
        return Err(fail(
            "samples",
            format!("{samples} samples per pixel: 1 or 4 (4x MSAA)"),
        ));
    }
    Ok(Camera {
        eye,
        target,
        up,
        fov_deg: c.fov_deg,
        width: c.width,
        height: c.height,
        near,
        far,
        samples,
    })
}

/// `[light] sun_threshold`'s default: the sun is what exceeds this many times the image's
/// mean luminance.
pub const DEFAULT_SUN_THRESHOLD: f64 = 4.0;

/// Whether `threshold` is a valid `sun_threshold`, in `[1, 1e6]` times the mean luminance.
pub fn check_sun_threshold(threshold: f64) -> Result<(), String> {
    if threshold.is_finite() && (1.0..=1e6).contains(&threshold) {
        Ok(())
    } else {
        Err(format!(
            "{threshold} is not in [1, 1e6] times the mean luminance"
        ))
    }
}

fn light(l: &LightToml, file: &str, folder: &Path) -> Result<Light, SceneError> {
    let fail = |key: &str, reason: String| SceneError {
        file: file.into(),
        key: format!("light.{key}"),
        reason,
    };
    let intensity = l.intensity.unwrap_or(1.0);
    if !(intensity.is_finite() && (0.0..1e9).contains(&intensity)) {
        return Err(fail("intensity", format!("{intensity} is not in [0, 1e9)")));
    }
    let rotate = l.rotate_deg.unwrap_or(0.0);
    if !rotate.is_finite() {
        return Err(fail("rotate_deg", format!("{rotate} is not finite")));
    }
    let window = match l.window.as_deref() {
        None | Some("none") => None,
        Some(name) => Some(LightWindow {
            window: match name {
                "hanning" => Window::Hanning,
                "lanczos" => Window::Lanczos,
                "cosine" => Window::Cosine,
                other => {
                    return Err(fail(
                        "window",
                        format!("unknown window '{other}' (none, hanning, lanczos, cosine)"),
                    ))
                }
            },
            width: l.window_width,
        }),
    };
    if let Some(width) = l.window_width {
        if window.is_none() {
            return Err(fail(
                "window_width",
                "needs a window (hanning, lanczos or cosine)".into(),
            ));
        }
        if !(width.is_finite() && (0.5..=64.0).contains(&width)) {
            return Err(fail(
                "window_width",
                format!("{width} is not in [0.5, 64] bands"),
            ));
        }
    }
    let separate = match l.sun.as_deref() {
        None | Some("none") => false,
        Some("separate") => true,
        Some(other) => {
            return Err(fail(
                "sun",
                format!("unknown sun '{other}' (none, separate)"),
            ))
        }
    };
    let threshold = l.sun_threshold.unwrap_or(DEFAULT_SUN_THRESHOLD);
    if l.sun_threshold.is_some() && !separate {
        return Err(fail("sun_threshold", "needs sun = \"separate\"".into()));
    }
    check_sun_threshold(threshold).map_err(|reason| fail("sun_threshold", reason))?;
    let mut light = unwindowed_light(l, &fail, folder, intensity, rotate)?;
    light.set_window(window);
    if separate && !light.set_sun(Some(threshold)) {
        return Err(fail(
            "sun",
            format!(
                "{}: no texel is brighter than sun_threshold = {threshold} times the mean \
                 luminance (no sun to separate: lower it, or use sun = \"none\")",
                light.source
            ),
        ));
    }
    Ok(light)
}

fn unwindowed_light(
    l: &LightToml,
    fail: &dyn Fn(&str, String) -> SceneError,
    folder: &Path,
    intensity: f64,
    rotate: f64,
) -> Result<Light, SceneError> {
    match (&l.sky, &l.file) {
        (Some(sky), None) if sky == "default" => Ok(Light::from_image(
            "builtin sky".into(),
            &builtin::sky_image(),
            intensity,
            rotate,
        )),
        (Some(sky), None) if sky == "high-sun" => Ok(Light::from_image(
            "builtin high-sun sky".into(),
            &builtin::high_sun_sky_image(),
            intensity,
            rotate,
        )),
        (Some(sky), None) => Err(fail(
            "sky",
            format!("unknown sky '{sky}' (default, high-sun)"),
        )),
        (None, Some(path)) => {
            let path = folder.join(path);
            let image = LatLongImage::load(&path).map_err(|e| fail("file", e.to_string()))?;
            if image.width < 4 || image.height < 2 {
                return Err(fail(
                    "file",
                    format!(
                        "{}: {}x{} is too small",
                        path.display(),
                        image.width,
                        image.height
                    ),
                ));
            }
            Ok(Light::from_image(
                path.display().to_string(),
                &image,
                intensity,
                rotate,
            ))
        }
        _ => Err(fail("sky", "give exactly one of `sky` and `file`".into())),
    }
}

/// Where an object's keys are checked: the file and `object[k] 'name'`, for errors.
struct At<'a> {
    file: &'a str,
    prefix: String,
}

impl At<'_> {
    /// The error of key `key` of this object.
    fn fail(&self, key: &str, reason: String) -> SceneError {
        SceneError {
            file: self.file.into(),
            key: format!("{}.{key}", self.prefix),
            reason,
        }
    }

    /// `v` (or `default`) when positive and finite, else the error of `key`.
    fn positive_or(&self, v: Option<f64>, default: f64, key: &str) -> Result<f64, SceneError> {
        let v = v.unwrap_or(default);
        if v.is_finite() && v > 0.0 && v < 1e9 {
            Ok(v)
        } else {
            Err(self.fail(key, format!("{v} must be positive and finite")))
        }
    }
}

fn object(
    o: &ObjectToml,
    k: usize,
    file: &str,
    folder: &Path,
    duration: f64,
    notes: &mut Vec<String>,
) -> Result<Object, SceneError> {
    let at = At {
        file,
        prefix: format!("object[{k}] '{}'", o.name),
    };
    let (mesh, asset) = object_mesh(o, &at, folder)?;
    let rest_transform = rest_transform(o, &at)?;
    let mesh = Mesh {
        positions: mesh
            .positions
            .iter()
            .map(|p| rest_transform.transform_point3(*p))
            .collect(),
        triangles: mesh.triangles,
    };
    if let Some(asset) = &asset {
        notes.extend(asset.notes.iter().map(|n| format!("{}: {n}", at.prefix)));
    }
    let albedo = match (o.albedo, &asset) {
        (Some(albedo), _) => {
            if albedo.iter().any(|a| !(0.0..=1.0).contains(a)) {
                return Err(at.fail("albedo", format!("{albedo:?} is not in [0, 1]")));
            }
            Albedo::Uniform(albedo)
        }
        (None, Some(asset)) => Albedo::PerVertex(asset.albedo.clone()),
        (None, None) => Albedo::Uniform([0.8; 3]),
    };
    let track = track(o, &|key, reason| at.fail(key, reason), duration)?;
    let rig = object_rig(o, &at, &mesh, asset.as_ref(), rest_transform, duration)?;
    let self_shadow = o.self_shadow.unwrap_or(false);
    let kind = blocker_kind(o, &at, rig.is_some())?;
    let emission = object_emission(o, &at, rig.is_some(), kind)?;
    let has_field = (kind != BlockerKind::None || emission.is_some()) && rig.is_none();
    let field = field_params(o, &at, has_field)?;
    // The mesh file's fingerprint, read once for every file checked against it.
    let mesh_fnv1a64 = mesh_file_fingerprint(o, &at, folder)?;
    let spheres_source = o
        .spheres_file
        .as_ref()
        .zip(mesh_fnv1a64)
        .map(|(file, hash)| (folder.join(file), hash));
    let blocker = sphere_blocker(
        o,
        &at,
        &mesh,
        rig.as_ref(),
        rest_transform,
        kind,
        spheres_source,
    )?;
    if self_shadow && blocker.is_none() {
        return Err(at.fail(
            "self_shadow",
            "needs blocker = \"spheres\" or \"field\" (its own spheres cast the shadow)".into(),
        ));
    }
    let baked = baked_files(o, &at, folder, kind, field.is_some(), mesh_fnv1a64)?;
    let normals = match &asset {
        // The file's normals (flat-shaded parts keep their creases), turned like the mesh.
        Some(asset) => {
            let turn = glam::DMat3::from_mat4(rest_transform).inverse().transpose();
            asset
                .normals
                .iter()
                .map(|n| (turn * *n).try_normalize().unwrap_or(DVec3::Z))
                .collect()
        }
        None => mesh.vertex_normals(),
    };
    Ok(Object {
        name: o.name.clone(),
        mesh,
        normals,
        albedo,
        receiver: o.receiver.unwrap_or(emission.is_none()),
        emission,
        self_shadow,
        kind,
        blocker,
        field,
        track,
        rig,
        baked,
    })
}

/// The FNV-1a 64 of the object's mesh file when `spheres_file`, `transfer_file` or
/// `field_file` is checked against it (`None` when none is given); those need a mesh file.
fn mesh_file_fingerprint(
    o: &ObjectToml,
    at: &At<'_>,
    folder: &Path,
) -> Result<Option<u64>, SceneError> {
    let key = [
        ("spheres_file", &o.spheres_file),
        ("transfer_file", &o.transfer_file),
        ("field_file", &o.field_file),
    ]
    .into_iter()
    .find_map(|(key, file)| file.as_ref().map(|_| key));
    let Some(key) = key else {
        return Ok(None);
    };
    if !(o.mesh.ends_with(".obj") || is_gltf(&o.mesh)) {
        return Err(at.fail(
            key,
            "needs a mesh file (.obj, .gltf, .glb): what it holds is checked against it".into(),
        ));
    }
    let path = folder.join(&o.mesh);
    let bytes =
        std::fs::read(&path).map_err(|e| at.fail("mesh", format!("{}: {e}", path.display())))?;
    Ok(Some(field_bake::format::fnv1a64(&bytes)))
}

/// The object's `transfer_file` and `field_file`, where they apply.
fn baked_files(
    o: &ObjectToml,
    at: &At<'_>,
    folder: &Path,
    kind: BlockerKind,
    has_field: bool,
    mesh_fnv1a64: Option<u64>,
) -> Result<BakedFiles, SceneError> {
    if o.transfer_file.is_none() && o.field_file.is_none() {
        return Ok(BakedFiles::default());
    }
    let key = if o.transfer_file.is_some() {
        "transfer_file"
    } else {
        "field_file"
    };
    if o.mesh_scale.is_some() || o.mesh_turn_deg.is_some() {
        return Err(at.fail(
            key,
            "a bake is of the mesh as its file has it: not with mesh_scale or mesh_turn_deg".into(),
        ));
    }
    if o.transfer_file.is_some() && !(kind == BlockerKind::Field && o.self_shadow == Some(true)) {
        return Err(at.fail(
            "transfer_file",
            "only a rigid self-shadowing receiver (blocker = \"field\", self_shadow = true) \
             is shaded by baked transfer"
                .into(),
        ));
    }
    if o.field_file.is_some() && !has_field {
        return Err(at.fail(
            "field_file",
            "only a rigid field blocker or a local light has a field".into(),
        ));
    }
    let existing =
        |key: &str, file: &Option<String>| -> Result<Option<std::path::PathBuf>, SceneError> {
            file.as_ref()
                .map(|f| {
                    let path = folder.join(f);
                    if path.is_file() {
                        Ok(path)
                    } else {
                        Err(at.fail(key, format!("{}: no such file", path.display())))
                    }
                })
                .transpose()
        };
    Ok(BakedFiles {
        transfer: existing("transfer_file", &o.transfer_file)?,
        field: existing("field_file", &o.field_file)?,
        mesh_fnv1a64,
    })
}

/// The load-time transform of a file mesh: `mesh_scale` (uniform), then `mesh_turn_deg`
/// about `z` (e.g. to face a glTF character, whose front is `-y` after import, along `+y`).
fn rest_transform(o: &ObjectToml, at: &At<'_>) -> Result<DMat4, SceneError> {
    let file_mesh = o.mesh.ends_with(".obj") || is_gltf(&o.mesh);
    if !file_mesh && (o.mesh_scale.is_some() || o.mesh_turn_deg.is_some()) {
        return Err(at.fail(
            "mesh_scale",
            "mesh_scale and mesh_turn_deg apply to .obj, .gltf and .glb meshes".into(),
        ));
    }
    let scale = o.mesh_scale.unwrap_or(1.0);
    if !(scale.is_finite() && scale > 1e-6 && scale < 1e6) {
        return Err(at.fail("mesh_scale", format!("{scale} is not in (1e-6, 1e6)")));
    }
    let turn = o.mesh_turn_deg.unwrap_or(0.0);
    if !(turn.is_finite() && turn.abs() <= 360.0) {
        return Err(at.fail("mesh_turn_deg", format!("{turn} is not in [-360, 360]")));
    }
    Ok(DMat4::from_rotation_z(turn.to_radians()) * DMat4::from_scale(DVec3::splat(scale)))
}

fn is_gltf(mesh: &str) -> bool {
    mesh.ends_with(".gltf") || mesh.ends_with(".glb")
}

/// The object's mesh: a built-in shape or an OBJ file (relative to the scene's folder),
/// validated.
fn object_mesh(
    o: &ObjectToml,
    at: &At<'_>,
    folder: &Path,
) -> Result<(Mesh, Option<Arc<gltf_import::Asset>>), SceneError> {
    if is_gltf(&o.mesh) {
        let asset = gltf_import::Asset::load(&folder.join(&o.mesh))
            .map_err(|e| at.fail("mesh", e.to_string()))?;
        return Ok((asset.mesh.clone(), Some(Arc::new(asset))));
    }
    let mesh = match o.mesh.as_str() {
        "plane" => {
            let size = o.size.clone().unwrap_or(vec![4.0, 4.0]);
            if size.len() != 2
                || size
                    .iter()
                    .any(|v| !(v.is_finite() && *v > 0.0 && *v < 1e9))
            {
                return Err(at.fail("size", format!("{size:?}: a plane needs [x, y] > 0")));
            }
            let cells = o.cells.unwrap_or(32);
            if !(1..=1024).contains(&cells) {
                return Err(at.fail("cells", format!("{cells} is not in 1..=1024")));
            }
            Mesh::grid_plane(size[0], size[1], cells, cells)
        }
        "sphere" => Mesh::uv_sphere(
            DVec3::ZERO,
            at.positive_or(o.radius, 0.5, "radius")?,
            16,
            24,
        ),
        "cuboid" => {
            let size = o.size.clone().unwrap_or(vec![1.0, 1.0, 1.0]);
            if size.len() != 3
                || size
                    .iter()
                    .any(|v| !(v.is_finite() && *v > 0.0 && *v < 1e9))
            {
                return Err(at.fail("size", format!("{size:?}: a cuboid needs [x, y, z] > 0")));
            }
            Mesh::cuboid(DVec3::new(size[0], size[1], size[2]) / 2.0)
        }
        "capsule" => Mesh::capsule(
            at.positive_or(o.radius, 0.25, "radius")?,
            at.positive_or(o.length, 1.0, "length")?,
            12,
            20,
        ),
        "torus" => {
            let major = at.positive_or(o.major_radius, 1.0, "major_radius")?;
            let tube = at.positive_or(o.radius, 0.25, "radius")?;
            if tube >= major {
                return Err(at.fail("radius", format!("tube {tube} >= major radius {major}")));
            }
            Mesh::torus(major, tube, 32, 16)
        }
        "humanoid" => builtin::humanoid_mesh(),
        path if path.ends_with(".obj") => {
            let path = folder.join(path);
            Mesh::load_obj(&path)
                .map_err(|e| at.fail("mesh", e.to_string()))?
                .0
        }
        other => {
            return Err(at.fail(
                "mesh",
                format!(
                    "'{other}' is neither a built-in shape (plane, sphere, cuboid, capsule, \
                     torus, humanoid) nor an .obj, .gltf or .glb file"
                ),
            ))
        }
    };
    let mesh = if o.mesh.ends_with(".obj") {
        mesh
    } else {
        mesh.validate().map_err(|e| at.fail("mesh", e))?.0
    };
    if mesh.triangles.is_empty() {
        return Err(at.fail("mesh", "has no triangles".into()));
    }
    Ok((mesh, None))
}

/// The object's rig (skeleton or glTF node tree, clip and vertex weights), if it has one.
fn object_rig(
    o: &ObjectToml,
    at: &At<'_>,
    mesh: &Mesh,
    asset: Option<&Arc<gltf_import::Asset>>,
    rest_transform: DMat4,
    duration: f64,
) -> Result<Option<Rig>, SceneError> {
    if let Some(asset) = asset {
        return gltf_rig(o, at, asset, rest_transform);
    }
    if o.clip_loop.is_some() || o.clip_speed.is_some() || o.clip_offset.is_some() {
        return Err(at.fail(
            "clip_loop",
            "clip_loop, clip_speed and clip_offset are for glTF clips (the built-in clips loop \
             every clip_period)"
                .into(),
        ));
    }
    Ok(
        match (o.rig.as_deref(), o.clip.as_deref(), o.pose.is_empty()) {
            (None, None, true) => None,
            (None, _, _) => {
                return Err(at.fail("rig", "`clip` and `pose` need a `rig`".into()));
            }
            (Some("humanoid"), clip, no_pose) => {
                let skeleton = builtin::humanoid_skeleton();
                // A clip repeats every `clip_period`; explicit pose keys play once over the
                // animation unless a period is given.
                let default_period = if o.pose.is_empty() { 1.0 } else { duration };
                let period = at.positive_or(o.clip_period, default_period, "clip_period")?;
                let clip = match (clip, no_pose) {
                    (Some(_), false) => {
                        return Err(
                            at.fail("clip", "give `clip` or `[[object.pose]]`, not both".into())
                        )
                    }
                    (Some("walk"), true) => builtin::walk_clip(period),
                    (Some("rest") | None, true) => Clip {
                        period,
                        tracks: vec![Vec::new(); skeleton.bones.len()],
                    },
                    (Some(other), true) => {
                        return Err(at.fail("clip", format!("unknown clip '{other}' (walk, rest)")))
                    }
                    (None, false) => pose_clip(o, at, &skeleton, period)?,
                };
                let weights = skeleton.automatic_weights(&mesh.positions, 0.06);
                Some(Rig {
                    animator: Animator::Skeleton { skeleton, clip },
                    weights,
                })
            }
            (Some(other), _, _) => {
                return Err(at.fail("rig", format!("unknown rig '{other}' (humanoid)")))
            }
        },
    )
}

/// A glTF object's rig: its own skins and node tree, playing `clip` (by name or index).
fn gltf_rig(
    o: &ObjectToml,
    at: &At<'_>,
    asset: &Arc<gltf_import::Asset>,
    rest_transform: DMat4,
) -> Result<Option<Rig>, SceneError> {
    if o.rig.is_some() || !o.pose.is_empty() || o.clip_period.is_some() {
        return Err(at.fail(
            "rig",
            "a glTF file brings its own skeleton and clips (rig, pose and clip_period are \
             for the built-in humanoid)"
                .into(),
        ));
    }
    let clip = match o.clip.as_deref() {
        None | Some("rest") => None,
        Some(name) => Some(asset.clip_index(name).ok_or_else(|| {
            let names: Vec<&str> = asset.clips.iter().map(|c| c.name.as_str()).collect();
            at.fail(
                "clip",
                format!(
                    "no clip '{name}' in the file (clips: {}; or an index, or \"rest\")",
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ),
            )
        })?),
    };
    let speed = o.clip_speed.unwrap_or(1.0);
    if !(speed.is_finite() && speed.abs() < 1e3) {
        return Err(at.fail("clip_speed", format!("{speed} is not finite")));
    }
    let offset = o.clip_offset.unwrap_or(0.0);
    if !(offset.is_finite() && offset.abs() < 1e9) {
        return Err(at.fail("clip_offset", format!("{offset} is not finite")));
    }
    if !asset.animated {
        return if clip.is_some() {
            Err(at.fail("clip", "the file's clips move nothing of its meshes".into()))
        } else {
            Ok(None)
        };
    }
    let wrap = if o.clip_loop.unwrap_or(true) {
        gltf_import::Wrap::Loop
    } else {
        gltf_import::Wrap::Clamp
    };
    Ok(Some(Rig {
        animator: Animator::Gltf(GltfRig {
            asset: asset.clone(),
            clip,
            wrap,
            speed,
            offset,
            rest_transform,
        }),
        weights: asset.influences.clone(),
    }))
}

/// The clip of an object's `[[object.pose]]` keys on `skeleton`.
fn pose_clip(
    o: &ObjectToml,
    at: &At<'_>,
    skeleton: &crate::animation::Skeleton,
    period: f64,
) -> Result<Clip, SceneError> {
    let mut tracks = vec![Vec::new(); skeleton.bones.len()];
    for (p, key) in o.pose.iter().enumerate() {
        let b = skeleton.index_of(&key.bone).ok_or_else(|| {
            at.fail(
                &format!("pose[{p}].bone"),
                format!("no bone '{}' in the humanoid rig", key.bone),
            )
        })?;
        let rotate = match key.rotate {
            None => DQuat::IDENTITY,
            Some(r) => {
                axis_angle(r).ok_or_else(|| at.fail(&format!("pose[{p}].rotate"), bad_rotate(r)))?
            }
        };
        let translate = finite3(
            key.translate.unwrap_or([0.0; 3]),
            &format!("{}.pose[{p}].translate", at.prefix),
            at.file,
        )?;
        if !key.time.is_finite()
            || tracks[b]
                .last()
                .is_some_and(|l: &BoneKey| l.time >= key.time)
        {
            return Err(at.fail(
                &format!("pose[{p}].time"),
                "times must be finite and increase per bone".into(),
            ));
        }
        tracks[b].push(BoneKey {
            time: key.time,
            rotate,
            translate,
        });
    }
    Ok(Clip { period, tracks })
}

/// How the object blocks light (`blocker`); occlusion fields are for rigid objects.
fn blocker_kind(o: &ObjectToml, at: &At<'_>, rigged: bool) -> Result<BlockerKind, SceneError> {
    Ok(match o.blocker.as_deref().unwrap_or("none") {
        "none" => BlockerKind::None,
        "spheres" => BlockerKind::Spheres,
        "field" if rigged => {
            return Err(at.fail(
                "blocker",
                "an occlusion field is rigid; a rigged object blocks as \"spheres\"".into(),
            ))
        }
        "field" => BlockerKind::Field,
        other => {
            return Err(at.fail(
                "blocker",
                format!("unknown blocker '{other}' (none, spheres, field)"),
            ))
        }
    })
}

/// The object's emission as a local light: rigid, blocking and receiving nothing.
fn object_emission(
    o: &ObjectToml,
    at: &At<'_>,
    rigged: bool,
    kind: BlockerKind,
) -> Result<Option<[f64; 3]>, SceneError> {
    Ok(match o.emit {
        None => None,
        Some(rgb) if rgb.iter().all(|v| v.is_finite() && (0.0..1e9).contains(v)) => {
            if rigged || kind != BlockerKind::None || o.receiver == Some(true) {
                return Err(at.fail(
                    "emit",
                    "a local light is rigid, blocks nothing and receives nothing (no rig, \
                     blocker or receiver)"
                        .into(),
                ));
            }
            Some(rgb)
        }
        Some(rgb) => return Err(at.fail("emit", format!("{rgb:?} is not in [0, 1e9)"))),
    })
}

/// How the object's field is baked (rigid blockers and local lights), if it has one.
fn field_params(
    o: &ObjectToml,
    at: &At<'_>,
    has_field: bool,
) -> Result<Option<field_bake::oof::OofParams>, SceneError> {
    Ok(if has_field {
        let d = field_bake::oof::OofParams::default();
        let face = o.field_face.unwrap_or(d.face);
        let rays = o.field_rays.unwrap_or(d.rays);
        let shells = o.field_shells.unwrap_or(d.shells);
        if !(2..=64).contains(&face) {
            return Err(at.fail("field_face", format!("{face} is not in 2..=64")));
        }
        if !(16..=65536).contains(&rays) {
            return Err(at.fail("field_rays", format!("{rays} is not in 16..=65536")));
        }
        if !(2..=64).contains(&shells) {
            return Err(at.fail("field_shells", format!("{shells} is not in 2..=64")));
        }
        Some(field_bake::oof::OofParams {
            face,
            rays,
            shells,
            ..d
        })
    } else {
        None
    })
}

/// Bumped whenever sphere-fit's results change, so cached fits are fitted again.
const FIT_REVISION: u32 = 5;

/// The object's sphere set, if it blocks light: read from `spheres_file`, or fitted (per
/// bone for a rig) and cached on disk by the fingerprint of the fit's inputs.
/// `spheres_source`: the `spheres_file` path and the mesh file's fingerprint.
fn sphere_blocker(
    o: &ObjectToml,
    at: &At<'_>,
    mesh: &Mesh,
    rig: Option<&Rig>,
    rest_transform: DMat4,
    kind: BlockerKind,
    spheres_source: Option<(std::path::PathBuf, u64)>,
) -> Result<Option<SphereBlocker>, SceneError> {
    if kind == BlockerKind::None {
        if o.spheres_file.is_some() {
            return Err(at.fail("spheres_file", "the object blocks nothing (blocker)".into()));
        }
        return Ok(None);
    }
    let weights = match rig {
        Some(r) => r.weights.clone(),
        None => vec![vec![(0, 1.0)]; mesh.positions.len()],
    };
    let bones = rig.map_or(1, Rig::bone_count);
    if let Some((file, mesh_fnv1a64)) = &spheres_source {
        return spheres_from_file(
            o,
            at,
            file,
            *mesh_fnv1a64,
            mesh,
            &weights,
            bones,
            rest_transform,
        )
        .map(Some);
    }
    let count = o.spheres.unwrap_or(16);
    if !(1..=256).contains(&count) {
        return Err(at.fail("spheres", format!("{count} is not in 1..=256")));
    }
    let fit_name = o.fit.as_deref().unwrap_or("medial");
    let method = match fit_name {
        "medial" => Some(Method::Medial),
        "variational" => Some(Method::Variational),
        "coverage" => Some(Method::Coverage),
        "exact" if o.mesh == "sphere" && count == 1 => None,
        "exact" => {
            return Err(at.fail(
                "fit",
                "\"exact\" is for mesh = \"sphere\" with spheres = 1".into(),
            ))
        }
        other => {
            return Err(at.fail(
                "fit",
                format!("unknown fit '{other}' (medial, variational, coverage, exact)"),
            ))
        }
    };
    let params = FitParams {
        resolution: o.fit_resolution.unwrap_or(48),
        ..FitParams::default()
    };
    let Some(method) = method else {
        let spheres = vec![sphere_fit::Sphere {
            center: DVec3::ZERO,
            radius: o.radius.unwrap_or(0.5),
        }];
        let bindings = sphere_fit::bind(mesh, &weights, &spheres)
            .map_err(|e| at.fail("spheres", e.to_string()))?;
        return Ok(Some(SphereBlocker { spheres, bindings }));
    };
    // The fit's inputs, fingerprinted: a cached fit is used only for the same inputs.
    let mut inputs: Vec<u8> = Vec::new();
    for p in &mesh.positions {
        p.to_array()
            .iter()
            .for_each(|c| inputs.extend(c.to_le_bytes()));
    }
    mesh.triangles
        .iter()
        .flatten()
        .for_each(|i| inputs.extend(i.to_le_bytes()));
    for list in &weights {
        for (b, w) in list {
            inputs.extend(b.to_le_bytes());
            inputs.extend(w.to_le_bytes());
        }
    }
    for v in [
        count as u64,
        params.resolution as u64,
        params.seed,
        bones as u64,
        FIT_REVISION as u64,
    ] {
        inputs.extend(v.to_le_bytes());
    }
    inputs.extend(fit_name.as_bytes());
    let key = sphere_file::hex(field_bake::format::fnv1a64(&inputs));
    let cache = sphere_file::cache_path(&key);
    if let Some(file) = cache
        .as_deref()
        .filter(|p| p.exists())
        .and_then(|p| SphereFile::read(p).ok())
        .filter(|f| f.source.fnv1a64 == key && f.spheres.len() == count)
    {
        if let Some(bindings) = file.bindings() {
            return Ok(Some(SphereBlocker {
                spheres: file.spheres(),
                bindings,
            }));
        }
    }
    let spheres = match rig {
        None => sphere_fit::fit(mesh, count, method, params),
        Some(r) => sphere_fit::skin::fit_per_bone(mesh, &r.weights, bones, count, method, params),
    }
    .map_err(|e| at.fail("spheres", e.to_string()))?;
    let bindings = sphere_fit::bind(mesh, &weights, &spheres)
        .map_err(|e| at.fail("spheres", e.to_string()))?;
    if let Some(path) = cache {
        // The cache is an optimisation: a folder that cannot be written only costs a fit.
        let source = sphere_file::Source {
            path: format!("{} ({})", at.prefix, o.mesh),
            fnv1a64: key,
        };
        let file = SphereFile::new(
            source,
            fit_name,
            params.resolution,
            params.seed,
            &spheres,
            Some(&bindings),
        );
        let written = std::fs::create_dir_all(path.parent().unwrap_or(Path::new(".")))
            .map_err(|e| e.to_string())
            .and_then(|_| file.write(&path));
        if let Err(e) = written {
            eprintln!("prt: warning: sphere cache {}: {e}", path.display());
        }
    }
    Ok(Some(SphereBlocker { spheres, bindings }))
}

/// A `prt fit` file's spheres for an object whose mesh is that file's source: its
/// fingerprint must match the mesh file's bytes; spheres follow the object's rest transform;
/// the file's bindings are used when it has them (bones checked), else the object's weights.
#[allow(clippy::too_many_arguments)]
fn spheres_from_file(
    o: &ObjectToml,
    at: &At<'_>,
    file: &Path,
    mesh_fnv1a64: u64,
    mesh: &Mesh,
    weights: &[Vec<(u32, f64)>],
    bones: usize,
    rest_transform: DMat4,
) -> Result<SphereBlocker, SceneError> {
    if o.spheres.is_some() || o.fit.is_some() || o.fit_resolution.is_some() {
        return Err(at.fail(
            "spheres_file",
            "give spheres_file or spheres / fit / fit_resolution, not both".into(),
        ));
    }
    let read = SphereFile::read(file).map_err(|e| at.fail("spheres_file", e))?;
    let expected = sphere_file::hex(mesh_fnv1a64);
    if read.source.fnv1a64 != expected {
        return Err(at.fail(
            "spheres_file",
            format!(
                "{} was fitted to '{}' (fnv1a64 {}), not to this mesh {} (fnv1a64 {expected})",
                file.display(),
                read.source.path,
                read.source.fnv1a64,
                o.mesh
            ),
        ));
    }
    let scale = rest_transform.x_axis.truncate().length();
    let spheres: Vec<sphere_fit::Sphere> = read
        .spheres()
        .into_iter()
        .map(|s| sphere_fit::Sphere {
            center: rest_transform.transform_point3(s.center),
            radius: s.radius * scale,
        })
        .collect();
    let bindings = match read.bindings() {
        Some(bindings) => {
            if let Some(k) = bindings
                .iter()
                .position(|b| b.bones.iter().any(|(bone, _)| *bone as usize >= bones))
            {
                return Err(at.fail(
                    "spheres_file",
                    format!("bindings[{k}] names a bone beyond the object's {bones}"),
                ));
            }
            bindings
        }
        None => sphere_fit::bind(mesh, weights, &spheres)
            .map_err(|e| at.fail("spheres_file", e.to_string()))?,
    };
    Ok(SphereBlocker { spheres, bindings })
}

fn axis_angle(r: [f64; 4]) -> Option<DQuat> {
    if r.iter().all(|v| v.is_finite()) {
        degrees_to_quat(DVec3::new(r[0], r[1], r[2]), r[3])
    } else {
        None
    }
}

fn bad_rotate(r: [f64; 4]) -> String {
    format!("{r:?} is not [axis x, y, z, degrees] with a non-zero finite axis")
}

fn track(
    o: &ObjectToml,
    fail: &dyn Fn(&str, String) -> SceneError,
    duration: f64,
) -> Result<Track, SceneError> {
    match (&o.circle, o.key.is_empty()) {
        (Some(_), false) => Err(fail(
            "circle",
            "give `circle` or `[[object.key]]`, not both".into(),
        )),
        (Some(c), true) => {
            if !(c.radius.is_finite() && c.radius >= 0.0 && c.radius < 1e9) {
                return Err(fail(
                    "circle.radius",
                    format!("{} is not >= 0 and finite", c.radius),
                ));
            }
            let keys = c.keys.unwrap_or(36);
            if !(3..=10_000).contains(&keys) {
                return Err(fail("circle.keys", format!("{keys} is not in 3..=10000")));
            }
            let height = c.height.unwrap_or(0.0);
            if !(height.is_finite() && height.abs() < 1e9) {
                return Err(fail("circle.height", format!("{height} is not finite")));
            }
            let center = c.center.unwrap_or([0.0; 2]);
            if center.iter().any(|v| !(v.is_finite() && v.abs() < 1e9)) {
                return Err(fail("circle.center", format!("{center:?} must be finite")));
            }
            let phase = c.phase_deg.unwrap_or(0.0);
            if !(phase.is_finite() && phase.abs() < 1e9) {
                return Err(fail("circle.phase_deg", format!("{phase} is not finite")));
            }
            let mut track = circle_walk(c.radius, center, phase.to_radians(), duration, keys);
            track.keys.iter_mut().for_each(|k| k.translate.z = height);
            Ok(track)
        }
        (None, true) => Ok(Track::fixed()),
        (None, false) => {
            let mut keys: Vec<TransformKey> = Vec::new();
            for (k, key) in o.key.iter().enumerate() {
                let at = |field: &str| format!("key[{k}].{field}");
                if !key.time.is_finite() || keys.last().is_some_and(|l| l.time >= key.time) {
                    return Err(fail(
                        &at("time"),
                        "times must be finite and increase".into(),
                    ));
                }
                let translate = key.translate.unwrap_or([0.0; 3]);
                if translate.iter().any(|v| !(v.is_finite() && v.abs() < 1e9)) {
                    return Err(fail(
                        &at("translate"),
                        format!("{translate:?} must be finite"),
                    ));
                }
                let rotate = match key.rotate {
                    None => DQuat::IDENTITY,
                    Some(r) => axis_angle(r).ok_or_else(|| fail(&at("rotate"), bad_rotate(r)))?,
                };
                let scale = key.scale.unwrap_or(1.0);
                if !(scale.is_finite() && scale > 1e-6 && scale < 1e6) {
                    return Err(fail(&at("scale"), format!("{scale} is not in (1e-6, 1e6)")));
                }
                keys.push(TransformKey {
                    time: key.time,
                    translate: DVec3::from(translate),
                    rotate,
                    scale,
                });
            }
            Ok(Track { keys })
        }
    }
}
