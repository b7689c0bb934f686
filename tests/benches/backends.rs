//! Backends side by side: every kernel of the pipeline, the raster pass and a whole frame,
//! on every backend that opens (cpu, wgpu, vulkan), at three sizes of the default scene
//! (its ground at 64, 128 and 256 cells a side: 6.5k, 19k and 68k vertices; the walker,
//! crate, ring and lamp as in the scene, so every kernel runs with its real inputs).
//!
//! One criterion group per kernel (`exp` once per method), one id per backend and size
//! (`cpu/6515`): criterion's report then lists backends next to each other. Each dispatch
//! is replayed with the buffers a rendered frame left, exactly as `FramePipeline::render`
//! issues it (`FramePipeline::dispatches`); the timed section ends with the backend's sync,
//! so GPU work is counted (`iter_custom`). A backend without an adapter is left out with a
//! notice (benches measure; the conformance tests are where a missing adapter fails).

// criterion_group! defines a public function that cannot carry a doc comment.
#![allow(missing_docs)]

use std::time::{Duration, Instant};

use conformance::scenes::Edit;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use runtime::timing::Stage;
use runtime::{Backend, FramePipeline, Kernel};
use scene::Scene;
use sh_exp::methods::ExpMethod;

/// Ground cells a side of the three sizes.
const GROUND_CELLS: [usize; 3] = [64, 128, 256];

fn scenes() -> Vec<Scene> {
    GROUND_CELLS
        .iter()
        .map(|cells| {
            let text = scene::DEFAULT_SCENE_TOML.edit("cells = 64", &format!("cells = {cells}"));
            scene::parse(&text, "<bench scene>", std::path::Path::new(".")).expect("bench scene")
        })
        .collect()
}

/// One benchmark: its group, its id, and a run of `n` iterations ending in a sync.
struct Case<'a> {
    group: String,
    id: BenchmarkId,
    items: u64,
    run: Box<dyn Fn(u64) -> Duration + 'a>,
}

fn timed<'a, B: Backend>(
    backend: &'a B,
    work: impl Fn() + 'a,
) -> Box<dyn Fn(u64) -> Duration + 'a> {
    Box::new(move |iterations| {
        let start = Instant::now();
        for _ in 0..iterations {
            work();
        }
        backend.sync().expect("sync");
        start.elapsed()
    })
}

fn cases<'a, B: Backend>(
    name: &str,
    backend: &'a B,
    pipelines: &'a [(Scene, FramePipeline<B>)],
) -> Vec<Case<'a>> {
    let mut out = Vec::new();
    for (scene, pipeline) in pipelines {
        let size = pipeline.layout.vertices;
        // A rendered frame leaves every buffer as the next frame's kernels find it.
        pipeline.render(backend, scene, 0).expect("frame");
        for stage in Stage::ALL {
            for dispatch in pipeline.dispatches(stage).expect("dispatches") {
                let mut kernels = vec![*dispatch.kernel()];
                if let Kernel::Exp { order, .. } = *dispatch.kernel() {
                    kernels = [
                        ExpMethod::Ol,
                        ExpMethod::HYB,
                        ExpMethod::PS,
                        ExpMethod::Accurate,
                    ]
                    .into_iter()
                    .map(|method| Kernel::Exp { order, method })
                    .filter(|k| backend.supports(k))
                    .collect();
                }
                for kernel in kernels {
                    backend.prepare(&kernel).expect("prepare");
                    let group = match kernel {
                        Kernel::Exp { method, .. } => format!("exp_{}", method.name()),
                        _ => kernel.name().to_string(),
                    };
                    let launch = dispatch.with_kernel(kernel).expect("same bindings");
                    out.push(Case {
                        group,
                        id: BenchmarkId::new(name, size),
                        items: launch.items() as u64,
                        run: timed(backend, move || {
                            backend.dispatch(&launch).expect("dispatch")
                        }),
                    });
                }
            }
        }
        out.push(Case {
            group: "raster".into(),
            id: BenchmarkId::new(name, size),
            items: pipeline.layout.triangles as u64,
            run: timed(backend, move || {
                pipeline.raster(backend, scene).expect("raster");
            }),
        });
        out.push(Case {
            group: "frame".into(),
            id: BenchmarkId::new(name, size),
            items: size as u64,
            run: timed(backend, move || {
                pipeline.render(backend, scene, 0).expect("frame");
            }),
        });
    }
    out
}

fn pipelines<B: Backend>(backend: &B) -> Vec<(Scene, FramePipeline<B>)> {
    scenes()
        .into_iter()
        .map(|scene| {
            let pipeline = FramePipeline::new(backend, &scene).expect("pipeline");
            (scene, pipeline)
        })
        .collect()
}

/// `backend-device` (first word of the device name), after printing the adapter in full.
fn id(backend: &str, info: &runtime::AdapterInfo) -> String {
    eprintln!("{backend}: {info:?}");
    let device = info.device.split_whitespace().next().unwrap_or("unknown");
    format!("{backend}-{device}")
}

fn backends(c: &mut Criterion) {
    let cpu = backend_cpu::CpuBackend::new();
    let cpu_pipelines = pipelines(&cpu);
    let wgpu = backend_wgpu::WgpuBackend::new()
        .map_err(|e| eprintln!("!!! wgpu left out of the benches: {e}"))
        .ok();
    let wgpu_pipelines = wgpu.as_ref().map(pipelines);
    // Without the validation layer: it is a correctness tool, not part of a timing.
    let vulkan = backend_vulkan::VulkanBackend::with_validation(false)
        .map_err(|e| eprintln!("!!! vulkan left out of the benches: {e}"))
        .ok();
    let vulkan_pipelines = vulkan.as_ref().map(pipelines);

    let mut all = cases("cpu", &cpu, &cpu_pipelines);
    if let (Some(gpu), Some(p)) = (&wgpu, &wgpu_pipelines) {
        all.extend(cases(&id("wgpu", &gpu.adapter_info()), gpu, p));
    }
    if let (Some(gpu), Some(p)) = (&vulkan, &vulkan_pipelines) {
        all.extend(cases(&id("vulkan", &gpu.adapter_info()), gpu, p));
    }

    let mut groups: Vec<String> = Vec::new();
    for case in &all {
        if !groups.contains(&case.group) {
            groups.push(case.group.clone());
        }
    }
    for name in groups {
        let mut group = c.benchmark_group(&name);
        group.sample_size(10);
        for case in all.iter().filter(|case| case.group == name) {
            group.throughput(Throughput::Elements(case.items));
            group.bench_function(case.id.clone(), |b| b.iter_custom(|n| (case.run)(n)));
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .measurement_time(Duration::from_millis(1500))
        .warm_up_time(Duration::from_millis(500));
    targets = backends
}
criterion_main!(benches);
