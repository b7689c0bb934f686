//! The raster pass on wgpu: vertices pulled from the storage buffers by index, transformed by
//! the camera, drawn into a colour target with a `Depth32Float` depth buffer (`less`,
//! cleared to 1), no culling; wgpu's NDC (y up, depth 0..1) and its rasterisation rules
//! (pixel centers at +0.5, top-left fill, the standard 4x sample positions) are the CPU
//! rasterizer's. One sample per pixel draws into `Rgba32Float`; 4x MSAA into `Rgba16Float`,
//! resolved to it (WebGPU guarantees multisampling and resolve for `Rgba16Float` but not for
//! `Rgba32Float`; half precision is 5e-4 relative, far below an 8-bit step after tone
//! mapping). Alpha is 1 where a triangle wrote and 0 where cleared, so the resolve's alpha
//! is each pixel's coverage. Readback rows are padded to `COPY_BYTES_PER_ROW_ALIGNMENT` here
//! and nowhere else.

use kernel_contract::{BackendError, Image, RasterPass, MSAA_SAMPLES};

use crate::device::{WgpuBackend, WgpuBuffer};

/// The colour format a pass of `samples` samples per pixel draws and resolves into.
pub fn raster_color_format(samples: u32) -> wgpu::TextureFormat {
    if samples == MSAA_SAMPLES {
        wgpu::TextureFormat::Rgba16Float
    } else {
        wgpu::TextureFormat::Rgba32Float
    }
}

/// The raster pass's render pipeline for `samples` samples per pixel (1 or 4): gpu-kernels'
/// `raster` shader (bindings: positions, colors as four f32 per vertex; the camera's
/// view-projection as a uniform), colour in [`raster_color_format`], `Depth32Float`. An
/// application drawing the pipeline's vertices itself with the toolkit's rules uses it too
/// (`prt view` does).
pub fn raster_pipeline(device: &wgpu::Device, samples: u32) -> wgpu::RenderPipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("raster"),
        source: wgpu::ShaderSource::Wgsl(gpu_kernels::raster_source().into()),
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("raster"),
        layout: None,
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vertex_main"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: wgpu::TextureFormat::Depth32Float,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: wgpu::MultisampleState {
            count: samples,
            ..Default::default()
        },
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fragment_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: raster_color_format(samples),
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

