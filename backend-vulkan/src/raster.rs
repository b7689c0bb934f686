//! The raster pass on Vulkan: a render pass with an `R32G32B32A32_SFLOAT` color and a
//! `D32_SFLOAT` depth attachment (cleared to 1, `less`), vertices pulled from the storage
//! buffers by index, no culling, a positive-height viewport (naga flips clip `y`), and a
//! tightly packed copy of the color image into a host-visible buffer. With 4x MSAA the color
//! and depth attachments have 4 samples (the device's standard sample locations) and the
//! subpass resolves the color into a one-sample image of the same format (4x is a required
//! sample count of float color attachments). The clear alpha is 0 and the fragment's 1, so
//! the resolved alpha is each pixel's coverage.

use ash::vk;
use kernel_contract::{BackendError, Image, RasterPass, MSAA_SAMPLES};

use std::rc::Rc;

use crate::device::{
    vk_error, Descriptor, Layouts, ShaderModule, Shared, VulkanBackend, VulkanBuffer, STORAGE,
};

const COLOR: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
const DEPTH: vk::Format = vk::Format::D32_SFLOAT;

/// The render pass and graphics pipeline (size-independent: viewport and scissor dynamic).
/// Destroyed on drop; the pipeline's parts each own their handle, so a failed step leaks
/// nothing.
pub(crate) struct RasterPipeline {
    shared: Rc<Shared>,
    render_pass: vk::RenderPass,
    pipeline: vk::Pipeline,
    layouts: Option<Layouts>,
    module: Option<ShaderModule>,
}

impl Drop for RasterPipeline {
    fn drop(&mut self) {
        // SAFETY: no raster pass is pending (its image readback waited for the pending work, and
        // the backend flushes before it is dropped); null handles (a failed creation) are accepted.
        // Layouts and module drop after this, in field order.
        unsafe {
            self.shared.device.destroy_pipeline(self.pipeline, None);
            self.shared
                .device
                .destroy_render_pass(self.render_pass, None);
        }
    }
}

fn sample_flags(samples: u32) -> vk::SampleCountFlags {
    if samples == MSAA_SAMPLES {
        vk::SampleCountFlags::TYPE_4
    } else {
        vk::SampleCountFlags::TYPE_1
    }
}

impl RasterPipeline {
    /// The pipeline for `samples` samples per pixel (1 or 4).
    pub(crate) fn new(shared: &Rc<Shared>, samples: u32) -> Result<Self, BackendError> {
        let device = &shared.device;
        let count = sample_flags(samples);
        let multisampled = samples > 1;
        let mut this = Self {
            shared: shared.clone(),
            render_pass: vk::RenderPass::null(),
            pipeline: vk::Pipeline::null(),
            layouts: None,
            module: None,
        };
        let module = this
            .module
            .insert(ShaderModule::new(shared, crate::spirv::RASTER)?)
            .module;
        {
            let color = vk::AttachmentDescription::default()
                .format(COLOR)
                .samples(count)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
                .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
                .initial_layout(vk::ImageLayout::UNDEFINED);
            let mut attachments = vec![
                if multisampled {
                    // Only the resolve is kept.
                    color
                        .store_op(vk::AttachmentStoreOp::DONT_CARE)
                        .final_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                } else {
                    color
                        .store_op(vk::AttachmentStoreOp::STORE)
                        .final_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL)
                },
                vk::AttachmentDescription::default()
                    .format(DEPTH)
                    .samples(count)
                    .load_op(vk::AttachmentLoadOp::CLEAR)
                    .store_op(vk::AttachmentStoreOp::DONT_CARE)
                    .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
                    .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
                    .initial_layout(vk::ImageLayout::UNDEFINED)
                    .final_layout(vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL),
            ];
            if multisampled {
                attachments.push(
                    vk::AttachmentDescription::default()
                        .format(COLOR)
                        .samples(vk::SampleCountFlags::TYPE_1)
                        .load_op(vk::AttachmentLoadOp::DONT_CARE)
                        .store_op(vk::AttachmentStoreOp::STORE)
                        .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
                        .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
                        .initial_layout(vk::ImageLayout::UNDEFINED)
                        .final_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL),
                );
            }
            let color_ref = [vk::AttachmentReference {
                attachment: 0,
                layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            }];
            let resolve_ref = [vk::AttachmentReference {
                attachment: 2,
                layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            }];
            let depth_ref = vk::AttachmentReference {
                attachment: 1,
                layout: vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
            };
            let mut subpass = vk::SubpassDescription::default()
                .pipeline_bind_point(vk::PipelineBindPoint::GRAPHICS)
                .color_attachments(&color_ref)
                .depth_stencil_attachment(&depth_ref);
            if multisampled {
                subpass = subpass.resolve_attachments(&resolve_ref);
            }
            let subpass = [subpass];
            // The color writes (and the resolve, done as a color write) finish before the
            // copy that follows the pass.
            let dependencies = [vk::SubpassDependency::default()
                .src_subpass(0)
                .dst_subpass(vk::SUBPASS_EXTERNAL)
                .src_stage_mask(vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT)
                .dst_stage_mask(vk::PipelineStageFlags::TRANSFER)
                .src_access_mask(vk::AccessFlags::COLOR_ATTACHMENT_WRITE)
                .dst_access_mask(vk::AccessFlags::TRANSFER_READ)];
            let info = vk::RenderPassCreateInfo::default()
                .attachments(&attachments)
                .subpasses(&subpass)
                .dependencies(&dependencies);
            // SAFETY: a valid create info; the attachment references index `attachments`.
            this.render_pass = unsafe { device.create_render_pass(&info, None) }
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
            let layout = this.layouts.insert(Layouts::new(shared, &bindings)?).layout;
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
            let multisample =
                vk::PipelineMultisampleStateCreateInfo::default().rasterization_samples(count);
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
                .render_pass(this.render_pass)
                .subpass(0);
            // SAFETY: the module's entry points match the layout (positions, colors, camera
            // at bindings 0, 1, 2) and the render pass's single subpass.
            this.pipeline = unsafe {
                device.create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
            }
            .map_err(|(_, e)| vk_error("create graphics pipeline")(e))?[0];
        }
        Ok(this)
    }

    fn set_layout(&self) -> vk::DescriptorSetLayout {
        self.layouts.as_ref().expect("built in new").set_layout
    }

    fn layout(&self) -> vk::PipelineLayout {
        self.layouts.as_ref().expect("built in new").layout
    }
}

