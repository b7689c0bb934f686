//! The conformance suite on the CPU backend (the reference every other backend is compared
//! with).

conformance::backend_tests!(
    cpu,
    Some(backend_cpu::CpuBackend::new()),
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
    ]
);
