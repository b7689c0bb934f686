//! The raster pass on Vulkan: a render pass with an `R32G32B32A32_SFLOAT` color and a
//! `D32_SFLOAT` depth attachment (cleared to 1, `less`), vertices pulled from the storage
//! buffers by index, no culling, a positive-height viewport (naga flips clip `y`), and a
//! tightly packed copy of the color image into a host-visible buffer.

use ash::vk;
use kernel_contract::{BackendError, Image, RasterPass};

use crate::device::{vk_error, VulkanBackend, VulkanBuffer, STORAGE};

const COLOR: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
const DEPTH: vk::Format = vk::Format::D32_SFLOAT;

pub(crate) fn shader_module(
    device: &ash::Device,
    bytes: &[u8],
) -> Result<vk::ShaderModule, BackendError> {
    let words: Vec<u32> = bytes
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    unsafe {
        device
            .create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&words), None)
            .map_err(|e| BackendError::Device(format!("create shader module: {e}")))
    }
}

/// The render pass and graphics pipeline (size-independent: viewport and scissor dynamic).
pub(crate) struct RasterPipeline {
    render_pass: vk::RenderPass,
    set_layout: vk::DescriptorSetLayout,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    module: vk::ShaderModule,
}

impl RasterPipeline {
    pub(crate) unsafe fn destroy(self, device: &ash::Device) {
        unsafe {
            device.destroy_pipeline(self.pipeline, None);
            device.destroy_pipeline_layout(self.layout, None);
            device.destroy_descriptor_set_layout(self.set_layout, None);
            device.destroy_render_pass(self.render_pass, None);
            device.destroy_shader_module(self.module, None);
        }
    }

    fn new(device: &ash::Device) -> Result<Self, BackendError> {
        unsafe {
            let module = shader_module(device, crate::spirv::RASTER)?;
            let attachments = [
                vk::AttachmentDescription::default()
                    .format(COLOR)
                    .samples(vk::SampleCountFlags::TYPE_1)
                    .load_op(vk::AttachmentLoadOp::CLEAR)
                    .store_op(vk::AttachmentStoreOp::STORE)
                    .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
                    .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
                    .initial_layout(vk::ImageLayout::UNDEFINED)
                    .final_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL),
                vk::AttachmentDescription::default()
                    .format(DEPTH)
                    .samples(vk::SampleCountFlags::TYPE_1)
                    .load_op(vk::AttachmentLoadOp::CLEAR)
                    .store_op(vk::AttachmentStoreOp::DONT_CARE)
                    .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
                    .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
                    .initial_layout(vk::ImageLayout::UNDEFINED)
                    .final_layout(vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL),
            ];
            let color_ref = [vk::AttachmentReference {
                attachment: 0,
                layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            }];
            let depth_ref = vk::AttachmentReference {
                attachment: 1,
                layout: vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
            };
            let subpass = [vk::SubpassDescription::default()
                .pipeline_bind_point(vk::PipelineBindPoint::GRAPHICS)
                .color_attachments(&color_ref)
                .depth_stencil_attachment(&depth_ref)];
            // The color writes finish before the copy that follows the pass.
            let dependencies = [vk::SubpassDependency::default()
                .src_subpass(0)
                .dst_subpass(vk::SUBPASS_EXTERNAL)
                .src_stage_mask(vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT)
                .dst_stage_mask(vk::PipelineStageFlags::TRANSFER)
                .src_access_mask(vk::AccessFlags::COLOR_ATTACHMENT_WRITE)
                .dst_access_mask(vk::AccessFlags::TRANSFER_READ)];
            let render_pass = device
                .create_render_pass(
                    &vk::RenderPassCreateInfo::default()
                        .attachments(&attachments)
                        .subpasses(&subpass)
                        .dependencies(&dependencies),
                    None,
                )
                .map_err(vk_error("create render pass"))?;
            let bindings = [0u32, 1, 2].map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(if b == 2 {
                        vk::DescriptorType::UNIFORM_BUFFER
                    } else {
                        vk::DescriptorType::STORAGE_BUFFER
                    })
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::VERTEX)
            });
            let (set_layout, layout) = crate::device::layouts(device, &bindings)?;
            let stages = [
                vk::PipelineShaderStageCreateInfo::default()
                    .stage(vk::ShaderStageFlags::VERTEX)
                    .module(module)
                    .name(c"vertex_main"),
                vk::PipelineShaderStageCreateInfo::default()
                    .stage(vk::ShaderStageFlags::FRAGMENT)
                    .module(module)
                    .name(c"fragment_main"),
            ];
            let vertex_input = vk::PipelineVertexInputStateCreateInfo::default();
            let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
                .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
            let viewport = vk::PipelineViewportStateCreateInfo::default()
                .viewport_count(1)
                .scissor_count(1);
            let rasterization = vk::PipelineRasterizationStateCreateInfo::default()
                .polygon_mode(vk::PolygonMode::FILL)
                .cull_mode(vk::CullModeFlags::NONE)
                .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
                .line_width(1.0);
            let multisample = vk::PipelineMultisampleStateCreateInfo::default()
                .rasterization_samples(vk::SampleCountFlags::TYPE_1);
            let depth = vk::PipelineDepthStencilStateCreateInfo::default()
                .depth_test_enable(true)
                .depth_write_enable(true)
                .depth_compare_op(vk::CompareOp::LESS);
            let blend_attachments = [vk::PipelineColorBlendAttachmentState::default()
                .blend_enable(false)
                .color_write_mask(vk::ColorComponentFlags::RGBA)];
            let blend =
                vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
            let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
            let dynamic =
                vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
            let info = vk::GraphicsPipelineCreateInfo::default()
                .stages(&stages)
                .vertex_input_state(&vertex_input)
                .input_assembly_state(&assembly)
                .viewport_state(&viewport)
                .rasterization_state(&rasterization)
                .multisample_state(&multisample)
                .depth_stencil_state(&depth)
                .color_blend_state(&blend)
                .dynamic_state(&dynamic)
                .layout(layout)
                .render_pass(render_pass)
                .subpass(0);
            let pipeline = device
                .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
                .map_err(|(_, e)| BackendError::Device(format!("create graphics pipeline: {e}")))?
                [0];
            Ok(Self {
                render_pass,
                set_layout,
                layout,
                pipeline,
                module,
            })
        }
    }
}

