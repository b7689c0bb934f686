//! Embedding the frame pipeline in your own wgpu renderer.
//!
//! ```sh
//! cargo run --example embed --features wgpu              # a window until you close it
//! cargo run --example embed --features wgpu -- --frames 60   # 60 frames, then the timing
//! ```
//!
//! The application owns everything a renderer owns: the window, the wgpu instance, adapter,
//! device and queue, the camera, and its own render pipeline and WGSL shader. The toolkit gets
//! the device and queue (`WgpuBackend::from_device`), computes each frame's shadows on it
//! (`FramePipeline::shade_pose`: skinning, SHEXP, fields, local lights, shading; no raster
//! pass, no readback), and the application binds the pipeline's buffers (posed positions,
//! normals, shaded radiance, triangles: `FramePipeline::frame_buffers`) in its own pass.
//! The application also animates: each frame it takes the scene's own pose and lifts the
//! crate with its own code (`FramePose::set`), so the crate's soft shadow follows it.

use std::sync::Arc;
use std::time::Instant;

use backend_wgpu::WgpuBackend;
use glam::{DMat4, DVec3, Mat4, Vec3};
use runtime::{FramePipeline, FramePose};
use scene::Scene;
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::window::{Window, WindowId};

/// The application's own shader: vertices pulled from the toolkit's storage buffers (four
/// f32 per vertex each), its own tone curve. Shadows are in the radiance.
const SHADER: &str = r#"
struct Camera { view_projection: mat4x4<f32>, exposure: f32, _pad0: f32, _pad1: f32, _pad2: f32 }
@group(0) @binding(0) var<storage, read> positions: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read> normals: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> radiance: array<vec4<f32>>;
@group(0) @binding(3) var<uniform> camera: Camera;

struct Out { @builtin(position) clip: vec4<f32>, @location(0) color: vec3<f32>, @location(1) normal: vec3<f32> }

@vertex
fn vs(@builtin(vertex_index) v: u32) -> Out {
    var out: Out;
    out.clip = camera.view_projection * vec4<f32>(positions[v].xyz, 1.0);
    out.color = radiance[v].rgb;
    out.normal = normals[v].xyz;
    return out;
}

