//! The window's GPU side: the device (shared with the wgpu backend), the surface, and three
//! passes per frame: the backend's raster pipeline (`backend_wgpu::raster_pipeline`, 4x MSAA
//! as the scene asks) drawing the frame's device buffers into its colour target cleared to
//! transparent black and resolved, or a host frame (colour and coverage) written into an
//! `Rgba32Float` texture; `present` (background behind the uncovered part of each pixel,
//! tone map) into the surface; `overlay` (the text panel). A screenshot copies the surface
//! texture before it is shown.

use std::path::Path;

use runtime::image::Image;

use crate::overlay::Panel;
use crate::ViewerError;

const VIEW_SHADER: &str = include_str!("view.wgsl");
/// The present pass's uniform block: `Present` in view.wgsl.
const PRESENT_BYTES: u64 = 80;
/// The overlay pass's uniform block: `Overlay` in view.wgsl.
const OVERLAY_BYTES: u64 = 16;

/// A frame to show.
pub enum FrameImage<'a> {
    /// On the device: the pipeline's frame buffers (four f32 per vertex; u32 triangles).
    Device {
        /// Posed positions.
        positions: &'a wgpu::Buffer,
        /// Shaded linear radiance.
        radiance: &'a wgpu::Buffer,
        /// Triangle indices.
        indices: &'a wgpu::Buffer,
        /// Triangles.
        triangles: u32,
    },
    /// On the host (the CPU backend's raster image, background mark included).
    Host(&'a Image),
}

/// The raster targets at the surface's size: the resolved (or only) colour target, the
/// multisampled one, depth, and the texture host frames are written into.
struct Targets {
    width: u32,
    height: u32,
    color_view: wgpu::TextureView,
    multisampled_view: Option<wgpu::TextureView>,
    depth_view: wgpu::TextureView,
    host: wgpu::Texture,
    host_view: wgpu::TextureView,
}

/// The device, the surface and the viewer's passes.
pub struct Gpu {
    /// The adapter the device was opened on.
    pub adapter: wgpu::Adapter,
    /// The device, shared with the wgpu backend.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    encode_srgb: bool,
    samples: u32,
    raster: wgpu::RenderPipeline,
    present: wgpu::RenderPipeline,
    overlay: wgpu::RenderPipeline,
    environment: wgpu::TextureView,
    camera: wgpu::Buffer,
    present_params: wgpu::Buffer,
    overlay_params: wgpu::Buffer,
    targets: Option<Targets>,
    panel: Option<(wgpu::TextureView, u32, u32)>,
}

fn device_error(e: impl std::fmt::Display) -> ViewerError {
    ViewerError::Device(e.to_string())
}

