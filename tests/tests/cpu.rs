//! The conformance suite on the CPU backend (the reference every other backend is compared
//! with).

conformance::backend_tests!(
    cpu,
    backend_cpu::CpuBackend::new(),
    [
        unoccluded_receiver_is_unshadowed,
        sphere_above_plane_matches_reference,
        skinned_limb_shadow_follows_its_bone,
        visibility_never_exceeds_one,
    ]
);
