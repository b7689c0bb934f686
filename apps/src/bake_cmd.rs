//! `prt bake ...`: ray-traced precomputation into versioned files.

use std::path::PathBuf;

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
    /// What a baked file holds, its size and its error estimate.
    Info { file: PathBuf },
}

#[derive(Args)]
pub struct TransferArgs {
    mesh: PathBuf,
    #[arg(long, default_value_t = 4)]
    order: usize,
    /// No visibility (the cosine lobe only).
    #[arg(long, conflicts_with = "shadowed")]
    unshadowed: bool,
    /// Visibility by ray casting against the mesh (the default).
    #[arg(long)]
    shadowed: bool,
    /// Directions over the sphere per vertex (about half are in the vertex's hemisphere).
    #[arg(long, default_value_t = 2048)]
    samples: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(short = 'o', long = "out")]
    out: PathBuf,
}

/// FNV-1a, 64 bits: the fingerprint of the source mesh stored in every bake.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

pub fn run(command: BakeCommand) -> Result<()> {
    match command {
        BakeCommand::Transfer(args) => transfer(args),
        BakeCommand::Info { file } => info(&file),
    }
}

fn transfer(args: TransferArgs) -> Result<()> {
    if !(2..=6).contains(&args.order) {
        return Err(InputError(format!("--order {} outside 2..=6", args.order)).into());
    }
    if !(16..=1 << 20).contains(&args.samples) {
        return Err(InputError(format!("--samples {} outside 16..=1048576", args.samples)).into());
    }
    let bytes = std::fs::read(&args.mesh)
        .map_err(|e| InputError(format!("{}: {e}", args.mesh.display())))?;
    let (mesh, report) = Mesh::load_obj(&args.mesh).map_err(|e| InputError(e.to_string()))?;
    for w in report.warnings() {
        eprintln!("prt: warning: {}: {w}", args.mesh.display());
    }
    let kind = if args.unshadowed {
        TransferKind::Unshadowed
    } else {
        TransferKind::Shadowed
    };
    let bar = indicatif::ProgressBar::new_spinner().with_message(format!(
        "baking {kind:?} transfer, order {}, {} vertices x {} directions",
        args.order,
        mesh.positions.len(),
        args.samples
    ));
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    let bake = bake_transfer(&mesh, args.order, kind, args.samples, args.seed);
    bar.finish_and_clear();
    bake.to_file(&mesh, fnv1a64(&bytes))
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
