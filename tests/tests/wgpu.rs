//! The conformance suite on the wgpu backend: the physical checks, and every cross-backend
//! case against the CPU reference. Fails without a Vulkan adapter unless
//! `PRT_ALLOW_NO_ADAPTER=1` (then each test prints a loud notice).

fn backend() -> Option<backend_wgpu::WgpuBackend> {
    conformance::gpu_backend("wgpu", backend_wgpu::WgpuBackend::new)
}

conformance::backend_tests!(
    wgpu,
    super::backend(),
    [
        unoccluded_receiver_is_unshadowed,
        sphere_above_plane_matches_reference,
        skinned_limb_shadow_follows_its_bone,
        visibility_never_exceeds_one,
        rigid_box_above_plane_matches_reference,
        rotating_a_blocker_rotates_its_shadow,
        sphere_and_field_blockers_multiply,
        plan_leaves_out_unneeded_stages,
        local_light_matches_reference,
        rigid_receiver_self_shadows_by_baked_transfer,
        overlapping_field_blockers_multiply,
        stiff_cases_match_cpu,
        methods_and_orders_match_cpu,
        psf_and_mixed_match_cpu,
        default_scene_matches_cpu,
    ]
);
