//! `prt report isa`: the CPU backend's instruction sets side by side on one scene, in one
//! process, frame for frame in turn (issue 19).
//!
//! Why in one process and in turn: the VMs this project is measured on drift by 1.5-2x over
//! seconds, so two runs one after the other compare the moments more than the builds. Here
//! every round renders the same frame once on each instruction set, so a slow spell slows
//! them all alike; the report gives each stage's fastest and median round and the median's
//! ratio to the first set's. The frames' radiance is compared too: sets that must agree bit
//! for bit (the lanes builds among themselves) are checked, not assumed.

use anyhow::{Context, Result};
use clap::Args;
use runtime::timing::{Stage, StageTimes};
use runtime::{Backend, FramePipeline};
use sh_core::lanes::Isa;

use crate::scene_input::{check_frame, load_scene_with, SceneArgs, ShadowArgs};
use crate::InputError;

#[derive(Args)]
pub struct IsaReportArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub shadow: ShadowArgs,
    /// The frame rendered in every round.
    #[arg(long, default_value_t = 0)]
    pub frame: usize,
    /// Timed rounds (each renders the frame once per instruction set, after one warm-up).
    #[arg(long, default_value_t = 20)]
    pub rounds: usize,
    /// Instruction sets to compare (default: every one this CPU has with lanes; `scalar`
    /// may be added, the reference path, slow on large scenes).
    #[arg(long, value_delimiter = ',')]
    pub isa: Option<Vec<String>>,
}

pub fn run(args: IsaReportArgs) -> Result<()> {
    let scene = load_scene_with(&args.scene, args.shadow.order, args.shadow.method)?;
    check_frame(&scene, args.frame)?;
    if !(1..=10_000).contains(&args.rounds) {
        return Err(InputError("--rounds must be in 1..=10000".into()).into());
    }
    let sets: Vec<Isa> = match &args.isa {
        None => Isa::available_lanes().collect(),
        Some(names) => names
            .iter()
            .map(|name| match Isa::parse(name) {
                Some(isa) if isa.available() => Ok(isa),
                Some(_) => Err(InputError(format!(
                    "--isa {name}: this CPU does not have it"
                ))),
                None => Err(InputError(format!(
                    "--isa {name}: one of {}",
                    Isa::ALL.map(Isa::name).join(", ")
                ))),
            })
            .collect::<Result<_, _>>()?,
    };
    if sets.is_empty() {
        return Err(InputError(
            "no instruction set with lanes on this CPU: name some with --isa".into(),
        )
        .into());
    }
    let backends: Vec<backend_cpu::CpuBackend> = sets
        .iter()
        .map(|&isa| backend_cpu::CpuBackend::with_isa(isa))
        .collect();
    let pipelines = backends
        .iter()
        .map(|backend| FramePipeline::new(backend, &scene))
        .collect::<Result<Vec<_>, _>>()
        .context("setting up the pipelines")?;
    let mut rounds: Vec<Vec<StageTimes>> = vec![Vec::new(); sets.len()];
    for round in 0..=args.rounds {
        for ((pipeline, backend), times) in pipelines.iter().zip(&backends).zip(&mut rounds) {
            let result = pipeline.render(backend, &scene, args.frame)?;
            // Round 0 warms up (first touch of every buffer, the tables).
            if round > 0 {
                times.push(result.times);
            }
        }
    }
    println!(
        "{} rounds of frame {} at order {} on {}; ms per stage: fastest / median (median against {})",
        args.rounds,
        args.frame,
        scene.order,
        backends[0].adapter_info().device,
        sets[0].name()
    );
    let summary = |times: &[StageTimes], stage: Option<Stage>| -> (f64, f64) {
        let mut ms: Vec<f64> = times
            .iter()
            .map(|t| 1e3 * stage.map_or_else(|| t.total(), |s| t[s]))
            .collect();
        ms.sort_by(f64::total_cmp);
        (ms[0], ms[ms.len() / 2])
    };
    print!("{:<15}", "stage");
    for isa in &sets {
        print!(" {:>26}", isa.name());
    }
    println!();
    let stages = Stage::ALL.map(Some).into_iter().chain([None]);
    for stage in stages {
        let cells: Vec<(f64, f64)> = rounds.iter().map(|t| summary(t, stage)).collect();
        if cells.iter().all(|&(_, median)| median == 0.0) {
            continue;
        }
        print!("{:<15}", stage.map_or("total", Stage::name));
        let base = cells[0].1;
        for &(fastest, median) in &cells {
            let ratio = if base > 0.0 { median / base } else { 1.0 };
            print!(" {fastest:>9.3} / {median:>9.3} ({ratio:.2}x)");
        }
        println!();
    }
    // The frames themselves: the radiance of every vertex against the first set's.
    let first = pipelines[0].vertices(&backends[0])?.radiance;
    for ((pipeline, backend), isa) in pipelines.iter().zip(&backends).zip(&sets).skip(1) {
        let radiance = pipeline.vertices(backend)?.radiance;
        let (differing, largest) = radiance.iter().flatten().zip(first.iter().flatten()).fold(
            (0usize, 0.0f32),
            |(differing, largest), (a, b)| {
                let differs = usize::from(a.to_bits() != b.to_bits());
                (differing + differs, largest.max((a - b).abs()))
            },
        );
        println!(
            "radiance on {} against {}: {differing} of {} channels differ in their bits, largest difference {largest:.3e}",
            isa.name(),
            sets[0].name(),
            3 * radiance.len()
        );
        let lanes_pair = isa.has_lanes() && sets[0].has_lanes();
        if lanes_pair && differing != 0 {
            anyhow::bail!(
                "the {} and {} builds of the same lanes code gave different frames",
                isa.name(),
                sets[0].name()
            );
        }
    }
    Ok(())
}