/// A device-local image with its memory and view.
struct Target {
    image: vk::Image,
    memory: vk::DeviceMemory,
    view: vk::ImageView,
}

impl Target {
    fn new(
        backend: &VulkanBackend,
        format: vk::Format,
        usage: vk::ImageUsageFlags,
        aspect: vk::ImageAspectFlags,
        extent: vk::Extent2D,
    ) -> Result<Self, BackendError> {
        let shared = &backend.shared;
        let device = &shared.device;
        unsafe {
            let image = device
                .create_image(
                    &vk::ImageCreateInfo::default()
                        .image_type(vk::ImageType::TYPE_2D)
                        .format(format)
                        .extent(extent.into())
                        .mip_levels(1)
                        .array_layers(1)
                        .samples(vk::SampleCountFlags::TYPE_1)
                        .tiling(vk::ImageTiling::OPTIMAL)
                        .usage(usage)
                        .initial_layout(vk::ImageLayout::UNDEFINED),
                    None,
                )
                .map_err(vk_error("create image"))?;
            let needs = device.get_image_memory_requirements(image);
            let memory = shared.allocate(
                needs,
                &[
                    vk::MemoryPropertyFlags::DEVICE_LOCAL,
                    vk::MemoryPropertyFlags::empty(),
                ],
            )?;
            device
                .bind_image_memory(image, memory, 0)
                .map_err(vk_error("bind image memory"))?;
            let view = device
                .create_image_view(
                    &vk::ImageViewCreateInfo::default()
                        .image(image)
                        .view_type(vk::ImageViewType::TYPE_2D)
                        .format(format)
                        .subresource_range(
                            vk::ImageSubresourceRange::default()
                                .aspect_mask(aspect)
                                .level_count(1)
                                .layer_count(1),
                        ),
                    None,
                )
                .map_err(vk_error("create image view"))?;
            Ok(Self {
                image,
                memory,
                view,
            })
        }
    }

    unsafe fn destroy(self, device: &ash::Device) {
        unsafe {
            device.destroy_image_view(self.view, None);
            device.destroy_image(self.image, None);
            device.free_memory(self.memory, None);
        }
    }
}