/// A device-local image with its memory and view, destroyed on drop.
struct Target {
    shared: Rc<Shared>,
    image: vk::Image,
    memory: vk::DeviceMemory,
    view: vk::ImageView,
}

impl Drop for Target {
    fn drop(&mut self) {
        // SAFETY: the raster pass using it has completed (its image readback waited for the pending
        // work, and the backend flushes before it is dropped); null handles (a failed creation) are
        // accepted.
        unsafe {
            let device = &self.shared.device;
            device.destroy_image_view(self.view, None);
            device.destroy_image(self.image, None);
            device.free_memory(self.memory, None);
        }
    }
}

impl Target {
    fn new(
        backend: &VulkanBackend,
        format: vk::Format,
        usage: vk::ImageUsageFlags,
        aspect: vk::ImageAspectFlags,
        extent: vk::Extent2D,
        samples: vk::SampleCountFlags,
    ) -> Result<Self, BackendError> {
        let shared = &backend.shared;
        let device = &shared.device;
        let mut this = Self {
            shared: shared.clone(),
            image: vk::Image::null(),
            memory: vk::DeviceMemory::null(),
            view: vk::ImageView::null(),
        };
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(extent.into())
            .mip_levels(1)
            .array_layers(1)
            .samples(samples)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(usage)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: a valid 2D image create info with a non-zero extent.
        this.image =
            unsafe { device.create_image(&info, None) }.map_err(vk_error("create image"))?;
        // SAFETY: the image was just created on this device.
        let needs = unsafe { device.get_image_memory_requirements(this.image) };
        this.memory = shared.allocate(
            needs,
            &[
                vk::MemoryPropertyFlags::DEVICE_LOCAL,
                vk::MemoryPropertyFlags::empty(),
            ],
        )?;
        // SAFETY: fresh memory of a type the image allows, large enough, bound once.
        unsafe { device.bind_image_memory(this.image, this.memory, 0) }
            .map_err(vk_error("bind image memory"))?;
        let info = vk::ImageViewCreateInfo::default()
            .image(this.image)
            .view_type(vk::ImageViewType::TYPE_2D)
            .format(format)
            .subresource_range(
                vk::ImageSubresourceRange::default()
                    .aspect_mask(aspect)
                    .level_count(1)
                    .layer_count(1),
            );
        // SAFETY: the image is bound to memory and has this format and aspect.
        this.view = unsafe { device.create_image_view(&info, None) }
            .map_err(vk_error("create image view"))?;
        Ok(this)
    }
}

/// A framebuffer, destroyed on drop.
struct Framebuffer<'a> {
    device: &'a ash::Device,
    framebuffer: vk::Framebuffer,
}

