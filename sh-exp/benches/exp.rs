//! criterion benches of SHEXP (f32): exp by each method and order, and log accumulation.
//!
//! `cargo bench -p sh-exp --bench exp`

// criterion_group! defines a public function that cannot carry a doc comment.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sh_core::sampling::SplitMix64;
use sh_exp::{accumulate_log, exp, ExpMethod, HasTables, Overlap};
use std::hint::black_box;
use std::time::Duration;

/// 16 spheres above a receiver at the origin.
fn spheres(seed: u64) -> Vec<[f32; 4]> {
    let mut rng = SplitMix64::new(seed);
    (0..16)
        .map(|_| {
            let mut d = rng.direction();
            d[2] = d[2].abs();
            let dist = rng.range(1.2, 6.0);
            [d[0] * dist, d[1] * dist, d[2] * dist, rng.range(0.1, 0.8)].map(|v| v as f32)
        })
        .collect()
}

fn bench_exp(c: &mut Criterion) {
    let mut group = c.benchmark_group("exp");
    for order in 2..=6 {
        <f32 as HasTables>::tables(order);
        let mut log = vec![0f32; order * order];
        accumulate_log(
            order,
            [0.0; 3],
            &spheres(order as u64),
            Overlap::DEFAULT,
            &mut log,
        );
        let mut out = vec![0f32; order * order];
        for method in ExpMethod::ALL {
            group.bench_with_input(
                BenchmarkId::new(method.name(), order),
                &order,
                |b, &order| b.iter(|| exp(order, black_box(&log), method, black_box(&mut out))),
            );
        }
    }
    group.finish();
}

fn bench_accumulate(c: &mut Criterion) {
    let mut group = c.benchmark_group("accumulate_log_16_spheres");
    for order in 2..=6 {
        <f32 as HasTables>::tables(order);
        let blockers = spheres(7);
        let mut log = vec![0f32; order * order];
        // The overlap list's cost against the plain sum of logs.
        for overlap in [Overlap::Sum, Overlap::DEFAULT] {
            let id = BenchmarkId::new(format!("cpu_{}", overlap.name()), order);
            group.bench_with_input(id, &order, |b, &order| {
                b.iter(|| {
                    accumulate_log(
                        order,
                        black_box([0.0; 3]),
                        black_box(&blockers),
                        overlap,
                        &mut log,
                    )
                })
            });
        }
    }
    group.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
}

criterion_group! { name = benches; config = config(); targets = bench_exp, bench_accumulate }
criterion_main!(benches);
