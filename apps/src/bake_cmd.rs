//! `prt bake ...`: ray-traced precomputation into versioned files.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use field_bake::transfer::{bake_transfer, TransferKind};
use field_bake::{BakeFile, FormatError, Kind};
use sphere_fit::Mesh;

use crate::InputError;

#[derive(Subcommand)]
pub enum BakeCommand {
    /// Static PRT transfer per vertex, in the OBJ's vertex order.
    Transfer(TransferArgs),
    /// An object occlusion field (OCVs on concentric shells around the mesh).
    Oof(OofArgs),
    /// A source radiance field of a local light whose shape is the mesh.
    Srf {
        #[command(flatten)]
        field: OofArgs,
        /// The light's radiance, R,G,B.
        #[arg(long, value_delimiter = ',', default_value = "1,1,1")]
        radiance: Vec<f64>,
    },
    /// What a baked file holds, its size and its error estimate.
    Info {
        /// The baked file.
        file: PathBuf,
    },
    /// Writes every array of a baked file as a .npy file (for numpy).
    Dump {
        /// The baked file.
        file: PathBuf,
        /// The folder the .npy files go to.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Args)]
pub struct OofArgs {
    /// The mesh (OBJ, or glTF / GLB in its rest pose).
    mesh: PathBuf,
    /// SH order.
    #[arg(long, default_value_t = 4, value_parser = crate::orders::shadow_order, help = crate::orders::shadow_help())]
    order: usize,
    /// Concentric shells from 0.2 to 8 bounding radii.
    #[arg(long, default_value_t = 16)]
    shells: usize,
    /// Texels along each cube-face edge of a shell.
    #[arg(long, default_value_t = 16)]
    face: usize,
    /// Rays per sample point.
    #[arg(long, default_value_t = 512)]
    rays: usize,
    /// Store the field as f16 (half the size).
    #[arg(long)]
    f16: bool,
    /// The baked file to write.
    #[arg(short = 'o', long = "out")]
    out: PathBuf,
}

#[derive(Args)]
pub struct TransferArgs {
    /// The mesh (OBJ, or glTF / GLB in its rest pose).
    mesh: PathBuf,
    /// SH order.
    #[arg(long, default_value_t = 4, value_parser = crate::orders::shadow_order, help = crate::orders::shadow_help())]
    order: usize,
    /// No visibility (the cosine lobe only).
    #[arg(long, conflicts_with = "shadowed")]
    unshadowed: bool,
    /// Visibility by ray casting against the mesh (the default).
    #[arg(long)]
    shadowed: bool,
    /// Diffuse interreflection bounces on top of the shadowed transfer.
    #[arg(long, conflicts_with = "unshadowed")]
    bounces: Option<usize>,
    /// Albedo of the mesh for interreflection.
    #[arg(long, default_value_t = 0.8)]
    albedo: f64,
    /// Directions over the sphere per vertex (about half are in the vertex's hemisphere).
    #[arg(long, default_value_t = 2048)]
    samples: usize,
    /// Seed of the per-vertex rotation of the direction set.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The baked file to write.
    #[arg(short = 'o', long = "out")]
    out: PathBuf,
}

pub fn run(command: BakeCommand) -> Result<()> {
    match command {
        BakeCommand::Transfer(args) => transfer(args),
        BakeCommand::Oof(args) => oof(args, None),
        BakeCommand::Srf { field, radiance } => {
            if radiance.len() != 3 || radiance.iter().any(|v| !v.is_finite() || *v < 0.0) {
                return Err(InputError(
                    "--radiance needs three finite non-negative values: R,G,B".into(),
                )
                .into());
            }
            oof(field, Some([radiance[0], radiance[1], radiance[2]]))
        }
        BakeCommand::Info { file } => info(&file),
        BakeCommand::Dump { file, out } => dump(&file, &out),
    }
}

fn read_mesh(path: &Path) -> Result<(Mesh, u64)> {
    let input = crate::mesh_input::read_mesh(path)?;
    Ok((input.mesh, input.fingerprint))
}

/// Bakes a shell field: an occlusion field, or with `radiance` a light's radiance field.
fn oof(args: OofArgs, radiance: Option<[f64; 3]>) -> Result<()> {
    if !(2..=128).contains(&args.shells)
        || !(1..=128).contains(&args.face)
        || !(16..=1 << 16).contains(&args.rays)
    {
        return Err(
            InputError("--shells 2..=128, --face 1..=128, --rays 16..=65536".into()).into(),
        );
    }
    let (mesh, hash) = read_mesh(&args.mesh)?;
    let params = field_bake::oof::OofParams {
        shells: args.shells,
        face: args.face,
        rays: args.rays,
        ..Default::default()
    };
    let bar = indicatif::ProgressBar::new_spinner().with_message(format!(
        "baking a {} field: {} shells x 6 x {}^2 points x {} rays",
        if radiance.is_some() {
            "radiance"
        } else {
            "occlusion"
        },
        args.shells,
        args.face,
        args.rays
    ));
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    let (field, stats) = match radiance {
        None => field_bake::oof::ShellField::bake(&mesh, args.order, params),
        Some(rgb) => field_bake::oof::ShellField::bake_radiance(&mesh, args.order, params, rgb),
    };
    bar.set_message("measuring the interpolation error at 256 off-grid points");
    let error = field_bake::oof::interpolation_error(&field, &mesh, 256, args.rays, 1);
    bar.finish_and_clear();
    field
        .to_file(hash, error, args.f16)
        .write(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "{} field, order {}: {:.2} s, {} rays ({:.2} million rays/s), {:.2} MiB, interpolation error (RMS L2 vs direct rays) {:.3e} -> {}",
        if radiance.is_some() { "radiance" } else { "occlusion" },
        args.order,
        stats.seconds,
        stats.rays,
        stats.rays as f64 / stats.seconds / 1e6,
        field.memory() as f64 / if args.f16 { 2.0 } else { 1.0 } / (1 << 20) as f64,
        error,
        args.out.display()
    );
    Ok(())
}

/// The shape of a section for numpy: by kind and name, from the file's dimensions.
fn shape(file: &BakeFile, name: &str, len: usize) -> Vec<usize> {
    let n = (file.order * file.order) as usize;
    let [a, b, _, _] = file.dims.map(|d| d as usize);
    match (file.kind, name) {
        (Kind::Transfer, "positions" | "normals") => vec![a, 3],
        (Kind::Transfer, "transfer") => vec![a, n],
        (Kind::OcclusionField | Kind::RadianceField, "ocv") => vec![a, 6, b, b, n],
        _ => vec![len],
    }
}

/// A version 1.0 .npy file of little-endian f32 or f64 values.
fn npy(shape: &[usize], array: &field_bake::Array) -> Vec<u8> {
    let (descr, data): (&str, Vec<u8>) = match array {
        field_bake::Array::F32(v) => ("<f4", v.iter().flat_map(|x| x.to_le_bytes()).collect()),
        field_bake::Array::F64(v) => ("<f8", v.iter().flat_map(|x| x.to_le_bytes()).collect()),
        field_bake::Array::F16(v) => ("<f2", v.iter().flat_map(|x| x.to_le_bytes()).collect()),
    };
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6) + version (2) + length (2) + header + newline, padded to 64 bytes.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&data);
    out
}

