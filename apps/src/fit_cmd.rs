//! `prt fit`: sphere sets from a mesh (OBJ, glTF, GLB), written as versioned JSON in the
//! schema of `scene::sphere_file` (`"format": "prt-spheres"`, `"version": 1`), which scenes
//! read back with `spheres_file`. Here `"tree"` is
//! `[{"sphere": [cx, cy, cz, r], "leaf": i | null, "children": [a, b] | null}, ...]` (root
//! last) and `"metrics"` `{"outside", "uncovered", "standard_error", "hausdorff", ...}`
//! (fractions of the mesh volume; Hausdorff of the bounding-box diagonal). A skinned glTF
//! is fitted bone by bone and its spheres bound by the file's own weights; for an OBJ,
//! `--weights FILE` reads `{"weights": [[[bone, weight], ...], ...]}`, one list per vertex
//! in file order.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use serde_json::json;
use sphere_fit::{fit, quality, FitParams, Method, SurfaceQuery};

use crate::InputError;

/// sphere-fit's methods on the command line.
#[derive(Clone, Copy, clap::ValueEnum)]
enum FitMethod {
    /// Greedy cover by inscribed balls, then one common inflation.
    Medial,
    /// Medial, then coordinate descent on centers and radii.
    Variational,
    /// Inscribed balls chosen to cover the surface and the volume (thin parts included).
    Coverage,
}

#[derive(Args)]
pub struct FitArgs {
    /// The mesh (OBJ, glTF or GLB).
    mesh: PathBuf,
    /// Exactly this many spheres.
    #[arg(long)]
    spheres: usize,
    /// How the spheres are fitted.
    #[arg(long, value_enum, default_value_t = FitMethod::Variational)]
    method: FitMethod,
    /// Sample grid cells along the longest side of the bounding box.
    #[arg(long, default_value_t = FitParams::default().resolution)]
    resolution: usize,
    /// Seed of the sample grid's jitter.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Where the sphere set goes (JSON).
    #[arg(long)]
    out: PathBuf,
    /// Also measure the quality (outside, uncovered, Hausdorff) and print it.
    #[arg(long)]
    report: bool,
    /// Per-vertex bone weights (JSON) to bind the spheres to a skeleton.
    #[arg(long)]
    weights: Option<PathBuf>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct WeightsFile {
    weights: Vec<Vec<(u32, f64)>>,
}

pub fn run(args: FitArgs) -> Result<()> {
    let method = match args.method {
        FitMethod::Medial => Method::Medial,
        FitMethod::Variational => Method::Variational,
        FitMethod::Coverage => Method::Coverage,
    };
    if args.spheres == 0 || args.spheres > 4096 {
        return Err(InputError(format!("--spheres {} outside 1..=4096", args.spheres)).into());
    }
    let crate::mesh_input::MeshInput {
        mesh,
        warnings,
        fingerprint,
        skin,
    } = crate::mesh_input::read_mesh(&args.mesh)?;
    if skin.is_some() && args.weights.is_some() {
        return Err(InputError(format!(
            "--weights: {} brings its own skin weights",
            args.mesh.display()
        ))
        .into());
    }
    let params = FitParams {
        resolution: args.resolution,
        seed: args.seed,
        ..FitParams::default()
    };
    let bar = indicatif::ProgressBar::new_spinner().with_message(format!(
        "fitting {} spheres ({:?}) to {} triangles",
        args.spheres,
        method,
        mesh.triangles.len()
    ));
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    let started = Instant::now();
    let spheres = match &skin {
        None => fit(&mesh, args.spheres, method, params),
        Some(skin) => sphere_fit::skin::fit_per_bone(
            &mesh,
            &skin.weights,
            skin.bones,
            args.spheres,
            method,
            params,
        ),
    }
    .map_err(|e| InputError(format!("{}: {e}", args.mesh.display())))?;
    let fit_seconds = started.elapsed().as_secs_f64();
    let tree = sphere_fit::SphereTree::build(&spheres);
    let bindings = match (&args.weights, &skin) {
        (_, Some(skin)) => Some(
            sphere_fit::bind(&mesh, &skin.weights, &spheres)
                .map_err(|e| InputError(format!("{}: {e}", args.mesh.display())))?,
        ),
        (Some(path), None) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| InputError(format!("{}: {e}", path.display())))?;
            let file: WeightsFile = serde_json::from_str(&text)
                .map_err(|e| InputError(format!("{}: {e}", path.display())))?;
            let bindings = sphere_fit::bind(&mesh, &file.weights, &spheres)
                .map_err(|e| InputError(format!("{}: {e}", path.display())))?;
            Some(bindings)
        }
        (None, None) => None,
    };
    let metrics = if args.report {
        bar.set_message("measuring quality");
        let query = SurfaceQuery::new(&mesh);
        Some(quality(&mesh, &query, &spheres, 400_000, args.seed))
    } else {
        None
    };
    bar.finish_and_clear();
    let source = scene::sphere_file::Source {
        path: args.mesh.display().to_string(),
        fnv1a64: scene::sphere_file::hex(fingerprint),
    };
    let method_name = match method {
        Method::Medial => "medial",
        Method::Variational => "variational",
        Method::Coverage => "coverage",
    };
    let mut file = scene::sphere_file::SphereFile::new(
        source,
        method_name,
        args.resolution,
        args.seed,
        &spheres,
        bindings.as_deref(),
    );
    file.tree = json!(tree
        .nodes
        .iter()
        .map(|n| json!({
            "sphere": [n.sphere.center.x, n.sphere.center.y, n.sphere.center.z, n.sphere.radius],
            "leaf": n.leaf,
            "children": n.children,
        }))
        .collect::<Vec<_>>());
    file.metrics = metrics.as_ref().map(|q| {
        json!({
            "outside": q.outside, "uncovered": q.uncovered,
            "standard_error": q.standard_error, "hausdorff": q.hausdorff,
            "surface_within_1_2_5_percent": q.surface_within,
            "hausdorff_two_sided": q.hausdorff_two_sided,
        })
    });
    file.warnings = warnings;
    file.write(&args.out).map_err(anyhow::Error::msg)?;
    println!(
        "{} spheres ({:?}) in {fit_seconds:.2} s -> {}",
        spheres.len(),
        method,
        args.out.display()
    );
    if let Some(q) = metrics {
        println!(
            "outside {:.4}, uncovered {:.4} of the mesh volume (+-{:.4}), Hausdorff {:.4} of the diagonal",
            q.outside, q.uncovered, q.standard_error, q.hausdorff
        );
        println!(
            "surface within 1% / 2% / 5% of the diagonal from the spheres: {:.3} / {:.3} / {:.3}; \
             two-sided Hausdorff {:.4} of the diagonal",
            q.surface_within[0], q.surface_within[1], q.surface_within[2], q.hausdorff_two_sided
        );
    }
    Ok(())
}