@fragment
fn fs(in: Out) -> @location(0) vec4<f32> {
    // The application's look: exposure and an ACES-like curve (the surface is sRGB).
    let x = in.color * camera.exposure;
    let mapped = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14);
    return vec4<f32>(clamp(mapped, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
}
"#;

/// What the application draws with.
struct Renderer {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::RenderPipeline,
    camera: wgpu::Buffer,
    depth: wgpu::TextureView,
    group: wgpu::BindGroup,
    backend: WgpuBackend,
    shadows: FramePipeline<WgpuBackend>,
    crate_index: usize,
    indices: u32,
}

struct App {
    scene: Scene,
    frames: Option<usize>,
    renderer: Option<Renderer>,
    drawn: usize,
    started: Option<Instant>,
    error: Option<String>,
}

fn depth_view(device: &wgpu::Device, config: &wgpu::SurfaceConfiguration) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("depth"),
            size: wgpu::Extent3d {
                width: config.width,
                height: config.height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Depth32Float,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
        .create_view(&Default::default())
}

impl App {
    fn start(&self, event_loop: &ActiveEventLoop) -> Result<Renderer, String> {
        let window = Arc::new(
            event_loop
                .create_window(
                    Window::default_attributes()
                        .with_title("embed: the toolkit's shadows in the application's renderer")
                        .with_inner_size(winit::dpi::PhysicalSize::new(800, 450)),
                )
                .map_err(|e| e.to_string())?,
        );
        // The application's own device, on Vulkan, Metal or DX12 (GL lacks vertex-stage
        // storage buffers, which this shader reads).
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::PRIMARY,
            ..wgpu::InstanceDescriptor::new_with_display_handle(Box::new(
                event_loop.owned_display_handle(),
            ))
        });
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| e.to_string())?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: Some(&surface),
            apply_limit_buckets: false,
        }))
        .map_err(|e| e.to_string())?;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("application"),
            // Large scenes need the adapter's storage-buffer limits.
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| e.to_string())?;
        let size = window.inner_size();
        let mut config = surface
            .get_default_config(&adapter, size.width.max(1), size.height.max(1))
            .ok_or("the adapter cannot present to this window")?;
        let caps = surface.get_capabilities(&adapter);
        if let Some(srgb) = caps.formats.iter().find(|f| f.is_srgb()) {
            config.format = *srgb;
        }
        surface.configure(&device, &config);

        // The toolkit on the application's device.
        let backend = WgpuBackend::from_device(adapter.get_info(), device.clone(), queue.clone());
        let shadows = FramePipeline::new(&backend, &self.scene).map_err(|e| e.to_string())?;
        let crate_index = self
            .scene
            .objects
            .iter()
            .position(|o| o.name == "crate")
            .ok_or("the default scene has a crate")?;

        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("application shader"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("application pass"),
            layout: None,
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: wgpu::TextureFormat::Depth32Float,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(config.format.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        let camera = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("camera"),
            size: 80,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        // The pipeline's buffers live as long as it does: bind them once.
        let buffers = shadows.frame_buffers();
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("toolkit buffers"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: WgpuBackend::raw_buffer(buffers.positions).as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: WgpuBackend::raw_buffer(buffers.normals).as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: WgpuBackend::raw_buffer(buffers.radiance).as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: camera.as_entire_binding(),
                },
            ],
        });
        let indices = 3 * shadows.layout.triangles as u32;
        Ok(Renderer {
            depth: depth_view(&device, &config),
            window,
            surface,
            config,
            device,
            queue,
            pipeline,
            camera,
            group,
            backend,
            shadows,
            crate_index,
            indices,
        })
    }

    fn frame(&mut self) -> Result<(), String> {
        let Some(r) = self.renderer.as_mut() else {
            return Ok(());
        };
        let t = self.drawn as f64 / 30.0;
        // The application's animation: the scene's own, with the crate lifted and lowered.
        let mut pose = FramePose::of_scene(&self.scene, t);
        let lift = 0.45 * (1.0 - (1.5 * t).cos());
        let own = pose.bones[r.crate_index][0];
        pose.set(
            r.crate_index,
            vec![DMat4::from_translation(DVec3::new(0.0, 0.0, lift)) * own],
        );
        r.shadows
            .shade_pose(&r.backend, &self.scene, &pose)
            .map_err(|e| e.to_string())?;
        // The toolkit's recorded work goes to the queue first; the application's pass
        // follows it on the same queue.
        r.backend.submit_recorded();

        // The application's camera: a slow orbit about the scene camera's target.
        let home = &self.scene.camera;
        let angle = 0.15 * t;
        let offset = (home.eye - home.target).as_vec3();
        let eye =
            home.target.as_vec3() + Mat4::from_rotation_z(angle as f32).transform_vector3(offset);
        let aspect = r.config.width as f32 / r.config.height as f32;
        // wgpu's clip space is DirectX's: y up, depth 0..1.
        let view_projection =
            glam::camera::rh::proj::directx::perspective(
                (home.fov_deg as f32).to_radians(),
                aspect,
                0.05,
                100.0,
            ) * glam::camera::rh::view::look_at_mat4(eye, home.target.as_vec3(), Vec3::Z);
        let mut block = view_projection.to_cols_array().to_vec();
        block.extend([self.scene.exposure as f32, 0.0, 0.0, 0.0]);
        r.queue
            .write_buffer(&r.camera, 0, bytemuck::cast_slice(&block));

        let target = match r.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                r.surface.configure(&r.device, &r.config);
                return Ok(());
            }
            _ => return Ok(()),
        };
        let view = target.texture.create_view(&Default::default());
        let mut encoder = r.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("application pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    resolve_target: None,
                    depth_slice: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: 0.25,
                            g: 0.32,
                            b: 0.42,
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &r.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&r.pipeline);
            pass.set_bind_group(0, &r.group, &[]);
            let buffers = r.shadows.frame_buffers();
            pass.set_index_buffer(
                WgpuBackend::raw_buffer(buffers.indices).slice(..),
                wgpu::IndexFormat::Uint32,
            );
            pass.draw_indexed(0..r.indices, 0, 0..1);
        }
        r.queue.submit([encoder.finish()]);
        r.queue.present(target);
        self.drawn += 1;
        Ok(())
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.renderer.is_some() {
            return;
        }
        match self.start(event_loop) {
            Ok(r) => {
                r.window.request_redraw();
                self.renderer = Some(r);
            }
            Err(e) => {
                self.error = Some(e);
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) if size.width > 0 && size.height > 0 => {
                if let Some(r) = self.renderer.as_mut() {
                    r.config.width = size.width;
                    r.config.height = size.height;
                    r.surface.configure(&r.device, &r.config);
                    r.depth = depth_view(&r.device, &r.config);
                }
            }
            WindowEvent::RedrawRequested => {
                self.started.get_or_insert_with(Instant::now);
                if let Err(e) = self.frame() {
                    self.error = Some(e);
                    event_loop.exit();
                    return;
                }
                if self.frames.is_some_and(|n| self.drawn >= n) {
                    event_loop.exit();
                } else if let Some(r) = &self.renderer {
                    r.window.request_redraw();
                }
            }
            _ => {}
        }
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut frames = None;
    while let Some(arg) = args.next() {
        match (arg.as_str(), args.next().map(|n| n.parse::<usize>())) {
            ("--frames", Some(Ok(n))) if n > 0 => frames = Some(n),
            _ => {
                eprintln!("usage: embed [--frames N]");
                std::process::exit(2);
            }
        }
    }
    let event_loop = match EventLoop::new() {
        Ok(l) => l,
        Err(e) => {
            eprintln!("embed: no window ({e}); is there a display? (xvfb-run works)");
            std::process::exit(1);
        }
    };
    let mut app = App {
        scene: scene::default_scene(),
        frames,
        renderer: None,
        drawn: 0,
        started: None,
        error: None,
    };
    if let Err(e) = event_loop.run_app(&mut app) {
        eprintln!("embed: {e}");
        std::process::exit(1);
    }
    if let Some(e) = app.error {
        eprintln!("embed: {e}");
        std::process::exit(1);
    }
    let seconds = app.started.map_or(0.0, |s| s.elapsed().as_secs_f64());
    println!(
        "embed: {} frames in {seconds:.2} s ({:.1} ms per frame), the crate lifted by the \
         application's own animation",
        app.drawn,
        1e3 * seconds / app.drawn.max(1) as f64
    );
}
