//! Occlusion rays per second (`cargo bench -p field-bake --bench rays`): the bunny the
//! repository ships (`assets/meshes/bunny.obj`); rays from every vertex along 256
//! Fibonacci directions, on all cores.

// criterion_group! defines a public function that cannot carry a doc comment.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use field_bake::rays::{fibonacci_sphere, RayScene};
use rayon::prelude::*;
use sphere_fit::Mesh;
use std::path::Path;
use std::time::Duration;

fn bench_occlusion(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/meshes/bunny.obj");
    let (mesh, _) = Mesh::load_obj(&path).expect("the bunny ships in assets/meshes");
    let scene = RayScene::new(&mesh);
    let normals = mesh.vertex_normals();
    let directions = fibonacci_sphere(256);
    let diagonal = mesh.bounds().map(|(lo, hi)| (hi - lo).length()).unwrap();
    let origins: Vec<_> = mesh
        .positions
        .iter()
        .zip(&normals)
        .map(|(p, n)| *p + *n * 1e-4 * diagonal)
        .collect();
    let rays = (origins.len() * directions.len()) as u64;
    let mut group = c.benchmark_group("occlusion_rays");
    group.throughput(Throughput::Elements(rays));
    group.bench_with_input(BenchmarkId::new("bvh8", "bunny"), &(), |b, _| {
        b.iter(|| {
            origins
                .par_iter()
                .map(|o| {
                    directions
                        .iter()
                        .filter(|d| scene.occluded(*o, **d, f64::INFINITY))
                        .count()
                })
                .sum::<usize>()
        })
    });
    group.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .sample_size(20)
}

criterion_group! { name = benches; config = config(); targets = bench_occlusion }
criterion_main!(benches);
