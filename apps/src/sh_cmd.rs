//! `prt sh ...`: SH conventions made inspectable from the shell.

use std::io::Read;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Subcommand, ValueEnum};
use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_json::json;
use sh_core::env::LatLongImage;
use sh_core::index::check_len;
use sh_core::window::Window;
use sh_core::{eval_direction, num_coeffs, Rotation, MAX_ORDER};

use crate::InputError;

#[derive(Subcommand)]
pub enum ShCommand {
    /// Conventions, supported orders and table sizes.
    Info,
    /// `{"order":n,"dirs":[[x,y,z],...]}` -> `{"values":[[...],...]}` (directions are normalised).
    Eval,
    /// {"order":n,"coeffs":[...],"matrix":[[..],[..],[..]]} -> {"coeffs":[...]}: f(R^T w).
    Rotate,
    /// {"order":n,"a":[...],"b":[...]} -> {"coeffs":[...]}: projected product.
    Product,
    /// {"order":n,"coeffs":[...]} -> {"coeffs":[...]}: f * f.
    Square,
    /// Projects a lat-long environment image (.hdr, .exr, .pfm) onto SH.
    ProjectEnv {
        /// The lat-long image (.hdr, .exr or .pfm).
        file: PathBuf,
        /// SH order.
        #[arg(long, default_value_t = 3, value_parser = crate::orders::sh_math_order, help = crate::orders::sh_math_help())]
        order: usize,
        /// Ringing window applied to the coefficients.
        #[arg(long)]
        window: Option<WindowArg>,
        /// Window width h (defaults to the order).
        #[arg(long)]
        window_width: Option<f64>,
        /// Also write the reconstruction as a lat-long image (.hdr, .exr or .pfm).
        #[arg(long)]
        reconstruct: Option<PathBuf>,
    },
    /// {"order":n,"coeffs":[...],"method":"accurate|ps|ol|hyb"} -> {"coeffs":[...]}: SH exp.
    Exp,
    /// {"order":n,"coeffs":[...]} -> {"coeffs":[...]}: SH log (eigen-decomposition).
    Log,
    /// `{"order":n,"point":[x,y,z],"spheres":[[cx,cy,cz,r],...],"method":...}` ->
    /// `{"log":[...],"visibility":[...],"ground_truth":[...]}`; optional `"overlap"`: merge
    /// (default), contained or sum, and `"merge_tolerance"` (default 0.1).
    Spheres,
    /// {"coeffs":[...]} -> {"coeffs":[...]} between the Condon-Shortley basis (ours) and the
    /// basis without the phase.
    Convert {
        /// The basis to convert to.
        #[arg(long)]
        to: Basis,
    },
}

