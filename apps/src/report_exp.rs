//! `prt report exp`: error against run time of the SH exp methods, and the stiff cases.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use sh_core::num_coeffs;
use sh_core::sampling::SplitMix64;
use sh_exp::stiff::{l2_distance, value_range};
use sh_exp::{accumulate_log, exp, union_visibility, ExpMethod, HasTables};

use crate::report_remedies::{remedy_report, ConfigurationSet};
use crate::InputError;

#[derive(Args)]
pub struct ExpReportArgs {
    /// Orders: a range `2..6` (inclusive) or a list `2,4,6`, each within the shadowing orders.
    #[arg(long, default_value = "2..6", help = format!(
        "Orders: a range `2..6` (inclusive) or a list `2,4,6`, each in {}",
        crate::orders::range_text(&crate::orders::SHADOWS)
    ))]
    orders: String,
    /// Sphere counts per configuration.
    #[arg(long, default_value = "1,4,16,64,256", value_delimiter = ',')]
    spheres: Vec<usize>,
    /// Random configurations per sphere count.
    #[arg(long, default_value_t = 16)]
    configs: usize,
    /// Seed of the random sphere configurations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// How overlapping caps are treated in the first table: merge, contained or sum.
    #[arg(long, default_value = "merge")]
    overlap: String,
    /// The merge tolerance (with `--overlap merge`).
    #[arg(long, default_value_t = 0.1)]
    merge_tolerance: f64,
    /// Leave out the second table (the remedies for crowded spheres, which fits the bounded
    /// log table: seconds per order).
    #[arg(long)]
    no_remedies: bool,
    /// Where the CSV and SVG go.
    #[arg(long, default_value = "out/report-exp")]
    out: PathBuf,
}

fn parse_orders(text: &str) -> Result<Vec<usize>> {
    let bad = || {
        InputError(format!(
            "--orders '{text}': expected a range like 2..6 or a list like 2,4,6"
        ))
    };
    let orders: Vec<usize> = if let Some((a, b)) = text.split_once("..") {
        let a: usize = a.trim().parse().map_err(|_| bad())?;
        let b: usize = b
            .trim()
            .trim_start_matches('=')
            .parse()
            .map_err(|_| bad())?;
        (a..=b).collect()
    } else {
        text.split(',')
            .map(|s| s.trim().parse().map_err(|_| bad()))
            .collect::<Result<_, _>>()?
    };
    if orders.is_empty() || orders.iter().any(|o| !crate::orders::SHADOWS.contains(o)) {
        return Err(InputError(format!(
            "--orders '{text}': orders must be in {}",
            crate::orders::range_text(&crate::orders::SHADOWS)
        ))
        .into());
    }
    Ok(orders)
}

/// Blockers above a receiver at the origin: centers in the upper hemisphere at distance
/// 1.2 to 6, radii 0.1 to 0.8 (so no sphere contains the receiver).
fn configuration(rng: &mut SplitMix64, count: usize) -> Vec<[f64; 4]> {
    (0..count)
        .map(|_| {
            let mut d = rng.direction();
            d[2] = d[2].abs();
            let dist = rng.range(1.2, 6.0);
            [d[0] * dist, d[1] * dist, d[2] * dist, rng.range(0.1, 0.8)]
        })
        .collect()
}

/// One cell of the table.
struct Cell {
    order: usize,
    spheres: Option<usize>,
    method: ExpMethod,
    mean_truth: f64,
    max_truth: f64,
    mean_accurate: f64,
    max_accurate: f64,
    ns_per_exp: f64,
}

impl Cell {
    /// The measured columns, in table order.
    fn measures(&self) -> [f64; 5] {
        [
            self.mean_truth,
            self.max_truth,
            self.mean_accurate,
            self.max_accurate,
            self.ns_per_exp,
        ]
    }

    /// Summarises the errors against the truth and the accurate method of one cell.
    fn new(
        order: usize,
        spheres: Option<usize>,
        method: ExpMethod,
        truth: &[f64],
        accurate: &[f64],
        ns: f64,
    ) -> Self {
        Self {
            order,
            spheres,
            method,
            mean_truth: mean(truth),
            max_truth: max(truth),
            mean_accurate: mean(accurate),
            max_accurate: max(accurate),
            ns_per_exp: ns,
        }
    }
}

