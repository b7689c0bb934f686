//! The CPU raster pass on a mesh finer than the pixels: a 1000 x 1000-vertex plane (2M
//! triangles) seen in perspective over 320 x 180 pixels at 4 samples, the raster of
//! `prt bench`'s 1M-receiver cell (`assets/scenes/bench/plane_1m.toml`). Most of its
//! triangles cover no sample, so it times what a pass spends per triangle (projection,
//! binning, the box and sample tests) where `cargo bench -p conformance --bench backends --
//! raster/cpu/` times the default scene's pixels. One id per instruction set.

// criterion_group! defines a public function that cannot carry a doc comment.
#![allow(missing_docs)]

use std::time::Duration;

use backend_cpu::raster::{render, Frame, Vertices};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sh_core::lanes::Isa;

/// Vertices a side of the plane.
const SIDE: usize = 1000;

/// The plane's positions (4 m square, z = 0), a colour per vertex, and its triangles.
#[allow(clippy::type_complexity)]
fn plane() -> (Vec<[f32; 4]>, Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let cells = SIDE - 1;
    let at = |i: usize| i as f32 / cells as f32 * 4.0 - 2.0;
    let mut positions = Vec::with_capacity(SIDE * SIDE);
    let mut colors = Vec::with_capacity(SIDE * SIDE);
    for j in 0..SIDE {
        for i in 0..SIDE {
            positions.push([at(i), at(j), 0.0, 1.0]);
            colors.push([0.5, (at(i) + 2.0) / 4.0, (at(j) + 2.0) / 4.0]);
        }
    }
    let mut triangles = Vec::with_capacity(2 * cells * cells);
    for j in 0..cells {
        for i in 0..cells {
            let a = (j * SIDE + i) as u32;
            let (right, up) = (a + 1, a + SIDE as u32);
            triangles.push([a, right, up + 1]);
            triangles.push([a, up + 1, up]);
        }
    }
    (positions, colors, triangles)
}

fn raster(c: &mut Criterion) {
    let (positions, colors, triangles) = plane();
    // Column-major: the plane tilted away from the camera, in front of it (w > 0).
    let view_projection: [f32; 16] = [
        0.5, 0.0, 0.0, 0.0, //
        0.0, 0.6, 0.3, 0.3, //
        0.0, 0.3, -0.1, -0.1, //
        0.0, 0.0, 1.5, 1.6,
    ];
    let mut group = c.benchmark_group("raster_fine_mesh");
    group.sample_size(20);
    group.throughput(Throughput::Elements(triangles.len() as u64));
    for isa in [Isa::Scalar, Isa::active()] {
        let mut frame = Frame::new(320, 180, 4, [0.0; 3]).on(isa);
        group.bench_function(BenchmarkId::new(isa.name(), triangles.len()), |b| {
            b.iter(|| {
                render(
                    &mut frame,
                    (320, 180, 4),
                    [0.1, 0.2, 0.3],
                    Vertices::Transformed {
                        positions: &positions,
                        view_projection: &view_projection,
                    },
                    &colors,
                    &triangles,
                )
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));
    targets = raster
}
criterion_main!(benches);
