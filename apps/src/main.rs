//! `prt`: the command line of the PRT toolkit.
//!
//! Exit codes: 0 success, 1 failure while working, 2 bad input (arguments, JSON, lengths).

mod backends;
mod bake_cmd;
mod bench_cmd;
mod export_cmd;
mod fit_cmd;
mod memory;
mod mesh_input;
mod npz;
mod plot;
mod render_cmd;
mod report_exp;
mod scene_input;
mod sh_cmd;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "prt",
    version,
    about = "Real-time soft shadows with precomputed radiance transfer"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Renders a scene's animation with soft shadows (the embedded default scene without
    /// --scene): one PNG per frame and a table of time per stage.
    Render(render_cmd::RenderArgs),
    /// Writes one frame of a scene for outside tools: posed geometry, light, camera, spheres.
    Export(export_cmd::ExportArgs),
    /// The error-against-run-time matrix: methods x orders x backends x scenes, as CSV.
    Bench(bench_cmd::BenchArgs),
    /// Spherical-harmonic tools: JSON on stdin, JSON on stdout (f64 throughout).
    Sh {
        #[command(subcommand)]
        command: sh_cmd::ShCommand,
    },
    /// Ray-traced baking (transfer vectors) and inspection of baked files.
    Bake {
        #[command(subcommand)]
        command: bake_cmd::BakeCommand,
    },
    /// Fits a sphere set to a mesh (for SHEXP blockers).
    Fit(fit_cmd::FitArgs),
    /// Reports that measure error against run time.
    Report {
        #[command(subcommand)]
        command: ReportCommand,
    },
}

#[derive(Subcommand)]
enum ReportCommand {
    /// SH exp methods: error against ground truth and the accurate method, ns per exp; stiff
    /// cases. Writes CSV and an SVG plot.
    Exp(report_exp::ExpReportArgs),
}

/// An error caused by the user's input: reported with exit code 2.
#[derive(Debug)]
pub struct InputError(pub String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => render_cmd::run(args),
        Command::Export(args) => export_cmd::run(args),
        Command::Bench(args) => bench_cmd::run(args),
        Command::Sh { command } => sh_cmd::run(command),
        Command::Fit(args) => fit_cmd::run(args),
        Command::Bake { command } => bake_cmd::run(command),
        Command::Report {
            command: ReportCommand::Exp(args),
        } => report_exp::run(args),
    };
    if let Err(error) = result {
        eprintln!("prt: error: {error:#}");
        let code = if error.downcast_ref::<InputError>().is_some() {
            2
        } else {
            1
        };
        std::process::exit(code);
    }
}