/// ns per `exp` of one f32 log vector, over at least 30 ms.
fn time_exp(order: usize, logs: &[Vec<f32>], method: ExpMethod) -> f64 {
    let mut out = vec![0f32; num_coeffs(order)];
    let mut runs = 0usize;
    let start = Instant::now();
    while start.elapsed().as_millis() < 30 || runs < logs.len() {
        for log in logs {
            exp(order, std::hint::black_box(log), method, &mut out);
            std::hint::black_box(&out);
        }
        runs += logs.len();
    }
    start.elapsed().as_nanos() as f64 / runs as f64
}

pub fn run(args: ExpReportArgs) -> Result<()> {
    let orders = parse_orders(&args.orders)?;
    if args.spheres.is_empty() || args.configs == 0 {
        return Err(InputError("--spheres and --configs must not be empty or zero".into()).into());
    }
    let overlap = sh_exp::Overlap::parse(&args.overlap, args.merge_tolerance)
        .map_err(|e| InputError(format!("--overlap: {e}")))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let started = Instant::now();
    for &order in &orders {
        // Build the tables up front so their cost is not timed as exp.
        <f32 as HasTables>::tables(order);
    }
    println!(
        "tables for orders {orders:?} built in {:.0} ms",
        started.elapsed().as_secs_f64() * 1e3
    );

    let mut cells = Vec::new();
    let mut summary = Vec::new();
    // The random configurations per order (seeded per order), for the remedies table.
    let mut random_sets = Vec::new();
    for &order in &orders {
        let n = num_coeffs(order);
        // Per method: errors over every configuration of every sphere count.
        let mut all: Vec<(Vec<f64>, Vec<f64>)> = vec![(vec![], vec![]); ExpMethod::ALL.len()];
        let mut all_logs = Vec::new();
        let mut configurations = Vec::new();
        for &count in &args.spheres {
            let mut rng = SplitMix64::new(args.seed ^ ((order as u64) << 40) ^ count as u64);
            let mut logs32 = Vec::new();
            let mut errors: Vec<(Vec<f64>, Vec<f64>)> =
                vec![(vec![], vec![]); ExpMethod::ALL.len()];
            for _ in 0..args.configs {
                let spheres = configuration(&mut rng, count);
                let truth = union_visibility(order, [0.0; 3], &spheres);
                let spheres32: Vec<[f32; 4]> =
                    spheres.iter().map(|s| s.map(|v| v as f32)).collect();
                let mut log32 = vec![0f32; n];
                accumulate_log(order, [0.0; 3], &spheres32, overlap, &mut log32);
                let mut log64 = vec![0.0; n];
                accumulate_log(order, [0.0; 3], &spheres, overlap, &mut log64);
                let mut accurate = vec![0.0; n];
                exp(order, &log64, ExpMethod::Accurate, &mut accurate);
                for (k, method) in ExpMethod::ALL.iter().enumerate() {
                    let mut g = vec![0f32; n];
                    exp(order, &log32, *method, &mut g);
                    let g: Vec<f64> = g.iter().map(|&v| v as f64).collect();
                    errors[k].0.push(l2_distance(&g, &truth));
                    errors[k].1.push(l2_distance(&g, &accurate));
                }
                logs32.push(log32);
                configurations.push(spheres);
            }
            for (k, method) in ExpMethod::ALL.iter().enumerate() {
                let (t, a) = &errors[k];
                let ns = time_exp(order, &logs32, *method);
                cells.push(Cell::new(order, Some(count), *method, t, a, ns));
                all[k].0.extend(t);
                all[k].1.extend(a);
            }
            all_logs.extend(logs32);
        }
        for (k, method) in ExpMethod::ALL.iter().enumerate() {
            let (t, a) = &all[k];
            let ns = time_exp(order, &all_logs, *method);
            summary.push(Cell::new(order, None, *method, t, a, ns));
        }
        random_sets.push(configurations);
    }

    println!(
        "\nSH exp, f32 runtime path; L2 error of the visibility vector (the constant 1 has norm 3.545)"
    );
    println!(
        "configurations: {} per sphere count in {:?}, blockers above the receiver; overlap: {}\n",
        args.configs,
        args.spheres,
        overlap.name()
    );
    println!(
        "{:<9} {:>5} {:>12} {:>12} {:>14} {:>14} {:>12}",
        "method",
        "order",
        "mean L2 true",
        "max L2 true",
        "mean L2 accur",
        "max L2 accur",
        "ns per exp"
    );
    for c in &summary {
        let [mean_truth, max_truth, mean_accurate, max_accurate, ns] = c.measures();
        println!(
            "{:<9} {:>5} {mean_truth:>12.4} {max_truth:>12.4} {mean_accurate:>14.2e} {max_accurate:>14.2e} {ns:>12.1}",
            c.method.name(),
            c.order,
        );
    }
    write_csv(&args.out.join("exp_report.csv"), &cells)?;
    write_csv(&args.out.join("exp_summary.csv"), &summary)?;
    write_svg(&args.out.join("exp_error_vs_time.svg"), &summary)?;
    stiff_report(&orders, overlap, &args.out.join("exp_stiff.csv"))?;
    if !args.no_remedies {
        let crowd = |name: &str| {
            let case = sh_exp::stiff::stiff_cases()
                .into_iter()
                .find(|c| c.name == name)
                .expect("a stiff case of sh-exp");
            ConfigurationSet {
                name: name.to_string(),
                configurations: vec![case.spheres],
            }
        };
        // The remedies table runs order by order, each with that order's random set.
        for (&order, random) in orders.iter().zip(random_sets) {
            let sets = [
                ConfigurationSet {
                    name: "random".into(),
                    configurations: random,
                },
                crowd("scattered_400"),
                crowd("overlapping_300"),
            ];
            let path = args.out.join(format!("exp_remedies_order{order}.csv"));
            remedy_report(&[order], &sets, &path, order == orders[0])?;
        }
    }
    println!(
        "\nwrote {0}/exp_report.csv, exp_summary.csv, exp_error_vs_time.svg, exp_stiff.csv{1}",
        args.out.display(),
        if args.no_remedies {
            ""
        } else {
            ", exp_remedies_order*.csv"
        }
    );
    Ok(())
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

fn write_csv(path: &Path, cells: &[Cell]) -> Result<()> {
    let mut text = String::from(
        "method,order,spheres,mean_l2_truth,max_l2_truth,mean_l2_accurate,max_l2_accurate,ns_per_exp\n",
    );
    for c in cells {
        let spheres = c.spheres.map_or("all".to_string(), |s| s.to_string());
        let [mean_truth, max_truth, mean_accurate, max_accurate, ns] = c.measures();
        writeln!(
            text,
            "{},{},{spheres},{mean_truth:.6e},{max_truth:.6e},{mean_accurate:.6e},{max_accurate:.6e},{ns:.1}",
            c.method.name(),
            c.order,
        )?;
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Mean error against the truth over ns per exp, log-log, one point per method and order.
fn write_svg(path: &Path, cells: &[Cell]) -> Result<()> {
    let (w, h, margin) = (720.0, 480.0, 70.0);
    let lx = |v: f64| v.max(1e-12).log10();
    let (x0, x1) = bounds(cells.iter().map(|c| lx(c.ns_per_exp)));
    let (y0, y1) = bounds(cells.iter().map(|c| lx(c.mean_truth)));
    let px = |v: f64| margin + (lx(v) - x0) / (x1 - x0) * (w - 2.0 * margin);
    let py = |v: f64| h - margin - (lx(v) - y0) / (y1 - y0) * (h - 2.0 * margin);
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"15\">SH exp: mean L2 error against ground truth vs time (f32)</text>\n\
         <line x1=\"{margin}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/>\n\
         <line x1=\"{margin}\" y1=\"{margin}\" x2=\"{margin}\" y2=\"{}\" stroke=\"black\"/>\n\
         <text x=\"{}\" y=\"{}\" text-anchor=\"middle\">ns per exp (log)</text>\n\
         <text x=\"18\" y=\"{}\" transform=\"rotate(-90 18 {})\" text-anchor=\"middle\">mean L2 error (log)</text>\n",
        w / 2.0,
        h - margin,
        w - margin,
        h - margin,
        h - margin,
        w / 2.0,
        h - 25.0,
        h / 2.0,
        h / 2.0
    );
    // Ticks at 1, 2 and 5 times each power of ten inside the (log10) ranges.
    let ticks = |lo: f64, hi: f64| -> Vec<(f64, String)> {
        let mut out = Vec::new();
        for decade in (lo.floor() as i32)..=(hi.ceil() as i32) {
            for m in [1.0, 2.0, 5.0] {
                let v: f64 = m * 10f64.powi(decade);
                if v.log10() >= lo && v.log10() <= hi {
                    out.push((v, format!("{v}")));
                }
            }
        }
        out
    };
    for (v, label) in ticks(x0, x1) {
        let x = px(v);
        writeln!(
            svg,
            "<text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{label}</text>",
            h - margin + 16.0
        )?;
    }
    for (v, label) in ticks(y0, y1) {
        let y = py(v);
        writeln!(
            svg,
            "<text x=\"{}\" y=\"{y:.1}\" text-anchor=\"end\">{label}</text>",
            margin - 6.0
        )?;
    }
    let colors = ["#444444", "#1f77b4", "#d62728", "#2ca02c"];
    for (k, method) in ExpMethod::ALL.iter().enumerate() {
        writeln!(
            svg,
            "<text x=\"{}\" y=\"{}\" fill=\"{}\">{}</text>",
            w - margin - 60.0,
            margin + 16.0 * k as f64,
            colors[k],
            method.name()
        )?;
        for c in cells.iter().filter(|c| c.method == *method) {
            let (x, y) = (px(c.ns_per_exp), py(c.mean_truth));
            writeln!(
                svg,
                "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"{}\"/><text x=\"{:.1}\" y=\"{:.1}\" fill=\"{}\">{}</text>",
                colors[k],
                x + 6.0,
                y - 4.0,
                colors[k],
                c.order
            )?;
        }
    }
    svg.push_str("</svg>\n");
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}

fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if hi - lo < 1e-9 {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    }
}

/// The stiff cases: what each method measures on them (f64), the bounds live in the tests.
fn stiff_report(orders: &[usize], overlap: sh_exp::Overlap, path: &Path) -> Result<()> {
    let mut csv = String::from("case,order,method,min_visibility,max_visibility,l2_truth\n");
    println!(
        "\nstiff cases (f64): visibility range on a 32x64 grid and L2 error against the truth"
    );
    println!(
        "{:<18} {:>5} {:<9} {:>9} {:>9} {:>10}",
        "case", "order", "method", "min", "max", "L2 true"
    );
    for case in sh_exp::stiff::stiff_cases() {
        for &order in orders {
            let n = num_coeffs(order);
            let truth = union_visibility(order, [0.0; 3], &case.spheres);
            let mut log = vec![0.0; n];
            accumulate_log(order, [0.0; 3], &case.spheres, overlap, &mut log);
            for method in ExpMethod::ALL {
                let mut g = vec![0.0; n];
                exp(order, &log, method, &mut g);
                let (lo, hi) = value_range(order, &g);
                let err = l2_distance(&g, &truth);
                writeln!(
                    csv,
                    "{},{order},{},{lo:.6},{hi:.6},{err:.6e}",
                    case.name,
                    method.name()
                )?;
                if order == *orders.last().unwrap() {
                    println!(
                        "{:<18} {:>5} {:<9} {:>9.3} {:>9.3} {:>10.2e}",
                        case.name,
                        order,
                        method.name(),
                        lo,
                        hi,
                        err
                    );
                }
            }
        }
    }
    std::fs::write(path, csv).with_context(|| format!("writing {}", path.display()))
}
