//! Embedding on wgpu: an application's own device and queue run the pipeline
//! (`WgpuBackend::from_device`), a frame is one submission with one host wait (for its
//! image), and the frame's device buffers (`FramePipeline::frame_buffers`) hold what the
//! pipeline's own readback returns, so a renderer can bind them directly. Fails without a
//! Vulkan adapter unless `PRT_ALLOW_NO_ADAPTER=1` (then it prints a loud notice).

use backend_wgpu::WgpuBackend;
use runtime::{Backend, FramePipeline};

/// The application's side: its own instance, adapter, device and queue.
fn application_device() -> Result<(wgpu::AdapterInfo, wgpu::Device, wgpu::Queue), String> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: wgpu::Backends::VULKAN,
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    });
    let adapter = pollster::block_on(instance.request_adapter(&Default::default()))
        .map_err(|e| e.to_string())?;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("application"),
        required_limits: adapter.limits(),
        required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
        ..Default::default()
    }))
    .map_err(|e| e.to_string())?;
    Ok((adapter.get_info(), device, queue))
}

#[test]
fn an_application_device_runs_the_pipeline_and_binds_its_buffers() {
    let Some((info, device, queue)) =
        conformance::gpu_backend("wgpu (embedded)", application_device)
    else {
        return;
    };
    // Timestamps on lavapipe too (it undercounts compute, but the path runs): this test is
    // its own process, so the variable reaches no other test.
    std::env::set_var(runtime::DEVICE_TIMESTAMPS_ENV, "1");
    let backend = WgpuBackend::from_device(info, device.clone(), queue.clone());
    let scene = scene::default_scene();
    let pipeline = FramePipeline::new(&backend, &scene).unwrap();
    let result = pipeline.render(&backend, &scene, 3).unwrap();
    assert_eq!(
        (result.submits.submissions, result.submits.waits),
        (1, 1),
        "a frame is one submission and one wait, for its image"
    );
    // Stage times come from the device where it has timestamps, else the frame is timed
    // only as a whole; never from host waits (there were none between stages).
    // The application asked for the device's features: timestamps where it has them.
    if device.features().contains(wgpu::Features::TIMESTAMP_QUERY) {
        assert_eq!(result.clock, runtime::StageClock::DeviceTimestamps);
        let stages = result.times.iter().filter(|(_, s)| *s > 0.0).count();
        assert!(stages >= 6, "{:?}", result.times);
    } else {
        assert_eq!(result.clock, runtime::StageClock::Untimed);
    }
    let own = pipeline.vertices(&backend).unwrap();
    // The application reads the radiance buffer with its own encoder and queue.
    let buffers = pipeline.frame_buffers();
    let radiance = WgpuBackend::raw_buffer(buffers.radiance);
    let size = radiance.size();
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("application readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    encoder.copy_buffer_to_buffer(radiance, 0, &staging, 0, size);
    queue.submit([encoder.finish()]);
    staging
        .slice(..)
        .map_async(wgpu::MapMode::Read, |r| r.unwrap());
    device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    let bytes = staging.slice(..).get_mapped_range().unwrap().to_vec();
    let words: &[f32] = bytemuck::cast_slice(&bytes);
    assert_eq!(words.len(), 4 * own.radiance.len());
    for (k, rgb) in own.radiance.iter().enumerate() {
        assert_eq!(&words[4 * k..4 * k + 3], rgb, "vertex {k}");
    }
    // Lit vertices: the frame is not empty.
    assert!(own.radiance.iter().filter(|c| c[0] > 0.05).count() > own.radiance.len() / 2);
    assert_eq!(backend.adapter_info().backend, "wgpu");
}