impl Gpu {
    /// Opens an adapter that can present to `surface`, a device with the adapter's limits
    /// (and timestamps where it has them), and configures the surface at `width x height`.
    pub fn new(
        instance: &wgpu::Instance,
        surface: wgpu::Surface<'static>,
        (width, height): (u32, u32),
        vsync: bool,
        environment: &sh_core::env::LatLongImage,
        samples: u32,
    ) -> Result<Self, ViewerError> {
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: Some(&surface),
            apply_limit_buckets: false,
        }))
        .map_err(|e| ViewerError::Device(format!("no adapter can present to the window: {e}")))?;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("prt view"),
            required_limits: adapter.limits(),
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            ..Default::default()
        }))
        .map_err(device_error)?;
        let caps = surface.get_capabilities(&adapter);
        // A unorm surface takes the tone map's own sRGB encoding (the bytes `prt render`
        // writes); an sRGB one encodes in the hardware.
        let unorm = [
            wgpu::TextureFormat::Bgra8Unorm,
            wgpu::TextureFormat::Rgba8Unorm,
        ]
        .into_iter()
        .find(|f| caps.formats.contains(f));
        let format = unorm
            .or(caps.formats.first().copied())
            .ok_or_else(|| ViewerError::Device("the surface offers no texture format".into()))?;
        let encode_srgb = !format.is_srgb();
        let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
        if caps.usages.contains(wgpu::TextureUsages::COPY_SRC) {
            usage |= wgpu::TextureUsages::COPY_SRC;
        }
        let mut config = surface
            .get_default_config(&adapter, width.max(1), height.max(1))
            .ok_or_else(|| ViewerError::Device("the adapter cannot present here".into()))?;
        config.format = format;
        config.usage = usage;
        config.present_mode = if vsync {
            wgpu::PresentMode::AutoVsync
        } else {
            wgpu::PresentMode::AutoNoVsync
        };
        surface.configure(&device, &config);

        let module = |label, source: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            })
        };
        let view_module = module("view", VIEW_SHADER);
        // The backend's own raster pass (same shader, rules and sample positions).
        let raster = backend_wgpu::raster_pipeline(&device, samples);
        let screen_pass = |label, entry, blend| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: None,
                vertex: wgpu::VertexState {
                    module: &view_module,
                    entry_point: Some("fullscreen"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: Default::default(),
                depth_stencil: None,
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &view_module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format,
                        blend,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let present = screen_pass("present", "present_main", None);
        let overlay = screen_pass(
            "overlay",
            "overlay_main",
            Some(wgpu::BlendState::ALPHA_BLENDING),
        );
        let uniform = |label, size| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let camera = uniform("camera", 64);
        let present_params = uniform("present", PRESENT_BYTES);
        let overlay_params = uniform("overlay", OVERLAY_BYTES);
        let environment = upload_environment(&device, &queue, environment)?;
        Ok(Self {
            adapter,
            device,
            queue,
            surface,
            config,
            encode_srgb,
            samples,
            raster,
            present,
            overlay,
            environment,
            camera,
            present_params,
            overlay_params,
            targets: None,
            panel: None,
        })
    }

    /// The surface's size in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.config.width, self.config.height)
    }

    /// Whether screenshots can be taken (the surface allows copies from its textures).
    pub fn can_screenshot(&self) -> bool {
        self.config.usage.contains(wgpu::TextureUsages::COPY_SRC)
    }

    /// The surface's format, for the output.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.config.format
    }

    /// Follows the window to `width x height` (ignored at zero: a minimised window).
    pub fn resize(&mut self, width: u32, height: u32) {
        if width == 0 || height == 0 || (width, height) == self.size() {
            return;
        }
        self.config.width = width;
        self.config.height = height;
        self.surface.configure(&self.device, &self.config);
    }

    /// The text panel drawn over the frame (none: no overlay).
    pub fn set_panel(&mut self, panel: Option<&Panel>) {
        self.panel = panel.map(|p| {
            let texture = self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("overlay panel"),
                size: wgpu::Extent3d {
                    width: p.width,
                    height: p.height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba8Unorm,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            });
            self.queue.write_texture(
                texture.as_image_copy(),
                &p.rgba,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(4 * p.width),
                    rows_per_image: Some(p.height),
                },
                texture.size(),
            );
            (texture.create_view(&Default::default()), p.width, p.height)
        });
    }

    /// Makes the float target and depth buffer at the surface's size.
    fn ensure_targets(&mut self) {
        let (width, height) = self.size();
        if self
            .targets
            .as_ref()
            .is_none_or(|t| (t.width, t.height) != (width, height))
        {
            let texture = |label, format, usage, sample_count| {
                backend_wgpu::raster_texture(
                    &self.device,
                    (width, height),
                    label,
                    format,
                    usage,
                    sample_count,
                )
            };
            let format = backend_wgpu::raster_color_format(self.samples);
            let attachment = wgpu::TextureUsages::RENDER_ATTACHMENT;
            let color = texture(
                "frame",
                format,
                attachment | wgpu::TextureUsages::TEXTURE_BINDING,
                1,
            );
            let multisampled = (self.samples > 1)
                .then(|| texture("frame samples", format, attachment, self.samples));
            let depth = texture(
                "depth",
                wgpu::TextureFormat::Depth32Float,
                attachment,
                self.samples,
            );
            let host = texture(
                "host frame",
                wgpu::TextureFormat::Rgba32Float,
                wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                1,
            );
            self.targets = Some(Targets {
                width,
                height,
                color_view: color.create_view(&Default::default()),
                multisampled_view: multisampled.map(|t| t.create_view(&Default::default())),
                depth_view: depth.create_view(&Default::default()),
                host_view: host.create_view(&Default::default()),
                host,
            });
        }
    }

    /// Draws `frame` seen through `view_projection` (of the surface's size), tone-mapped at
    /// `exposure`, with the overlay, and shows it; with `screenshot`, also writes what is
    /// shown there as a PNG first. Returns false when the surface gave no texture this time
    /// (occluded, timed out, outdated: the frame is skipped).
    pub fn draw(
        &mut self,
        frame: FrameImage<'_>,
        view_projection: glam::DMat4,
        exposure: f32,
        screenshot: Option<&Path>,
    ) -> Result<bool, ViewerError> {
        let surface_texture = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.device, &self.config);
                return Ok(false);
            }
            wgpu::CurrentSurfaceTexture::Validation => {
                return Err(ViewerError::Device(
                    "the surface refused to give a texture (validation)".into(),
                ))
            }
            _ => return Ok(false),
        };
        let (width, height) = self.size();
        let camera: Vec<f32> = view_projection
            .to_cols_array()
            .iter()
            .map(|x| *x as f32)
            .collect();
        self.queue
            .write_buffer(&self.camera, 0, bytemuck::cast_slice(&camera));
        let mut block: Vec<u32> = view_projection
            .inverse()
            .to_cols_array()
            .iter()
            .map(|x| (*x as f32).to_bits())
            .collect();
        block.extend([exposure.to_bits(), u32::from(self.encode_srgb), 0, 0]);
        self.queue
            .write_buffer(&self.present_params, 0, bytemuck::cast_slice(&block));

        let mut encoder = self.device.create_command_encoder(&Default::default());
        self.ensure_targets();
        let targets = self.targets.as_ref().expect("made above");
        let shown_view = match frame {
            FrameImage::Device {
                positions,
                radiance,
                indices,
                triangles,
            } => {
                let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("raster"),
                    layout: &self.raster.get_bind_group_layout(0),
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: positions.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: radiance.as_entire_binding(),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: self.camera.as_entire_binding(),
                        },
                    ],
                });
                let multisampled = targets.multisampled_view.as_ref();
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("raster"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: multisampled.unwrap_or(&targets.color_view),
                        resolve_target: multisampled.map(|_| &targets.color_view),
                        depth_slice: None,
                        ops: wgpu::Operations {
                            // Transparent black: the resolved alpha is the coverage.
                            load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                            store: if multisampled.is_some() {
                                wgpu::StoreOp::Discard
                            } else {
                                wgpu::StoreOp::Store
                            },
                        },
                    })],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &targets.depth_view,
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
                pass.set_pipeline(&self.raster);
                pass.set_bind_group(0, &group, &[]);
                pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..3 * triangles, 0, 0..1);
                drop(pass);
                &targets.color_view
            }
            FrameImage::Host(image) => {
                if (image.width, image.height) != (width as usize, height as usize) {
                    return Err(ViewerError::Device(format!(
                        "a {}x{} frame for a {width}x{height} window",
                        image.width, image.height
                    )));
                }
                let texels: Vec<f32> = image
                    .color
                    .iter()
                    .zip(&image.coverage)
                    .flat_map(|(c, a)| [c[0], c[1], c[2], *a])
                    .collect();
                self.queue.write_texture(
                    targets.host.as_image_copy(),
                    bytemuck::cast_slice(&texels),
                    wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(16 * width),
                        rows_per_image: Some(height),
                    },
                    targets.host.size(),
                );
                &targets.host_view
            }
        };
        let surface_view = surface_texture.texture.create_view(&Default::default());
        let present_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("present"),
            layout: &self.present.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(shown_view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&self.environment),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: self.present_params.as_entire_binding(),
                },
            ],
        });
        let overlay_group = self.panel.as_ref().map(|(view, _, _)| {
            self.queue.write_buffer(
                &self.overlay_params,
                0,
                bytemuck::cast_slice(&[8i32, 8, 0, 0]),
            );
            self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("overlay"),
                layout: &self.overlay.get_bind_group_layout(0),
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: self.overlay_params.as_entire_binding(),
                    },
                ],
            })
        });
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("present"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &surface_view,
                    resolve_target: None,
                    depth_slice: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.present);
            pass.set_bind_group(0, &present_group, &[]);
            pass.draw(0..3, 0..1);
            if let Some(group) = &overlay_group {
                pass.set_pipeline(&self.overlay);
                pass.set_bind_group(0, group, &[]);
                pass.draw(0..3, 0..1);
            }
        }
        let readback = screenshot.map(|_| {
            let row = 4 * width;
            let padded = row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
                * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
            let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("screenshot"),
                size: u64::from(padded * height),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            encoder.copy_texture_to_buffer(
                surface_texture.texture.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: &buffer,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(padded),
                        rows_per_image: Some(height),
                    },
                },
                surface_texture.texture.size(),
            );
            (buffer, row, padded)
        });
        self.queue.submit([encoder.finish()]);
        if let (Some(path), Some((buffer, row, padded))) = (screenshot, readback) {
            let (send, receive) = std::sync::mpsc::channel();
            buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
                let _ = send.send(r);
            });
            self.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(device_error)?;
            receive
                .recv()
                .map_err(device_error)?
                .map_err(device_error)?;
            let bytes = buffer.slice(..).get_mapped_range().map_err(device_error)?;
            let bgra = matches!(
                self.config.format,
                wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
            );
            let mut rgb = Vec::with_capacity((3 * width * height) as usize);
            for r in 0..height as usize {
                for p in bytes[r * padded as usize..][..row as usize].chunks_exact(4) {
                    if bgra {
                        rgb.extend([p[2], p[1], p[0]]);
                    } else {
                        rgb.extend([p[0], p[1], p[2]]);
                    }
                }
            }
            write_png(path, width, height, &rgb)?;
        }
        self.queue.present(surface_texture);
        Ok(true)
    }
}

