//! Backends side by side (cpu, wgpu, vulkan): one default-scene frame, and the exp kernel by
//! method. The timed section ends with the backend's sync, so GPU work is
//! counted (`iter_custom`). A backend without an adapter is left out with a notice.

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use runtime::{Backend, Kernel, ShexpPipeline};
use sh_core::sampling::SplitMix64;
use sh_exp::methods::ExpMethod;

fn frame<B: Backend>(c: &mut Criterion, name: &str, backend: &B) {
    let scene = scene::default_scene();
    let pipeline = ShexpPipeline::new(backend, &scene).expect("pipeline");
    let mut group = c.benchmark_group("default_scene_frame");
    group.throughput(Throughput::Elements(pipeline.layout.vertices as u64));
    group.sample_size(10);
    group.bench_function(BenchmarkId::from_parameter(name), |b| {
        b.iter_custom(|iterations| {
            let start = Instant::now();
            for k in 0..iterations {
                pipeline
                    .render(backend, &scene, k as usize % scene.frames)
                    .expect("frame");
            }
            backend.sync().expect("sync");
            start.elapsed()
        })
    });
    group.finish();
}

fn exp<B: Backend>(c: &mut Criterion, name: &str, backend: &B) {
    const ITEMS: usize = 1 << 14;
    let order = 4u32;
    let n = (order * order) as usize;
    let mut rng = SplitMix64::new(9);
    let logs: Vec<f32> = (0..ITEMS * n)
        .map(|k| {
            if k % n == 0 {
                -2.0
            } else {
                rng.range(-0.6, 0.6) as f32
            }
        })
        .collect();
    let input = backend.create_buffer("log", ITEMS * n).unwrap();
    backend
        .write_buffer(&input, bytemuck::cast_slice(&logs))
        .unwrap();
    let output = backend.create_buffer("visibility", ITEMS * n).unwrap();
    let mut group = c.benchmark_group("exp_order4");
    group.throughput(Throughput::Elements(ITEMS as u64));
    group.sample_size(10);
    for method in [ExpMethod::Ol, ExpMethod::HYB, ExpMethod::PS] {
        let kernel = Kernel::Exp { order, method };
        backend.prepare(&kernel).unwrap();
        group.bench_function(BenchmarkId::new(name, method.name()), |b| {
            b.iter_custom(|iterations| {
                let start = Instant::now();
                for _ in 0..iterations {
                    backend
                        .dispatch(&kernel, &[&input, &output], ITEMS as u32)
                        .unwrap();
                }
                backend.sync().unwrap();
                start.elapsed()
            })
        });
    }
    group.finish();
}

fn backends(c: &mut Criterion) {
    let cpu = backend_cpu::CpuBackend::new();
    frame(c, "cpu", &cpu);
    exp(c, "cpu", &cpu);
    match backend_wgpu::WgpuBackend::new() {
        Ok(gpu) => {
            let name = format!("wgpu {}", gpu.adapter_info().device);
            frame(c, &name, &gpu);
            exp(c, &name, &gpu);
        }
        Err(e) => eprintln!("!!! wgpu left out of the benches: {e}"),
    }
    // Without the validation layer: it is a correctness tool, not part of a timing.
    match backend_vulkan::VulkanBackend::with_validation(false) {
        Ok(vulkan) => {
            let name = format!("vulkan {}", vulkan.adapter_info().device);
            frame(c, &name, &vulkan);
            exp(c, &name, &vulkan);
        }
        Err(e) => eprintln!("!!! vulkan left out of the benches: {e}"),
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = backends
}
criterion_main!(benches);
