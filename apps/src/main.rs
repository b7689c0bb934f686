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
mod orders;
mod plot;
mod render_cmd;
mod report_exp;
mod report_fit;
#[cfg(feature = "cpu")]
mod report_isa;
mod report_remedies;
mod scene_input;
mod sh_cmd;
#[cfg(feature = "view")]
mod view_cmd;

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
    /// Shows a scene live in a window: orbit camera, animation controls, method, order and
    /// exp switched while running, stage times and the error against the reference.
    #[cfg(feature = "view")]
    View(view_cmd::ViewArgs),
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
    /// Sphere fitting: volume and surface coverage per method and sphere count on thin shapes.
    Fit(report_fit::FitReportArgs),
    /// The CPU backend's instruction sets side by side on one scene: each stage's time per
    /// set, the sets rendering the same frame in turn in one process, and their frames
    /// compared.
    #[cfg(feature = "cpu")]
    Isa(report_isa::IsaReportArgs),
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

/// Whether `error` was caused by the user's input (exit code 2): an [`InputError`] or a
/// library's input error (a scene, a mesh, a baked file, SH arguments) anywhere in its chain.
fn is_input_error(error: &anyhow::Error) -> bool {
    error.chain().any(|e| {
        e.is::<InputError>()
            || e.is::<scene::SceneError>()
            || e.is::<sphere_fit::FitError>()
            || e.is::<field_bake::FormatError>()
            || e.is::<sh_core::ShError>()
            || matches!(
                e.downcast_ref::<runtime::RuntimeError>(),
                Some(runtime::RuntimeError::Scene(_))
            )
    })
}

fn main() {
    #[cfg(unix)]
    // SAFETY: first thing in main, before any thread exists. Restoring SIGPIPE's default
    // disposition (Rust's runtime ignores it) makes `prt ... | head -1` end quietly when the
    // reader goes away, as command-line tools do, instead of panicking in `println!`.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => render_cmd::run(args),
        Command::Export(args) => export_cmd::run(args),
        Command::Bench(args) => bench_cmd::run(args),
        Command::Sh { command } => sh_cmd::run(command),
        Command::Fit(args) => fit_cmd::run(args),
        #[cfg(feature = "view")]
        Command::View(args) => view_cmd::run(args),
        Command::Bake { command } => bake_cmd::run(command),
        Command::Report {
            command: ReportCommand::Exp(args),
        } => report_exp::run(args),
        Command::Report {
            command: ReportCommand::Fit(args),
        } => report_fit::run(args),
        #[cfg(feature = "cpu")]
        Command::Report {
            command: ReportCommand::Isa(args),
        } => report_isa::run(args),
    };
    if let Err(error) = result {
        eprintln!("prt: error: {error:#}");
        let code = if is_input_error(&error) { 2 } else { 1 };
        std::process::exit(code);
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// Every argument of every command says what it is; a `--help` line never stays empty.
    #[test]
    fn every_argument_has_help() {
        fn walk(command: &clap::Command, path: &str, missing: &mut Vec<String>) {
            let path = format!("{path} {}", command.get_name());
            if command.get_about().is_none() && command.get_long_about().is_none() {
                missing.push(format!("{path} (the command)"));
            }
            for arg in command.get_arguments() {
                let id = arg.get_id().as_str();
                if id == "help" || id == "version" {
                    continue;
                }
                if arg.get_help().is_none() && arg.get_long_help().is_none() {
                    missing.push(format!("{path} {id}"));
                }
            }
            for sub in command.get_subcommands() {
                walk(sub, &path, missing);
            }
        }
        let mut missing = Vec::new();
        walk(&super::Cli::command(), "", &mut missing);
        assert!(missing.is_empty(), "no help text: {missing:#?}");
    }

    /// Every order argument states its range, from `orders` (one range per capability), and
    /// the enumerated options list their values.
    #[test]
    fn order_arguments_state_their_range_and_enums_their_values() {
        use crate::orders::{range_text, SHADOWS, SH_MATH};
        fn args(command: &clap::Command, out: &mut Vec<(String, clap::Arg)>) {
            for arg in command.get_arguments() {
                out.push((command.get_name().to_string(), arg.clone()));
            }
            for sub in command.get_subcommands() {
                args(sub, out);
            }
        }
        let mut all = Vec::new();
        args(&super::Cli::command(), &mut all);
        let (shadows, math) = (range_text(&SHADOWS), range_text(&SH_MATH));
        let mut orders = 0;
        for (command, arg) in &all {
            let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
            if arg.get_id() == "order" || arg.get_id() == "orders" {
                orders += 1;
                assert!(
                    help.contains(&shadows) || help.contains(&math),
                    "{command} --{}: '{help}' states no range",
                    arg.get_id()
                );
            }
            if ["method", "window", "to"].contains(&arg.get_id().as_str()) {
                assert!(
                    !arg.get_possible_values().is_empty(),
                    "{command} --{} lists no values",
                    arg.get_id()
                );
            }
            if arg.get_id() == "backend" {
                assert!(help.contains("cpu"), "{command} --backend: '{help}'");
            }
        }
        assert!(orders >= 5, "found {orders} order arguments");
    }
}
