//! `prt report fit`: volume and surface coverage of the fitting methods on thin shapes
//! (generated here: a torus knot, a hand with fingers) and on given meshes, for several
//! sphere counts (issue 16: thin parts must get spheres of their own).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use glam::DVec3;
use sphere_fit::{fit, quality, FitParams, Mesh, Method, SurfaceQuery};

use crate::InputError;

#[derive(Args)]
pub struct FitReportArgs {
    /// Sphere counts.
    #[arg(long, default_value = "8,16,32,64", value_delimiter = ',')]
    spheres: Vec<usize>,
    /// Meshes (OBJ) beside the generated torus knot and hand (repeat the flag for more).
    #[arg(long, default_value = "assets/meshes/bunny.obj")]
    mesh: Vec<PathBuf>,
    /// Where the CSV goes.
    #[arg(long, default_value = "out/report-fit.csv")]
    out: PathBuf,
}

/// A palm (a flat box) with five capsule fingers 0.16 across, the thumb turned out.
fn hand() -> Mesh {
    let mut hand = Mesh::cuboid(DVec3::new(0.5, 0.12, 0.5));
    let fingers = [
        (-0.36, 0.0, 0.75),
        (-0.12, 0.0, 0.85),
        (0.12, 0.0, 0.8),
        (0.36, 0.0, 0.7),
    ];
    let mut parts: Vec<(DVec3, DVec3, f64)> = fingers
        .iter()
        .map(|&(x, tilt, length)| {
            (
                DVec3::new(x, 0.0, 0.5 + length / 2.0 - 0.1),
                DVec3::new(tilt, 0.0, 1.0),
                length,
            )
        })
        .collect();
    parts.push((DVec3::new(-0.7, 0.0, 0.0), DVec3::new(-1.0, 0.0, 0.6), 0.6));
    for (center, axis, length) in parts {
        let finger = Mesh::capsule(0.08, length, 8, 16);
        let turn = glam::DQuat::from_rotation_arc(DVec3::Z, axis.normalize());
        let base = hand.positions.len() as u32;
        hand.positions
            .extend(finger.positions.iter().map(|p| center + turn * *p));
        hand.triangles
            .extend(finger.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    hand
}

pub fn run(args: FitReportArgs) -> Result<()> {
    if args.spheres.is_empty() || args.spheres.iter().any(|&n| n == 0 || n > 4096) {
        return Err(InputError("--spheres: counts in 1..=4096".into()).into());
    }
    let mut shapes: Vec<(String, Mesh)> = vec![
        // Tube radius 0.25: 7% of its bounding-box diagonal across.
        ("torus_knot".into(), Mesh::trefoil(0.25, 16, 256)),
        ("hand".into(), hand()),
    ];
    for path in &args.mesh {
        shapes.push((
            path.display().to_string(),
            crate::mesh_input::read_mesh(path)?.mesh,
        ));
    }
    let mut csv = String::from(
        "shape,spheres,method,outside,uncovered,surface_within_1,surface_within_2,surface_within_5,hausdorff,hausdorff_two_sided\n",
    );
    println!(
        "{:<12} {:>4} {:<12} {:>8} {:>9} {:>7} {:>7} {:>7} {:>8} {:>8}",
        "shape",
        "N",
        "method",
        "outside",
        "uncovered",
        "<=1%",
        "<=2%",
        "<=5%",
        "H(1-way)",
        "H(2-way)"
    );
    for (name, mesh) in &shapes {
        let (mesh, _) = mesh
            .clone()
            .validate()
            .map_err(|e| InputError(format!("{name}: {e}")))?;
        let query = SurfaceQuery::new(&mesh);
        for &count in &args.spheres {
            for method in [Method::Variational, Method::Coverage] {
                let spheres = fit(&mesh, count, method, FitParams::default())
                    .with_context(|| format!("fitting {name}"))?;
                let q = quality(&mesh, &query, &spheres, 200_000, 7);
                let label = format!("{method:?}").to_lowercase();
                println!(
                    "{:<12} {count:>4} {label:<12} {:>8.4} {:>9.4} {:>7.3} {:>7.3} {:>7.3} {:>8.4} {:>8.4}",
                    short(name), q.outside, q.uncovered, q.surface_within[0], q.surface_within[1],
                    q.surface_within[2], q.hausdorff, q.hausdorff_two_sided
                );
                writeln!(
                    csv,
                    "{name},{count},{label},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
                    q.outside,
                    q.uncovered,
                    q.surface_within[0],
                    q.surface_within[1],
                    q.surface_within[2],
                    q.hausdorff,
                    q.hausdorff_two_sided
                )?;
            }
        }
    }
    if let Some(folder) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(folder)
            .with_context(|| format!("creating {}", folder.display()))?;
    }
    field_bake::format::write_atomically(&args.out, csv.as_bytes()).map_err(anyhow::Error::msg)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

fn short(name: &str) -> &str {
    std::path::Path::new(name)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(name)
}