/// The light's image as an `Rgba32Float` texture (read with `textureLoad`: no filtering
/// feature needed; the shader interpolates as the host does).
fn upload_environment(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    image: &sh_core::env::LatLongImage,
) -> Result<wgpu::TextureView, ViewerError> {
    let limit = device.limits().max_texture_dimension_2d as usize;
    if image.width > limit || image.height > limit {
        return Err(ViewerError::Device(format!(
            "the light's {}x{} image exceeds the device's {limit}-texel textures",
            image.width, image.height
        )));
    }
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("environment"),
        size: wgpu::Extent3d {
            width: image.width as u32,
            height: image.height as u32,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba32Float,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let texels: Vec<f32> = image
        .pixels
        .iter()
        .flat_map(|c| [c[0], c[1], c[2], 1.0])
        .collect();
    queue.write_texture(
        texture.as_image_copy(),
        bytemuck::cast_slice(&texels),
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(16 * image.width as u32),
            rows_per_image: Some(image.height as u32),
        },
        texture.size(),
    );
    Ok(texture.create_view(&Default::default()))
}

/// Writes `rgb` as a PNG through a temporary file beside `path`, so a failed write leaves
/// no half-written image.
pub fn write_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), ViewerError> {
    let error = |reason: String| ViewerError::Screenshot {
        path: path.display().to_string(),
        reason,
    };
    let temporary = path.with_extension(format!("png.tmp{}", std::process::id()));
    image::save_buffer_with_format(
        &temporary,
        rgb,
        width,
        height,
        image::ColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .map_err(|e| error(e.to_string()))?;
    std::fs::rename(&temporary, path).map_err(|e| {
        let _ = std::fs::remove_file(&temporary);
        error(e.to_string())
    })
}
