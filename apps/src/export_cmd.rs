//! `prt export`: one frame of a scene for outside tools (renderers, viewers, notebooks).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use crate::scene_input::{load_scene, SceneArgs};
use crate::InputError;

#[derive(Args)]
pub struct ExportArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// The frame to export.
    #[arg(long, default_value_t = 0)]
    pub frame: usize,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Write the environment as OpenEXR instead of PFM.
    #[arg(long)]
    pub exr: bool,
}

fn write(path: PathBuf, text: String) -> Result<()> {
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
}

pub fn run(args: ExportArgs) -> Result<()> {
    let scene = load_scene(&args.scene)?;
    if args.frame >= scene.frames {
        return Err(InputError(format!(
            "--frame {}: the scene has frames 0..{}",
            args.frame, scene.frames
        ))
        .into());
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let t = scene.time(args.frame);
    let mut obj = format!(
        "# prt export: {} frame {} (t = {t} s), world space, meters\n",
        scene.source, args.frame
    );
    let mut base = 1usize;
    let mut spheres = Vec::new();
    for object in &scene.objects {
        let (positions, normals) = object.posed(t);
        writeln!(obj, "o {}", object.name)?;
        for p in &positions {
            writeln!(obj, "v {} {} {}", p.x, p.y, p.z)?;
        }
        for n in &normals {
            writeln!(obj, "vn {} {} {}", n.x, n.y, n.z)?;
        }
        for tri in &object.mesh.triangles {
            let [a, b, c] = tri.map(|i| i as usize + base);
            writeln!(obj, "f {a}//{a} {b}//{b} {c}//{c}")?;
        }
        base += positions.len();
        let posed: Vec<[f64; 4]> = object
            .posed_spheres(t)
            .iter()
            .map(|s| [s.center.x, s.center.y, s.center.z, s.radius])
            .collect();
        spheres.push(json!({"object": object.name, "spheres": posed}));
    }
    write(args.out.join("scene.obj"), obj)?;
    let posed: Vec<_> = scene.objects.iter().map(|o| o.posed(t)).collect();
    let meshes: Vec<gltf_import::export::MeshOut<'_>> = scene
        .objects
        .iter()
        .zip(&posed)
        .map(|(o, (positions, normals))| gltf_import::export::MeshOut {
            name: &o.name,
            positions,
            normals,
            albedo: (0..positions.len()).map(|v| o.albedo.at(v)).collect(),
            triangles: &o.mesh.triangles,
        })
        .collect();
    write(
        args.out.join("scene.gltf"),
        gltf_import::export::to_gltf(
            &meshes,
            &format!("prt export: {} frame {}", scene.source, args.frame),
        ),
    )?;
    let env_name = if args.exr { "env.exr" } else { "env.pfm" };
    scene
        .light
        .image
        .save(&args.out.join(env_name))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let c = &scene.camera;
    let camera = json!({
        "eye": c.eye.to_array(), "target": c.target.to_array(), "up": c.up.to_array(),
        "fov_deg": c.fov_deg, "width": c.width, "height": c.height, "near": c.near, "far": c.far,
    });
    write(
        args.out.join("camera.json"),
        serde_json::to_string_pretty(&camera)?,
    )?;
    write(
        args.out.join("spheres.json"),
        serde_json::to_string_pretty(
            &json!({"format": "[x, y, z, radius] per sphere, world space", "objects": spheres}),
        )?,
    )?;
    let manifest = json!({
        "scene": scene.source,
        "frame": args.frame,
        "time_s": t,
        "units": {
            "length": "meters (scene units), z up",
            "radiance": "linear RGB in the scene light's units (built-in sky: sun lobe peak 20, sky 0.1 (zenith) to 0.4 (horizon))",
        },
        "files": {"geometry": "scene.obj", "posed_gltf": "scene.gltf", "environment": env_name, "camera": "camera.json", "spheres": "spheres.json"},
        "environment": {
            "layout": "lat-long (equirectangular)",
            "width": scene.light.image.width,
            "height": scene.light.image.height,
            "top_row": "theta = 0: the +z direction (up)",
            "bottom_row": "theta = pi: -z",
            "u0": "column 0 starts at phi = 0, the +x direction; phi grows toward +y",
            "pixel_center": "direction (sin theta cos phi, sin theta sin phi, cos theta) with theta = pi (j + 0.5) / height, phi = 2 pi (i + 0.5) / width",
            "light_source": scene.light.source,
        },
        "camera": "right-handed look-at; fov_deg is the vertical field of view",
    });
    write(
        args.out.join("export.json"),
        serde_json::to_string_pretty(&manifest)?,
    )?;
    println!(
        "wrote frame {} of {} to {}",
        args.frame,
        scene.source,
        args.out.display()
    );
    Ok(())
}
