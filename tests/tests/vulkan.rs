//! The conformance suite on the raw Vulkan backend: the same bodies and tolerances as wgpu,
//! with the CPU as reference. With `PRT_VULKAN_VALIDATION=1` (as `scripts/test-all.sh`
//! runs it) every test also fails on any message of the Khronos validation layer. Fails
//! without a Vulkan device unless `PRT_ALLOW_NO_ADAPTER=1`.

use backend_vulkan::VulkanBackend;

fn backend() -> Option<VulkanBackend> {
    conformance::gpu_backend("vulkan", VulkanBackend::new)
}

fn no_validation_messages(backend: &VulkanBackend) {
    let messages = backend.validation_messages();
    assert!(
        messages.is_empty(),
        "{} validation messages:\n{}",
        messages.len(),
        messages.join("\n")
    );
}

conformance::backend_tests!(
    vulkan,
    super::backend(),
    after = super::no_validation_messages,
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

/// The validation layer is live and its messages are caught: a deliberately wrong call is
/// reported (needs the layer: Debian's vulkan-validationlayers, which test-all installs).
#[test]
fn validation_layer_reports_misuse() {
    let Some(backend) = conformance::gpu_backend("vulkan", || VulkanBackend::with_validation(true))
    else {
        return;
    };
    assert!(backend.validating());
    let messages = backend.provoke_validation_message();
    assert!(
        messages.iter().any(|m| m.contains("size")),
        "the layer reported nothing useful: {messages:?}"
    );
}