fn dump(path: &PathBuf, out: &PathBuf) -> Result<()> {
    let bytes = std::fs::read(path).map_err(|e| InputError(format!("{}: {e}", path.display())))?;
    let file =
        BakeFile::from_bytes(&bytes).map_err(|e| InputError(format!("{}: {e}", path.display())))?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for (name, array) in &file.sections {
        let target = out.join(format!("{name}.npy"));
        std::fs::write(&target, npy(&shape(&file, name, array.len()), array))
            .with_context(|| format!("writing {}", target.display()))?;
        println!("{}", target.display());
    }
    Ok(())
}

fn transfer(args: TransferArgs) -> Result<()> {
    if !(16..=1 << 20).contains(&args.samples) {
        return Err(InputError(format!("--samples {} outside 16..=1048576", args.samples)).into());
    }
    if !(0.0..=1.0).contains(&args.albedo) {
        return Err(InputError(format!("--albedo {} outside [0, 1]", args.albedo)).into());
    }
    let kind = match (args.unshadowed, args.bounces) {
        (true, _) => TransferKind::Unshadowed,
        (false, Some(bounces)) if bounces > 16 => {
            return Err(InputError(format!("--bounces {bounces} above 16")).into());
        }
        (false, Some(bounces)) => TransferKind::Interreflected {
            bounces,
            albedo: args.albedo,
        },
        (false, None) => TransferKind::Shadowed,
    };
    let (mesh, hash) = read_mesh(&args.mesh)?;
    let bar = indicatif::ProgressBar::new_spinner().with_message(format!(
        "baking {kind:?} transfer, order {}, {} vertices x {} directions",
        args.order,
        mesh.positions.len(),
        args.samples
    ));
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    let bake = bake_transfer(&mesh, args.order, kind, args.samples, args.seed);
    bar.finish_and_clear();
    bake.to_file(&mesh, hash)
        .write(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "{} vertices, order {}, {kind:?}: {:.2} s, {} rays ({:.2} million rays/s), integration error estimate {:.2e} -> {}",
        mesh.positions.len(),
        args.order,
        bake.seconds,
        bake.rays,
        bake.rays as f64 / bake.seconds / 1e6,
        bake.error_estimate,
        args.out.display()
    );
    Ok(())
}

fn info(path: &PathBuf) -> Result<()> {
    let bytes = std::fs::read(path).map_err(|e| InputError(format!("{}: {e}", path.display())))?;
    let file = BakeFile::from_bytes(&bytes)
        .map_err(|e: FormatError| InputError(format!("{}: {e}", path.display())))?;
    println!(
        "{}: {:?}, SH order {}, dimensions {:?}",
        path.display(),
        file.kind,
        file.order,
        file.dims
    );
    println!(
        "size {} bytes, source mesh fnv1a64 {:016x}",
        bytes.len(),
        file.source_hash
    );
    for (name, array) in &file.sections {
        let (kind, width) = match array {
            field_bake::Array::F32(_) => ("f32", 4),
            field_bake::Array::F16(_) => ("f16", 2),
            field_bake::Array::F64(_) => ("f64", 8),
        };
        println!(
            "  {name:<16} {:>10} x {kind} ({} bytes)",
            array.len(),
            array.len() * width
        );
    }
    if file.kind == Kind::Transfer {
        if let Some(e) = file.section("error_estimate") {
            println!(
                "error estimate (RMS L2 of the integration against the closed form): {:.3e}",
                e.to_f64()[0]
            );
        }
    }
    Ok(())
}
