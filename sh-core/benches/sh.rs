//! criterion benches of sh-core's kernels (f32, the runtime precision), one group per kernel
//! and one id per variant and order.
//!
//! `cargo bench -p sh-core --bench sh`

// criterion_group! defines a public function that cannot carry a doc comment.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sh_core::lanes::{Isa, LaneBasis, Lanes};
use sh_core::{eval, eval_recurrence, num_coeffs, product, product_sparse, square, Rotation};
use std::hint::black_box;
use std::time::Duration;

fn coeffs(n: usize, seed: f32) -> Vec<f32> {
    (0..n).map(|i| ((i as f32 + seed) * 0.7).sin()).collect()
}

fn bench_eval(c: &mut Criterion) {
    let mut group = c.benchmark_group("eval");
    let dir = [0.48f32, -0.6, 0.64];
    for order in 1..=8 {
        let mut out = vec![0f32; num_coeffs(order)];
        group.bench_with_input(BenchmarkId::new("generated", order), &order, |b, &order| {
            b.iter(|| eval(order, black_box(dir), black_box(&mut out)))
        });
        let dirs: Vec<[f32; 3]> = (0..256)
            .map(|i| {
                let (t, z) = (i as f32 * 0.37, (i as f32 * 0.11).sin());
                let s = (1.0 - z * z).sqrt();
                [s * t.cos(), s * t.sin(), z]
            })
            .collect();
        let mut rows = vec![0f32; 256 * num_coeffs(order)];
        group.bench_with_input(
            BenchmarkId::new("batch-per-direction", order),
            &order,
            |b, &order| {
                // One criterion iteration = one direction: time `iters` batches, divide by 256.
                b.iter_custom(|iters| {
                    let start = std::time::Instant::now();
                    for _ in 0..iters {
                        sh_core::eval_batch(order, black_box(&dirs), black_box(&mut rows));
                    }
                    start.elapsed() / 256
                })
            },
        );
        group.bench_with_input(
            BenchmarkId::new("batch-lanes-per-direction", order),
            &order,
            |b, &order| {
                let isa = Isa::active();
                b.iter_custom(|iters| {
                    let start = std::time::Instant::now();
                    for _ in 0..iters {
                        sh_core::eval_batch_f32(isa, order, black_box(&dirs), black_box(&mut rows));
                    }
                    start.elapsed() / 256
                })
            },
        );
        group.bench_with_input(
            BenchmarkId::new("recurrence", order),
            &order,
            |b, &order| b.iter(|| eval_recurrence(order, black_box(dir), black_box(&mut out))),
        );
    }
    group.finish();
}

fn bench_rotate(c: &mut Criterion) {
    let mut group = c.benchmark_group("rotate");
    let q = [0.3f32, -0.5, 0.2, 0.787];
    let len = q.iter().map(|v| v * v).sum::<f32>().sqrt();
    let q = q.map(|v| v / len);
    for order in 2..=8 {
        let f = coeffs(num_coeffs(order), 1.0);
        let mut out = vec![0f32; num_coeffs(order)];
        let r = Rotation::from_quaternion(order, q).unwrap();
        let matrix = sh_core::rotation::quaternion_matrix(q);
        // Build the band matrices from a 3x3 matrix and apply once: what XMSHRotate does.
        group.bench_with_input(
            BenchmarkId::new("build+apply", order),
            &order,
            |b, &order| {
                b.iter(|| {
                    let r = Rotation::from_matrix_unchecked(order, black_box(matrix));
                    r.apply(black_box(&f), black_box(&mut out));
                })
            },
        );
        // One rotation applied once without band matrices (z-y-z turns), as XMSHRotate.
        group.bench_with_input(BenchmarkId::new("once", order), &order, |b, &order| {
            b.iter(|| {
                sh_core::rotate_once(order, black_box(matrix), black_box(&f), black_box(&mut out))
            })
        });
        // The same at this CPU's best (the recurrence in AVX-512 registers, fused).
        group.bench_with_input(
            BenchmarkId::new("single-f32", order),
            &order,
            |b, &order| {
                b.iter(|| {
                    sh_core::rotate_once_f32(
                        order,
                        black_box(matrix),
                        black_box(&f),
                        black_box(&mut out),
                    )
                })
            },
        );
        // 256 vectors, each by its own rotation (the peers' workload): one criterion
        // iteration = one rotation.
        let mats: Vec<[[f32; 3]; 3]> = (0..256)
            .map(|i| {
                let t = i as f32 * 0.37;
                let q = [
                    t.sin() * 0.6,
                    (t * 1.3).cos() * 0.5,
                    (t * 0.7).sin() * 0.4,
                    0.5,
                ];
                let len = q.iter().map(|v| v * v).sum::<f32>().sqrt();
                sh_core::rotation::quaternion_matrix(q.map(|v| v / len))
            })
            .collect();
        let inputs = coeffs(256 * num_coeffs(order), 3.0);
        let mut outputs = vec![0f32; inputs.len()];
        for (name, isa) in [
            ("once-batch-per-rotation", Isa::Scalar),
            ("once-batch-lanes-per-rotation", Isa::active()),
        ] {
            group.bench_with_input(BenchmarkId::new(name, order), &order, |b, &order| {
                b.iter_custom(|iters| {
                    let start = std::time::Instant::now();
                    for _ in 0..iters {
                        sh_core::rotate_once_batch_f32(
                            isa,
                            order,
                            black_box(&mats),
                            black_box(&inputs),
                            black_box(&mut outputs),
                        );
                    }
                    start.elapsed() / 256
                })
            });
        }
        // The peers' workload call by call: 256 single calls, each its own rotation and input.
        group.bench_with_input(
            BenchmarkId::new("single-f32-256-per-rotation", order),
            &order,
            |b, &order| {
                let n = num_coeffs(order);
                b.iter_custom(|iters| {
                    let start = std::time::Instant::now();
                    for _ in 0..iters {
                        for ((m, f), out) in mats
                            .iter()
                            .zip(inputs.chunks_exact(n))
                            .zip(outputs.chunks_exact_mut(n))
                        {
                            sh_core::rotate_once_f32(order, black_box(*m), black_box(f), out);
                        }
                        black_box(&mut outputs);
                    }
                    start.elapsed() / 256
                })
            },
        );
        let mut reused = r.clone();
        group.bench_with_input(BenchmarkId::new("rebuild+apply", order), &order, |b, _| {
            b.iter(|| {
                reused.rebuild_unchecked(black_box(matrix));
                reused.apply(black_box(&f), black_box(&mut out));
            })
        });
        group.bench_with_input(BenchmarkId::new("apply", order), &order, |b, _| {
            b.iter(|| r.apply(black_box(&f), black_box(&mut out)))
        });
        group.bench_with_input(BenchmarkId::new("z-axis", order), &order, |b, &order| {
            b.iter(|| {
                sh_core::rotate_z(order, black_box(0.7f32), black_box(&f), black_box(&mut out))
            })
        });
    }
    group.finish();
}

