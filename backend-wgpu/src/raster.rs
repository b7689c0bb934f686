//! The raster pass on wgpu: vertices pulled from the storage buffers by index, transformed by
//! the camera, drawn into an `Rgba32Float` target with a `Depth32Float` depth buffer
//! (`less`, cleared to 1), no culling; wgpu's NDC (y up, depth 0..1) and its rasterisation
//! rules (pixel centers at +0.5, top-left fill) are the CPU rasterizer's. Readback rows are
//! padded to `COPY_BYTES_PER_ROW_ALIGNMENT` here and nowhere else.

use kernel_contract::{BackendError, Image, RasterPass};

use crate::device::{WgpuBackend, WgpuBuffer};

pub(crate) fn pipeline(device: &wgpu::Device) -> wgpu::RenderPipeline {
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
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fragment_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: wgpu::TextureFormat::Rgba32Float,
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
    let device = backend.device();
    let (width, height) = (pass.width, pass.height);
    let extent = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: 1,
    };
    let target = |format, usage| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some("raster target"),
            size: extent,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let color = target(
        wgpu::TextureFormat::Rgba32Float,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
    );
    let depth = target(
        wgpu::TextureFormat::Depth32Float,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    );
    let camera = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("camera"),
        size: 64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    // A fresh buffer: the queue's write lands before the pending work, none of which reads it.
    backend
        .queue()
        .write_buffer(&camera, 0, bytemuck::cast_slice(&pass.view_projection));
    let pipeline = backend.raster_pipeline();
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
    let row = 16 * width;
    let padded =
        row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("raster readback"),
        size: (padded * height) as u64,
        usage: wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let color_view = color.create_view(&Default::default());
    let depth_view = depth.create_view(&Default::default());
    let timed = backend.time_pass("raster");
    backend.record(|encoder| {
        let mut render = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("raster"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &color_view,
                resolve_target: None,
                depth_slice: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: pass.clear[0] as f64,
                        g: pass.clear[1] as f64,
                        b: pass.clear[2] as f64,
                        a: 1.0,
                    }),
                    store: wgpu::StoreOp::Store,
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
                texture: &color,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded),
                    rows_per_image: Some(height),
                },
            },
            extent,
        );
    });
    let bytes = backend.read_raw(&readback, (padded * height) as u64)?;
    let mut image = Image {
        width: width as usize,
        height: height as usize,
        color: Vec::with_capacity((width * height) as usize),
    };
    for r in 0..height as usize {
        let line: &[f32] = bytemuck::cast_slice(&bytes[r * padded as usize..][..row as usize]);
        image
            .color
            .extend(line.chunks_exact(4).map(|p| [p[0], p[1], p[2]]));
    }
    Ok(image)
}
