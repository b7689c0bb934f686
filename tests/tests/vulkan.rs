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

/// Descriptor sets are written once: the second and later frames of the default scene bind
/// the sets of the first (no new set), and dropping the pipeline's buffers frees theirs.
#[test]
fn descriptor_sets_are_written_once_and_freed_with_their_buffers() {
    let Some(backend) = backend() else { return };
    let scene = scene::default_scene();
    let before = backend.cached_descriptor_sets();
    let pipeline = runtime::FramePipeline::new(&backend, &scene).expect("pipeline");
    pipeline.render(&backend, &scene, 0).expect("frame 0");
    let after_first = backend.cached_descriptor_sets();
    for frame in [1, 17, 40] {
        pipeline.render(&backend, &scene, frame).expect("frame");
    }
    let after_more = backend.cached_descriptor_sets();
    assert!(after_first > before, "{before} -> {after_first}");
    assert_eq!(after_more, after_first, "later frames allocated sets");
    drop(pipeline);
    assert!(
        backend.cached_descriptor_sets() < after_first,
        "{} sets left after the pipeline went ({after_first} with it)",
        backend.cached_descriptor_sets()
    );
    no_validation_messages(&backend);
    println!(
        "default scene: {} cached descriptor sets",
        after_first - before
    );
}

/// Storage buffers in device-local memory (a discrete GPU's layout: fills, staging copies
/// for large writes and every readback) give the same frame as mapped host-visible ones on
/// the same device, bit for bit.
#[test]
fn device_local_buffers_give_the_same_frame() {
    let Some(mapped) = backend() else { return };
    let staged = VulkanBackend::with_device_local_buffers(true).expect("a device-local backend");
    assert!(staged.device_local_buffers());
    let host = VulkanBackend::with_device_local_buffers(false).expect("a host-visible backend");
    assert!(!host.device_local_buffers());
    drop(mapped);
    let scene = scene::default_scene();
    let mut frames = Vec::new();
    for backend in [&staged, &host] {
        let pipeline = runtime::FramePipeline::new(backend, &scene).expect("pipeline");
        let result = pipeline.render(backend, &scene, 23).expect("frame");
        let vertices = pipeline.vertices(backend).expect("vertices");
        assert_eq!(result.submits.submissions, 1, "one submission per frame");
        frames.push((result.image, vertices.radiance, result.pairs));
    }
    assert!(
        frames[0] == frames[1],
        "device-local and mapped buffers differ"
    );
    no_validation_messages(&staged);
    no_validation_messages(&host);
}