#[derive(Clone, Copy, ValueEnum)]
pub enum WindowArg {
    Hanning,
    Lanczos,
    Cosine,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Basis {
    /// With the Condon-Shortley phase (DirectXMath's; this toolkit's).
    Cs,
    /// Without the Condon-Shortley phase.
    NoCs,
}

fn read_stdin<T: DeserializeOwned>() -> Result<T> {
    let mut text = String::new();
    std::io::stdin()
        .read_to_string(&mut text)
        .context("reading stdin")?;
    serde_json::from_str(&text).map_err(|e| InputError(format!("bad JSON on stdin: {e}")).into())
}

fn input<T>(r: Result<T, sh_core::ShError>) -> Result<T> {
    r.map_err(|e| InputError(e.to_string()).into())
}

fn print(value: serde_json::Value) {
    println!("{value}");
}

/// Prints `{"coeffs": out}`, refusing results that overflowed.
fn respond(out: Vec<f64>) -> Result<()> {
    print(json!({ "coeffs": finite(out)? }));
    Ok(())
}

/// Coefficients as output, refusing results that overflowed (JSON has no Inf or NaN).
fn finite(coeffs: Vec<f64>) -> Result<Vec<f64>> {
    if coeffs.iter().all(|c| c.is_finite()) {
        Ok(coeffs)
    } else {
        Err(InputError("the result overflowed f64: inputs are too large".into()).into())
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EvalInput {
    order: usize,
    dirs: Vec<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RotateInput {
    order: usize,
    coeffs: Vec<f64>,
    matrix: [[f64; 3]; 3],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProductInput {
    order: usize,
    a: Vec<f64>,
    b: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CoeffsInput {
    order: usize,
    coeffs: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ExpInput {
    order: usize,
    coeffs: Vec<f64>,
    method: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpheresInput {
    order: usize,
    point: [f64; 3],
    spheres: Vec<[f64; 4]>,
    method: Option<String>,
    /// `merge` (default), `contained` or `sum`: see `sh_exp::overlap`.
    overlap: Option<String>,
    merge_tolerance: Option<f64>,
}

/// SHEXP needs at least two bands (order 1 has nothing to exponentiate but the mean).
fn check_exp_order(order: usize) -> Result<()> {
    input(sh_core::index::check_order(order))?;
    if order < 2 {
        return Err(InputError(format!(
            "SH exp and log need order 2..={MAX_ORDER}, got {order}"
        ))
        .into());
    }
    Ok(())
}

fn parse_method(method: Option<String>) -> Result<sh_exp::ExpMethod> {
    method
        .as_deref()
        .unwrap_or("hyb")
        .parse()
        .map_err(|e: String| InputError(e).into())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ConvertInput {
    coeffs: Vec<f64>,
}

pub fn run(command: ShCommand) -> Result<()> {
    match command {
        ShCommand::Info => println!("{}", serde_json::to_string_pretty(&info())?),
        ShCommand::Eval => {
            let EvalInput { order, dirs } = read_stdin()?;
            let values = dirs
                .iter()
                .map(|d| input(eval_direction(order, *d)))
                .collect::<Result<Vec<_>>>()?;
            print(json!({ "values": values }));
        }
        ShCommand::Rotate => {
            let RotateInput {
                order,
                coeffs,
                matrix,
            } = read_stdin()?;
            input(check_len(order, coeffs.len(), "coeffs"))?;
            let rotation = input(Rotation::from_matrix(order, matrix))?;
            let mut out = vec![0.0; num_coeffs(order)];
            rotation.apply(&coeffs, &mut out);
            respond(out)?;
        }
        ShCommand::Product => {
            let ProductInput { order, a, b } = read_stdin()?;
            input(check_len(order, a.len(), "a"))?;
            input(check_len(order, b.len(), "b"))?;
            let mut out = vec![0.0; num_coeffs(order)];
            sh_core::product(order, &a, &b, &mut out);
            respond(out)?;
        }
        ShCommand::Square => {
            let CoeffsInput { order, coeffs } = read_stdin()?;
            input(check_len(order, coeffs.len(), "coeffs"))?;
            let mut out = vec![0.0; num_coeffs(order)];
            sh_core::square(order, &coeffs, &mut out);
            respond(out)?;
        }
        ShCommand::Exp => {
            let ExpInput {
                order,
                coeffs,
                method,
            } = read_stdin()?;
            check_exp_order(order)?;
            input(check_len(order, coeffs.len(), "coeffs"))?;
            let method = parse_method(method)?;
            let mut out = vec![0.0; num_coeffs(order)];
            sh_exp::exp(order, &coeffs, method, &mut out);
            respond(out)?;
        }
        ShCommand::Log => {
            let ExpInput {
                order,
                coeffs,
                method,
            } = read_stdin()?;
            check_exp_order(order)?;
            input(check_len(order, coeffs.len(), "coeffs"))?;
            if method.as_deref().is_some_and(|m| m != "accurate") {
                return Err(InputError(
                    "SH log has one method: accurate (eigen-decomposition)".into(),
                )
                .into());
            }
            print(json!({ "coeffs": finite(sh_exp::log(order, &coeffs))? }));
        }
        ShCommand::Spheres => {
            let SpheresInput {
                order,
                point,
                spheres,
                method,
                overlap,
                merge_tolerance,
            } = read_stdin()?;
            check_exp_order(order)?;
            let method = parse_method(method)?;
            let overlap = sh_exp::Overlap::parse(
                overlap.as_deref().unwrap_or("merge"),
                merge_tolerance.unwrap_or(0.1),
            )
            .map_err(InputError)?;
            if let Some((i, s)) = spheres.iter().enumerate().find(|(_, s)| s[3] < 0.0) {
                return Err(InputError(format!("sphere {i} has negative radius {}", s[3])).into());
            }
            let (log, visibility) =
                sh_exp::sphere_visibility(order, point, &spheres, overlap, method);
            let truth = sh_exp::union_visibility(order, point, &spheres);
            print(
                json!({ "log": finite(log)?, "visibility": finite(visibility)?, "ground_truth": truth }),
            );
        }
        ShCommand::Convert { to: _ } => {
            // The map (-1)^m is its own inverse, so both directions are the same operation.
            let ConvertInput { mut coeffs } = read_stdin()?;
            let order = input(sh_core::index::order_of_len(coeffs.len()))?;
            sh_core::toggle_condon_shortley(order, &mut coeffs);
            print(json!({ "coeffs": coeffs }));
        }
        ShCommand::ProjectEnv {
            file,
            order,
            window,
            window_width,
            reconstruct,
        } => {
            input(sh_core::index::check_order(order))?;
            if let Some(path) = &reconstruct {
                let known = path.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                    ["hdr", "exr", "pfm"].contains(&e.to_ascii_lowercase().as_str())
                });
                if !known {
                    return Err(InputError(format!(
                        "--reconstruct {}: the reconstruction is written as .hdr, .exr or .pfm",
                        path.display()
                    ))
                    .into());
                }
            }
            let image = input(LatLongImage::load(&file))?;
            let mut coeffs = image.project(order);
            if let Some(window) = window {
                let window = match window {
                    WindowArg::Hanning => Window::Hanning,
                    WindowArg::Lanczos => Window::Lanczos,
                    WindowArg::Cosine => Window::Cosine,
                };
                let h = window_width.unwrap_or(order as f64);
                if !(h.is_finite() && h > 0.0) {
                    return Err(
                        InputError(format!("--window-width must be positive, got {h}")).into(),
                    );
                }
                for (l, factor) in window.band_factors(order, h).into_iter().enumerate() {
                    for c in &mut coeffs[l * l..(l + 1) * (l + 1)] {
                        *c = c.map(|v| v * factor);
                    }
                }
            }
            if let Some(path) = &reconstruct {
                let out = LatLongImage::reconstruct(order, &coeffs, image.width, image.height);
                out.save(path)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            print(json!({
                "file": file.display().to_string(),
                "width": image.width,
                "height": image.height,
                "order": order,
                "coeffs": coeffs,
            }));
        }
    }
    Ok(())
}

fn info() -> serde_json::Value {
    let orders: Vec<_> = (1..=MAX_ORDER)
        .map(|n| {
            json!({
                "order": n,
                "coefficients": num_coeffs(n),
                "gaunt_unique_nonzero": sh_core::gaunt::unique_entries(n).len(),
                "product": if sh_core::GENERATED_ORDERS.contains(&n) { "generated straight-line code" } else { "sparse Gaunt tensor" },
            })
        })
        .collect();
    json!({
        "basis": "real orthonormal spherical harmonics with the Condon-Shortley phase (DirectXMath XMSHEvalDirection)",
        "index": "l*(l+1)+m; order n has n bands and n*n coefficients",
        "angles": "theta = acos z, phi = atan2(y, x)",
        "first_band": { "y_00": 0.28209479177387814, "y_1-1": "-0.4886025119029199 y", "y_10": "0.4886025119029199 z", "y_11": "-0.4886025119029199 x" },
        "rotation": "rotate(R, f) is the projection of w -> f(R^T w): a lobe at d moves to R d",
        "product": "projection of the pointwise product onto the same order",
        "constant_one": "(sqrt(4 pi), 0, 0, ...)",
        "latlong": "row 0 at theta = 0 (+z); column i at phi = 2 pi (i + 0.5) / width",
        "orders": orders,
    })
}
