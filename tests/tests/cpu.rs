//! The conformance suite on the CPU backend (the reference every other backend is compared
//! with): the physical test bodies on the scalar path and on the best instruction set this
//! CPU has, and the cross-backend comparisons of that vectorised build with the scalar one.

conformance::physical_backend_tests!(
    cpu,
    Some(backend_cpu::CpuBackend::with_isa(
        sh_core::lanes::Isa::Scalar
    ))
);

conformance::physical_backend_tests!(
    cpu_lanes,
    conformance::lanes_backend(),
    after = conformance::nothing_after,
    extra = [
        stiff_cases_match_cpu,
        methods_and_orders_match_cpu,
        psf_and_mixed_match_cpu,
        default_scene_matches_cpu,
    ]
);
