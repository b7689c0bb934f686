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

conformance::gpu_backend_tests!(
    vulkan,
    super::backend(),
    after = super::no_validation_messages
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