pub(crate) fn draw(
    backend: &VulkanBackend,
    pass: &RasterPass,
    positions: &VulkanBuffer,
    colors: &VulkanBuffer,
    indices: &VulkanBuffer,
    triangles: u32,
) -> Result<Image, BackendError> {
    if backend.raster.borrow().is_none() {
        *backend.raster.borrow_mut() = Some(RasterPipeline::new(&backend.shared.device)?);
    }
    let raster = backend.raster.borrow();
    let raster = raster.as_ref().expect("built above");
    let device = &backend.shared.device;
    let extent = vk::Extent2D {
        width: pass.width,
        height: pass.height,
    };
    let color = Target::new(
        backend,
        COLOR,
        vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
        vk::ImageAspectFlags::COLOR,
        extent,
    )?;
    let depth = Target::new(
        backend,
        DEPTH,
        vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
        vk::ImageAspectFlags::DEPTH,
        extent,
    )?;
    let result = (|| -> Result<Image, BackendError> {
        let views = [color.view, depth.view];
        let framebuffer = unsafe {
            device
                .create_framebuffer(
                    &vk::FramebufferCreateInfo::default()
                        .render_pass(raster.render_pass)
                        .attachments(&views)
                        .width(pass.width)
                        .height(pass.height)
                        .layers(1),
                    None,
                )
                .map_err(|e| BackendError::Device(format!("create framebuffer: {e}")))?
        };
        let camera = VulkanBuffer::new(&backend.shared, 16, vk::BufferUsageFlags::UNIFORM_BUFFER)?;
        camera.write(bytemuck::cast_slice(&pass.view_projection));
        let pixels = (pass.width * pass.height) as usize;
        let readback = VulkanBuffer::new(&backend.shared, 4 * pixels, STORAGE)?;
        let entries = [
            (0, positions.buffer, false),
            (1, colors.buffer, false),
            (2, camera.buffer, true),
        ];
        let recorded = backend.with_descriptors(raster.set_layout, &entries, |cb, set| unsafe {
            let clear = [
                vk::ClearValue {
                    color: vk::ClearColorValue {
                        float32: [pass.clear[0], pass.clear[1], pass.clear[2], 1.0],
                    },
                },
                vk::ClearValue {
                    depth_stencil: vk::ClearDepthStencilValue {
                        depth: 1.0,
                        stencil: 0,
                    },
                },
            ];
            let area = vk::Rect2D {
                offset: vk::Offset2D { x: 0, y: 0 },
                extent,
            };
            device.cmd_begin_render_pass(
                cb,
                &vk::RenderPassBeginInfo::default()
                    .render_pass(raster.render_pass)
                    .framebuffer(framebuffer)
                    .render_area(area)
                    .clear_values(&clear),
                vk::SubpassContents::INLINE,
            );
            device.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, raster.pipeline);
            device.cmd_set_viewport(
                cb,
                0,
                &[vk::Viewport {
                    x: 0.0,
                    y: 0.0,
                    width: pass.width as f32,
                    height: pass.height as f32,
                    min_depth: 0.0,
                    max_depth: 1.0,
                }],
            );
            device.cmd_set_scissor(cb, 0, &[area]);
            device.cmd_bind_descriptor_sets(
                cb,
                vk::PipelineBindPoint::GRAPHICS,
                raster.layout,
                0,
                &[set],
                &[],
            );
            device.cmd_bind_index_buffer(cb, indices.buffer, 0, vk::IndexType::UINT32);
            device.cmd_draw_indexed(cb, 3 * triangles, 1, 0, 0, 0);
            device.cmd_end_render_pass(cb);
            device.cmd_copy_image_to_buffer(
                cb,
                color.image,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                readback.buffer,
                &[vk::BufferImageCopy::default()
                    .image_subresource(
                        vk::ImageSubresourceLayers::default()
                            .aspect_mask(vk::ImageAspectFlags::COLOR)
                            .layer_count(1),
                    )
                    .image_extent(extent.into())],
            );
        });
        unsafe { device.destroy_framebuffer(framebuffer, None) };
        recorded?;
        let words = readback.read();
        let floats: &[f32] = bytemuck::cast_slice(&words);
        Ok(Image {
            width: pass.width as usize,
            height: pass.height as usize,
            color: floats[..4 * pixels]
                .chunks_exact(4)
                .map(|p| [p[0], p[1], p[2]])
                .collect(),
        })
    })();
    unsafe {
        color.destroy(device);
        depth.destroy(device);
    }
    result
}
