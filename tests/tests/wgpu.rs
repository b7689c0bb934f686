//! The conformance suite on the wgpu backend: the physical checks, and every cross-backend
//! case against the CPU reference. Fails without a Vulkan adapter unless
//! `PRT_ALLOW_NO_ADAPTER=1` (then each test prints a loud notice).

fn backend() -> Option<backend_wgpu::WgpuBackend> {
    conformance::gpu_backend("wgpu", backend_wgpu::WgpuBackend::new)
}

conformance::gpu_backend_tests!(wgpu, super::backend());
