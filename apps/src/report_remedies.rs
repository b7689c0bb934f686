//! `prt report exp`, second part: the remedies for SHEXP's blow-up on crowded spheres, each
//! measured against the exact union of caps (issue 16).
//!
//! A candidate is a sphere log table (the projected log, the ringing-free bounded log, or the
//! projected log under a Hanning window) and an overlap treatment (`sum`, `contained`, or
//! `merge` at a tolerance). Each runs in f64 with an OL table fitted to its own logs, over the
//! random configurations of the first part and the two crowds of the stiff suite.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use sh_core::num_coeffs;
use sh_core::window::Window;
use sh_exp::spheres::accumulate_log_with;
use sh_exp::stiff::l2_distance;
use sh_exp::tables::{OlTable, SphereLogTable};
use sh_exp::{exp_with, union_visibility, ExpMethod, Overlap, SQRT_4PI};

/// Which zonal log a candidate gives each sphere.
#[derive(Clone, Copy, PartialEq)]
enum LogKind {
    Projected,
    Bounded,
    /// Hanning window of width `2 n` on each band.
    Hanning,
}

impl LogKind {
    fn name(self) -> &'static str {
        match self {
            LogKind::Projected => "projected",
            LogKind::Bounded => "bounded",
            LogKind::Hanning => "hanning",
        }
    }

    fn table(self, order: usize) -> SphereLogTable<f64> {
        match self {
            LogKind::Projected => SphereLogTable::build(order),
            LogKind::Bounded => sh_exp::bounded::bounded_table(order),
            LogKind::Hanning => {
                let mut table = SphereLogTable::build(order);
                let factors = Window::Hanning.band_factors(order, 2.0 * order as f64);
                for row in table.values.chunks_mut(order) {
                    row.iter_mut().zip(&factors).for_each(|(v, f)| *v *= f);
                }
                table
            }
        }
    }
}

const CANDIDATES: [(LogKind, Overlap); 9] = [
    (LogKind::Projected, Overlap::Sum),
    (LogKind::Projected, Overlap::Contained),
    (LogKind::Projected, Overlap::Merge { tolerance: 0.05 }),
    (LogKind::Projected, Overlap::DEFAULT),
    (LogKind::Projected, Overlap::Merge { tolerance: 0.2 }),
    (LogKind::Bounded, Overlap::Sum),
    (LogKind::Bounded, Overlap::DEFAULT),
    (LogKind::Hanning, Overlap::Sum),
    (LogKind::Hanning, Overlap::DEFAULT),
];

fn overlap_label(overlap: Overlap) -> String {
    match overlap {
        Overlap::Merge { tolerance } => format!("merge {tolerance}"),
        other => other.name().to_string(),
    }
}

/// A named set of configurations (receiver at the origin).
pub struct ConfigurationSet {
    /// Short name (a CSV key).
    pub name: String,
    /// The configurations.
    pub configurations: Vec<Vec<[f64; 4]>>,
}

/// Measures every candidate at every order over `sets`; prints the HYB and accurate columns,
/// writes every method to `path`.
pub fn remedy_report(
    orders: &[usize],
    sets: &[ConfigurationSet],
    path: &Path,
    heading: bool,
) -> Result<()> {
    let mut csv = String::from(
        "log,overlap,order,set,method,mean_l2_truth,max_l2_truth,max_mean_visibility\n",
    );
    if heading {
        println!(
            "\nremedies for crowded spheres (f64, each candidate with its own OL table): mean L2 \
             error against the exact union of caps, and the largest mean visibility (<= 1 for a \
             visibility)"
        );
        print!("{:<10} {:<11} {:>5}", "log", "overlap", "order");
        for set in sets {
            print!(" {:>18}", format!("{} hyb", set.name));
        }
        println!(" {:>12} {:>9}", "random acc", "max mean");
    }
    for &order in orders {
        let n = num_coeffs(order);
        let truths: Vec<Vec<Vec<f64>>> = sets
            .iter()
            .map(|set| {
                set.configurations
                    .iter()
                    .map(|c| union_visibility(order, [0.0; 3], c))
                    .collect()
            })
            .collect();
        let mut tables: Vec<(LogKind, SphereLogTable<f64>, OlTable<f64>)> = Vec::new();
        for (kind, overlap) in CANDIDATES {
            if !tables.iter().any(|(k, ..)| *k == kind) {
                let table = kind.table(order);
                let ol = OlTable::build(order, &table);
                tables.push((kind, table, ol));
            }
            let (_, table, ol) = tables.iter().find(|(k, ..)| *k == kind).unwrap();
            print!(
                "{:<10} {:<11} {:>5}",
                kind.name(),
                overlap_label(overlap),
                order
            );
            let mut highest_mean = f64::MIN;
            let mut random_accurate = f64::NAN;
            for (set, set_truths) in sets.iter().zip(&truths) {
                let mut hyb = f64::NAN;
                for method in ExpMethod::ALL {
                    let mut errors = Vec::new();
                    let mut method_highest = f64::MIN;
                    for (spheres, truth) in set.configurations.iter().zip(set_truths) {
                        let mut log = vec![0.0; n];
                        accumulate_log_with(order, table, [0.0; 3], spheres, overlap, &mut log);
                        let mut g = vec![0.0; n];
                        exp_with(order, &log, method, ol, &mut g);
                        method_highest = method_highest.max(g[0] / SQRT_4PI);
                        errors.push(l2_distance(&g, truth));
                    }
                    highest_mean = highest_mean.max(method_highest);
                    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
                    let max = errors.iter().copied().fold(0.0, f64::max);
                    writeln!(
                        csv,
                        "{},{},{order},{},{},{mean:.6e},{max:.6e},{method_highest:.6}",
                        kind.name(),
                        overlap_label(overlap),
                        set.name,
                        method.name()
                    )?;
                    if method == ExpMethod::HYB {
                        hyb = mean;
                    }
                    if method == ExpMethod::Accurate && set.name == "random" {
                        random_accurate = mean;
                    }
                }
                print!(" {hyb:>18.4}");
            }
            println!(" {random_accurate:>12.4} {highest_mean:>9.3}");
        }
    }
    std::fs::write(path, csv).with_context(|| format!("writing {}", path.display()))
}