fn bench_product(c: &mut Criterion) {
    let mut group = c.benchmark_group("product");
    for order in 2..=8 {
        let (a, b) = (
            coeffs(num_coeffs(order), 1.0),
            coeffs(num_coeffs(order), 2.0),
        );
        let mut out = vec![0f32; num_coeffs(order)];
        group.bench_with_input(
            BenchmarkId::new("dispatch", order),
            &order,
            |bench, &order| {
                bench.iter(|| product(order, black_box(&a), black_box(&b), black_box(&mut out)))
            },
        );
        // One product per call at this CPU's best (quadrature in registers, fused).
        group.bench_with_input(
            BenchmarkId::new("single-f32", order),
            &order,
            |bench, &order| {
                bench.iter(|| {
                    sh_core::product_f32(order, black_box(&a), black_box(&b), black_box(&mut out))
                })
            },
        );
        // The peers' workload: 256 single calls, each on its own pair of inputs.
        let (many_a, many_b) = (
            coeffs(256 * num_coeffs(order), 3.0),
            coeffs(256 * num_coeffs(order), 4.0),
        );
        let mut many_out = vec![0f32; many_a.len()];
        for (name, fast) in [
            ("dispatch-256-per-product", false),
            ("single-f32-256-per-product", true),
        ] {
            group.bench_with_input(BenchmarkId::new(name, order), &order, |bench, &order| {
                let n = num_coeffs(order);
                bench.iter_custom(|iters| {
                    let start = std::time::Instant::now();
                    for _ in 0..iters {
                        for ((a, b), out) in many_a
                            .chunks_exact(n)
                            .zip(many_b.chunks_exact(n))
                            .zip(many_out.chunks_exact_mut(n))
                        {
                            if fast {
                                sh_core::product_f32(order, black_box(a), black_box(b), out);
                            } else {
                                product(order, black_box(a), black_box(b), out);
                            }
                        }
                        black_box(&mut many_out);
                    }
                    start.elapsed() / 256
                })
            });
        }
        group.bench_with_input(
            BenchmarkId::new("sparse", order),
            &order,
            |bench, &order| {
                bench.iter(|| {
                    product_sparse(order, black_box(&a), black_box(&b), black_box(&mut out))
                })
            },
        );
    }
    group.finish();
}

fn bench_product_lanes<const COEFFS: usize>(c: &mut Criterion) {
    let Some(avx2) = sh_core::avx2::Avx2::detect() else {
        eprintln!("!!! product/lanes8 left out: this CPU has no AVX2");
        return;
    };
    let order = (COEFFS as f64).sqrt() as usize;
    let lanes = |seed: f32| -> [Lanes<8>; COEFFS] {
        std::array::from_fn(|i| Lanes::from_fn(|l| ((i as f32 + seed + l as f32) * 0.7).sin()))
    };
    let (a, b) = (lanes(1.0), lanes(2.0));
    let mut out = [Lanes::splat(0.0); COEFFS];
    let mut group = c.benchmark_group("product");
    group.throughput(criterion::Throughput::Elements(8));
    group.bench_with_input(BenchmarkId::new("lanes8", order), &order, |bench, _| {
        bench.iter(|| avx2.product(black_box(&a), black_box(&b), black_box(&mut out)))
    });
    group.finish();
}

fn bench_products_lanes(c: &mut Criterion) {
    bench_product_lanes::<9>(c);
    bench_product_lanes::<16>(c);
    bench_product_lanes::<25>(c);
    bench_product_lanes::<36>(c);
}

fn bench_square(c: &mut Criterion) {
    let mut group = c.benchmark_group("square");
    for order in 2..=8 {
        let a = coeffs(num_coeffs(order), 1.0);
        let mut out = vec![0f32; num_coeffs(order)];
        group.bench_with_input(
            BenchmarkId::new("dispatch", order),
            &order,
            |bench, &order| bench.iter(|| square(order, black_box(&a), black_box(&mut out))),
        );
        group.bench_with_input(
            BenchmarkId::new("sparse", order),
            &order,
            |bench, &order| {
                bench.iter(|| {
                    product_sparse(order, black_box(&a), black_box(&a), black_box(&mut out))
                })
            },
        );
    }
    group.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
}

criterion_group! { name = benches; config = config(); targets = bench_eval, bench_rotate, bench_product, bench_products_lanes, bench_square }
criterion_main!(benches);