pub(crate) fn draw(
    backend: &WgpuBackend,
    pass: &RasterPass,
    positions: &WgpuBuffer,
    colors: &WgpuBuffer,
    indices: &WgpuBuffer,
    triangles: u32,
) -> Result<Image, BackendError> {
    if !matches!(pass.samples, 1 | MSAA_SAMPLES) {
        return Err(BackendError::Bindings {
            kernel: "raster",
            reason: format!("{} samples per pixel (1 or 4)", pass.samples),
        });
    }
    let device = backend.device();
    let (width, height) = (pass.width, pass.height);
    let samples = pass.samples;
    let format = raster_color_format(samples);
    let extent = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: 1,
    };
    let targets = backend.raster_targets((width, height, samples));
    let RasterTargets {
        color,
        multisampled,
        depth,
        camera,
        readback,
        padded_row: padded,
        ..
    } = &*targets;
    let padded = *padded;
    let row = format.block_copy_size(None).expect("a colour format") * width;
    // Every raster pass ends in its readback's wait (below), so no earlier pass still reads
    // the camera the queue overwrites here.
    backend
        .queue()
        .write_buffer(camera, 0, bytemuck::cast_slice(&pass.view_projection));
    let pipeline = backend.raster_pipeline(samples);
    let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("raster"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: WgpuBackend::raw_buffer(positions).as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: WgpuBackend::raw_buffer(colors).as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: camera.as_entire_binding(),
            },
        ],
    });
    let color_view = color.create_view(&Default::default());
    let multisampled_view = multisampled
        .as_ref()
        .map(|t| t.create_view(&Default::default()));
    let depth_view = depth.create_view(&Default::default());
    let timed = backend.time_pass("raster");
    backend.record(|encoder| {
        let mut render = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("raster"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: multisampled_view.as_ref().unwrap_or(&color_view),
                resolve_target: multisampled_view.as_ref().map(|_| &color_view),
                depth_slice: None,
                ops: wgpu::Operations {
                    // Alpha 0: the resolve's alpha counts the samples triangles covered.
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: pass.clear[0] as f64,
                        g: pass.clear[1] as f64,
                        b: pass.clear[2] as f64,
                        a: 0.0,
                    }),
                    store: if multisampled_view.is_some() {
                        wgpu::StoreOp::Discard
                    } else {
                        wgpu::StoreOp::Store
                    },
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: timed.map(|(query_set, first)| wgpu::RenderPassTimestampWrites {
                query_set,
                beginning_of_pass_write_index: Some(first),
                end_of_pass_write_index: Some(first + 1),
            }),
            occlusion_query_set: None,
            multiview_mask: None,
        });
        render.set_pipeline(&pipeline);
        render.set_bind_group(0, &group, &[]);
        render.set_index_buffer(
            WgpuBackend::raw_buffer(indices).slice(..),
            wgpu::IndexFormat::Uint32,
        );
        render.draw_indexed(0..3 * triangles, 0, 0..1);
        drop(render);
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: color,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded),
                    rows_per_image: Some(height),
                },
            },
            extent,
        );
    });
    let bytes = backend.read_raw(readback, (padded * height) as u64)?;
    let pixels = (width * height) as usize;
    let mut image = Image {
        width: width as usize,
        height: height as usize,
        color: Vec::with_capacity(pixels),
        coverage: Vec::with_capacity(pixels),
    };
    for r in 0..height as usize {
        let line = &bytes[r * padded as usize..][..row as usize];
        let texels: Vec<f32> = if format == wgpu::TextureFormat::Rgba16Float {
            bytemuck::cast_slice::<u8, u16>(line)
                .iter()
                .map(|h| half::f16::from_bits(*h).to_f32())
                .collect()
        } else {
            bytemuck::cast_slice::<u8, f32>(line).to_vec()
        };
        for p in texels.chunks_exact(4) {
            image.color.push([p[0], p[1], p[2]]);
            image.coverage.push(p[3]);
        }
    }
    Ok(image)
}

/// A 2D render target of `size` (width, height) with one mip level: the raster pass's
/// targets, and those of an application drawing its own pass with [`raster_pipeline`].
pub fn raster_texture(
    device: &wgpu::Device,
    (width, height): (u32, u32),
    label: &str,
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
    sample_count: u32,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

/// The textures and buffers of raster passes of one size, made once and kept by the backend
/// rather than allocated every frame (at 640 x 360 with 4x MSAA, 11 MB of targets; on
/// llvmpipe the frame time measured the same either way, on a discrete GPU allocations per
/// frame are what a renderer avoids).
pub(crate) struct RasterTargets {
    /// Width, height and samples per pixel.
    pub(crate) size: (u32, u32, u32),
    /// The image read back: the pass's own target, or the resolve of its samples.
    color: wgpu::Texture,
    multisampled: Option<wgpu::Texture>,
    depth: wgpu::Texture,
    camera: wgpu::Buffer,
    readback: wgpu::Buffer,
    /// Bytes per readback row (`COPY_BYTES_PER_ROW_ALIGNMENT`-padded).
    padded_row: u32,
}

impl RasterTargets {
    pub(crate) fn new(device: &wgpu::Device, (width, height, samples): (u32, u32, u32)) -> Self {
        let format = raster_color_format(samples);
        let target = |format, usage, sample_count| {
            raster_texture(
                device,
                (width, height),
                "raster target",
                format,
                usage,
                sample_count,
            )
        };
        let row = format.block_copy_size(None).expect("a colour format") * width;
        let padded_row =
            row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        Self {
            size: (width, height, samples),
            color: target(
                format,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                1,
            ),
            multisampled: (samples > 1)
                .then(|| target(format, wgpu::TextureUsages::RENDER_ATTACHMENT, samples)),
            depth: target(
                wgpu::TextureFormat::Depth32Float,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
                samples,
            ),
            camera: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("camera"),
                size: 64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            readback: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("raster readback"),
                size: (padded_row * height) as u64,
                usage: wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            padded_row,
        }
    }
}
