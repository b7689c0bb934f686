//! The CPU lanes kernels that promise the scalar path's bits, held to it on whole frames:
//! scenes whose blockers are all occlusion fields (PSF: `multiply_fields` and `shade`; no
//! SHEXP, whose log sums run in another order on lanes), at every order the lanes run, the
//! visibility and the radiance of every vertex compared bit for bit between the scalar and
//! the vectorised CPU backends.

use conformance::scenes::{parse, slab_at, Edit, GROUND};
use runtime::FramePipeline;
use sh_exp::SQRT_4PI;

#[test]
fn psf_frames_on_lanes_are_the_scalar_frames_bit_for_bit() {
    // Every lanes build this CPU has, not only the one the backend would pick.
    let builds = conformance::lanes_backends();
    if builds.is_empty() {
        return;
    }
    let scalar = backend_cpu::CpuBackend::with_isa(sh_core::lanes::Isa::Scalar);
    // Three slabs turned about oblique axes (every entry of the band rotations in play)
    // whose fields overlap over the ground: receivers under two or three fields multiply
    // them in turn.
    let tile = |name: &str, x: f64, z: f64, turn: f64| {
        slab_at(name, x, z, turn).edit("rotate = [0, 0, 1,", "rotate = [1, 0.6, 0.3,")
    };
    let objects = format!(
        "{GROUND}{}{}{}",
        tile("a", -0.5, 0.9, 0.0),
        tile("b", 0.4, 1.3, 30.0),
        tile("c", 0.0, 0.6, 75.0)
    );
    for order in 2..=6 {
        let scene = parse(&format!("order = {order}\nframes = 1"), &objects);
        let frame = |backend: &backend_cpu::CpuBackend| {
            let pipeline = FramePipeline::new(backend, &scene).unwrap();
            pipeline.render(backend, &scene, 0).unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
            let visibility = pipeline.visibility(backend).unwrap();
            let radiance: Vec<f32> = pipeline
                .vertices(backend)
                .unwrap()
                .radiance
                .into_iter()
                .flatten()
                .collect();
            (bits(&visibility), bits(&radiance), visibility)
        };
        let (want_visibility, want_radiance, visibility) = frame(&scalar);
        // Not a vacuous comparison: the fields shadow part of the ground.
        let n = order * order;
        let shadowed = visibility
            .chunks_exact(n)
            .filter(|v| v[0] < 0.99 * SQRT_4PI as f32)
            .count();
        eprintln!(
            "order {order}: {shadowed} of {} vertices shadowed",
            visibility.len() / n
        );
        assert!(
            shadowed > 100,
            "order {order}: {shadowed} shadowed vertices"
        );
        for lanes in &builds {
            let isa = lanes.isa().name();
            let (got_visibility, got_radiance, _) = frame(lanes);
            assert!(
                got_visibility == want_visibility,
                "order {order}, {isa}: visibility differs from the scalar path"
            );
            assert!(
                got_radiance == want_radiance,
                "order {order}, {isa}: radiance differs from the scalar path"
            );
        }
    }
}