impl Drop for Framebuffer<'_> {
    fn drop(&mut self) {
        // SAFETY: the render pass using it has completed (its image readback waited for the pending
        // work, and the backend flushes before it is dropped).
        unsafe { self.device.destroy_framebuffer(self.framebuffer, None) };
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
    if !matches!(pass.samples, 1 | MSAA_SAMPLES) {
        return Err(BackendError::Bindings {
            kernel: "raster",
            reason: format!("{} samples per pixel (1 or 4)", pass.samples),
        });
    }
    if !backend.raster.borrow().contains_key(&pass.samples) {
        let pipeline = RasterPipeline::new(&backend.shared, pass.samples)?;
        backend.raster.borrow_mut().insert(pass.samples, pipeline);
    }
    let raster = backend.raster.borrow();
    let raster = raster.get(&pass.samples).expect("built above");
    let device = &backend.shared.device;
    let extent = vk::Extent2D {
        width: pass.width,
        height: pass.height,
    };
    let count = sample_flags(pass.samples);
    // The image copied out: the pass's own color attachment, or the resolve of its samples.
    let color = Target::new(
        backend,
        COLOR,
        vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
        vk::ImageAspectFlags::COLOR,
        extent,
        vk::SampleCountFlags::TYPE_1,
    )?;
    let multisampled = if pass.samples > 1 {
        Some(Target::new(
            backend,
            COLOR,
            vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSIENT_ATTACHMENT,
            vk::ImageAspectFlags::COLOR,
            extent,
            count,
        )?)
    } else {
        None
    };
    let depth = Target::new(
        backend,
        DEPTH,
        vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
        vk::ImageAspectFlags::DEPTH,
        extent,
        count,
    )?;
    {
        let views = match &multisampled {
            Some(samples) => vec![samples.view, depth.view, color.view],
            None => vec![color.view, depth.view],
        };
        let info = vk::FramebufferCreateInfo::default()
            .render_pass(raster.render_pass)
            .attachments(&views)
            .width(pass.width)
            .height(pass.height)
            .layers(1);
        let framebuffer = Framebuffer {
            device,
            // SAFETY: the views match the render pass's attachments in format and extent.
            framebuffer: unsafe { device.create_framebuffer(&info, None) }
                .map_err(vk_error("create framebuffer"))?,
        };
        // TRANSFER_DST: written by a recorded update while compute work is pending.
        let camera = VulkanBuffer::new(
            &backend.shared,
            16,
            vk::BufferUsageFlags::UNIFORM_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
        )?;
        camera.write(bytemuck::cast_slice(&pass.view_projection))?;
        let pixels = (pass.width * pass.height) as usize;
        let readback = VulkanBuffer::new(&backend.shared, 4 * pixels, STORAGE)?;
        let entries = [
            Descriptor::whole(0, positions.buffer, false),
            Descriptor::whole(1, colors.buffer, false),
            Descriptor::whole(2, camera.buffer, true),
        ];
        backend.with_descriptors("raster", raster.set_layout(), &entries, |cb, set| {
            let clear = [
                vk::ClearValue {
                    color: vk::ClearColorValue {
                        // Alpha 0: the resolve's alpha counts the covered samples.
                        float32: [pass.clear[0], pass.clear[1], pass.clear[2], 0.0],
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
            let begin = vk::RenderPassBeginInfo::default()
                .render_pass(raster.render_pass)
                .framebuffer(framebuffer.framebuffer)
                .render_area(area)
                .clear_values(&clear);
            let viewport = vk::Viewport {
                x: 0.0,
                y: 0.0,
                width: pass.width as f32,
                height: pass.height as f32,
                min_depth: 0.0,
                max_depth: 1.0,
            };
            let copy = vk::BufferImageCopy::default()
                .image_subresource(
                    vk::ImageSubresourceLayers::default()
                        .aspect_mask(vk::ImageAspectFlags::COLOR)
                        .layer_count(1),
                )
                .image_extent(extent.into());
            // SAFETY: `cb` is recording; the render pass, framebuffer, pipeline, set, index
            // buffer (3 * triangles indices, checked by the pipeline's layout of the scene)
            // and readback buffer (4 floats per pixel) live until the submission completes;
            // the pass leaves the color image in TRANSFER_SRC_OPTIMAL for the copy.
            unsafe {
                device.cmd_begin_render_pass(cb, &begin, vk::SubpassContents::INLINE);
                device.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, raster.pipeline);
                device.cmd_set_viewport(cb, 0, &[viewport]);
                device.cmd_set_scissor(cb, 0, &[area]);
                device.cmd_bind_descriptor_sets(
                    cb,
                    vk::PipelineBindPoint::GRAPHICS,
                    raster.layout(),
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
                    &[copy],
                );
            }
        })?;
        let words = readback.read()?;
        let floats: &[f32] = bytemuck::cast_slice(&words);
        Ok(Image {
            width: pass.width as usize,
            height: pass.height as usize,
            color: floats[..4 * pixels]
                .chunks_exact(4)
                .map(|p| [p[0], p[1], p[2]])
                .collect(),
            coverage: floats[..4 * pixels].chunks_exact(4).map(|p| p[3]).collect(),
        })
    }
}
