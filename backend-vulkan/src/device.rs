//! Instance, device, memory, buffers, compute pipelines, dispatch and readback.

use std::cell::RefCell;
use std::collections::HashMap;
use std::ffi::{c_void, CStr};
use std::rc::Rc;
use std::sync::Mutex;

use ash::vk;
use gpu_kernels::dispatch as kernels;
use kernel_contract::kernels::{LOG_TABLE, OL_TABLE, PARAMS_BINDING};
use kernel_contract::{AdapterInfo, Backend, BackendError, Dispatch, Image, Kernel, RasterPass};

use crate::spirv;

/// Set to `1` to run with the Khronos validation layer.
pub const VALIDATION_ENV: &str = "PRT_VULKAN_VALIDATION";

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

pub(crate) fn vk_error(what: &str) -> impl Fn(vk::Result) -> BackendError + '_ {
    move |e| BackendError::Device(format!("{what}: {e}"))
}

/// What outlives every buffer: the loader, instance, device and queue.
pub(crate) struct Shared {
    _entry: ash::Entry,
    instance: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) memory: vk::PhysicalDeviceMemoryProperties,
    pub(crate) command_pool: vk::CommandPool,
    pub(crate) fence: vk::Fence,
    messages: Box<Mutex<Vec<String>>>,
}

impl Drop for Shared {
    fn drop(&mut self) {
        unsafe {
            let _ = self.device.device_wait_idle();
            self.device.destroy_fence(self.fence, None);
            self.device.destroy_command_pool(self.command_pool, None);
            self.device.destroy_device(None);
            if let Some((utils, messenger)) = self.debug.take() {
                utils.destroy_debug_utils_messenger(messenger, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

impl Shared {
    /// Allocates memory for `needs` of the first memory type that has one of `preferred`
    /// (tried in order) among the types `needs` allows.
    pub(crate) fn allocate(
        &self,
        needs: vk::MemoryRequirements,
        preferred: &[vk::MemoryPropertyFlags],
    ) -> Result<vk::DeviceMemory, BackendError> {
        let kind = preferred
            .iter()
            .find_map(|&wanted| {
                (0..self.memory.memory_type_count).find(|&i| {
                    needs.memory_type_bits & (1 << i) != 0
                        && self.memory.memory_types[i as usize]
                            .property_flags
                            .contains(wanted)
                })
            })
            .ok_or_else(|| BackendError::Device(format!("no memory type with {preferred:?}")))?;
        unsafe {
            self.device.allocate_memory(
                &vk::MemoryAllocateInfo::default()
                    .allocation_size(needs.size)
                    .memory_type_index(kind),
                None,
            )
        }
        .map_err(vk_error("allocate memory"))
    }

    /// Records with `record` into a fresh command buffer, submits it and waits.
    pub(crate) fn run(&self, record: impl FnOnce(vk::CommandBuffer)) -> Result<(), BackendError> {
        unsafe {
            let info = vk::CommandBufferAllocateInfo::default()
                .command_pool(self.command_pool)
                .level(vk::CommandBufferLevel::PRIMARY)
                .command_buffer_count(1);
            let buffer = self
                .device
                .allocate_command_buffers(&info)
                .map_err(vk_error("allocate command buffer"))?[0];
            self.device
                .begin_command_buffer(
                    buffer,
                    &vk::CommandBufferBeginInfo::default()
                        .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                )
                .map_err(vk_error("begin command buffer"))?;
            record(buffer);
            // Shader and transfer writes become visible to the host and to later commands.
            let barrier = vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::SHADER_WRITE | vk::AccessFlags::TRANSFER_WRITE)
                .dst_access_mask(
                    vk::AccessFlags::HOST_READ
                        | vk::AccessFlags::SHADER_READ
                        | vk::AccessFlags::INDEX_READ,
                );
            self.device.cmd_pipeline_barrier(
                buffer,
                vk::PipelineStageFlags::COMPUTE_SHADER
                    | vk::PipelineStageFlags::TRANSFER
                    | vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
                vk::PipelineStageFlags::HOST
                    | vk::PipelineStageFlags::COMPUTE_SHADER
                    | vk::PipelineStageFlags::VERTEX_INPUT
                    | vk::PipelineStageFlags::VERTEX_SHADER,
                vk::DependencyFlags::empty(),
                &[barrier],
                &[],
                &[],
            );
            self.device
                .end_command_buffer(buffer)
                .map_err(vk_error("end command buffer"))?;
            let buffers = [buffer];
            let submit = vk::SubmitInfo::default().command_buffers(&buffers);
            self.device
                .queue_submit(self.queue, &[submit], self.fence)
                .map_err(vk_error("queue submit"))?;
            let waited = self
                .device
                .wait_for_fences(&[self.fence], true, u64::MAX)
                .map_err(vk_error("wait for fence"));
            self.device
                .reset_fences(&[self.fence])
                .map_err(vk_error("reset fence"))?;
            self.device
                .free_command_buffers(self.command_pool, &buffers);
            waited
        }
    }
}

unsafe extern "system" fn on_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _kind: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    let text = unsafe {
        let data = &*data;
        if data.p_message.is_null() {
            String::from("(no message)")
        } else {
            CStr::from_ptr(data.p_message)
                .to_string_lossy()
                .into_owned()
        }
    };
    let messages = unsafe { &*(user as *const Mutex<Vec<String>>) };
    if let Ok(mut list) = messages.lock() {
        list.push(format!("{severity:?}: {text}"));
    }
    vk::FALSE
}

/// The descriptor set layout of `bindings` and a pipeline layout with that one set.
pub(crate) fn layouts(
    device: &ash::Device,
    bindings: &[vk::DescriptorSetLayoutBinding],
) -> Result<(vk::DescriptorSetLayout, vk::PipelineLayout), BackendError> {
    unsafe {
        let set_layout = device
            .create_descriptor_set_layout(
                &vk::DescriptorSetLayoutCreateInfo::default().bindings(bindings),
                None,
            )
            .map_err(vk_error("create descriptor set layout"))?;
        let set_layouts = [set_layout];
        match device.create_pipeline_layout(
            &vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts),
            None,
        ) {
            Ok(layout) => Ok((set_layout, layout)),
            Err(e) => {
                device.destroy_descriptor_set_layout(set_layout, None);
                Err(BackendError::Device(format!("create pipeline layout: {e}")))
            }
        }
    }
}

/// A buffer of 32-bit words in host-visible memory, mapped for its life.
pub struct VulkanBuffer {
    shared: Rc<Shared>,
    pub(crate) buffer: vk::Buffer,
    memory: vk::DeviceMemory,
    mapped: *mut u32,
    pub(crate) words: usize,
}

impl Drop for VulkanBuffer {
    fn drop(&mut self) {
        unsafe {
            self.shared.device.unmap_memory(self.memory);
            self.shared.device.destroy_buffer(self.buffer, None);
            self.shared.device.free_memory(self.memory, None);
        }
    }
}

impl VulkanBuffer {
    pub(crate) fn new(
        shared: &Rc<Shared>,
        words: usize,
        usage: vk::BufferUsageFlags,
    ) -> Result<Self, BackendError> {
        let words = words.max(1);
        unsafe {
            let device = &shared.device;
            let buffer = device
                .create_buffer(
                    &vk::BufferCreateInfo::default()
                        .size(4 * words as u64)
                        .usage(usage)
                        .sharing_mode(vk::SharingMode::EXCLUSIVE),
                    None,
                )
                .map_err(vk_error("create buffer"))?;
            let needs = device.get_buffer_memory_requirements(buffer);
            let memory = shared.allocate(
                needs,
                &[vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT],
            )?;
            device
                .bind_buffer_memory(buffer, memory, 0)
                .map_err(vk_error("bind buffer memory"))?;
            let mapped = device
                .map_memory(memory, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty())
                .map_err(vk_error("map memory"))? as *mut u32;
            std::ptr::write_bytes(mapped, 0, words);
            Ok(Self {
                shared: shared.clone(),
                buffer,
                memory,
                mapped,
                words,
            })
        }
    }

    pub(crate) fn write(&self, data: &[u32]) {
        unsafe { std::ptr::copy_nonoverlapping(data.as_ptr(), self.mapped, data.len()) }
    }

    pub(crate) fn read(&self) -> Vec<u32> {
        unsafe { std::slice::from_raw_parts(self.mapped, self.words).to_vec() }
    }
}

/// One order's sphere log table, OL table and inside-sphere DC log.
type Tables = (Rc<VulkanBuffer>, Rc<VulkanBuffer>, f32);

/// A compute pipeline with its layouts and module.
struct ComputePipeline {
    pipeline: vk::Pipeline,
    layout: vk::PipelineLayout,
    set_layout: vk::DescriptorSetLayout,
    module: vk::ShaderModule,
    bindings: Vec<(u32, bool)>,
}

/// The Vulkan backend.
pub struct VulkanBackend {
    pub(crate) shared: Rc<Shared>,
    name: String,
    driver: String,
    pipelines: RefCell<HashMap<(&'static str, u32), ComputePipeline>>,
    tables: RefCell<HashMap<u32, Tables>>,
    pub(crate) raster: RefCell<Option<crate::raster::RasterPipeline>>,
    params: VulkanBuffer,
    placeholder: VulkanBuffer,
    /// `maxStorageBufferRange`: every buffer may be bound as a storage buffer whole.
    max_storage_range: u64,
}

/// Every buffer the pipelines create can be a storage buffer, the index buffer, or a copy end.
pub(crate) const STORAGE: vk::BufferUsageFlags = vk::BufferUsageFlags::from_raw(
    vk::BufferUsageFlags::STORAGE_BUFFER.as_raw()
        | vk::BufferUsageFlags::INDEX_BUFFER.as_raw()
        | vk::BufferUsageFlags::TRANSFER_SRC.as_raw()
        | vk::BufferUsageFlags::TRANSFER_DST.as_raw(),
);

impl Drop for VulkanBackend {
    fn drop(&mut self) {
        let device = &self.shared.device;
        unsafe {
            let _ = device.device_wait_idle();
            for (_, p) in self.pipelines.borrow_mut().drain() {
                device.destroy_pipeline(p.pipeline, None);
                device.destroy_pipeline_layout(p.layout, None);
                device.destroy_descriptor_set_layout(p.set_layout, None);
                device.destroy_shader_module(p.module, None);
            }
            if let Some(r) = self.raster.borrow_mut().take() {
                r.destroy(device);
            }
        }
    }
}

impl VulkanBackend {
    /// Opens the first Vulkan device with a graphics and compute queue (a GPU, or lavapipe),
    /// with the validation layer when [`VALIDATION_ENV`] is `1`.
    pub fn new() -> Result<Self, BackendError> {
        Self::with_validation(std::env::var(VALIDATION_ENV).is_ok_and(|v| v == "1"))
    }

    /// [`Self::new`] with the validation layer on or off whatever the environment says.
    pub fn with_validation(validation: bool) -> Result<Self, BackendError> {
        unsafe {
            let entry = ash::Entry::load()
                .map_err(|e| BackendError::NoAdapter(format!("no Vulkan loader: {e}")))?;
            let mut layers = Vec::new();
            let mut extensions = Vec::new();
            if validation {
                let available = entry
                    .enumerate_instance_layer_properties()
                    .map_err(vk_error("enumerate layers"))?;
                if !available
                    .iter()
                    .any(|l| l.layer_name_as_c_str() == Ok(VALIDATION_LAYER))
                {
                    return Err(BackendError::Device(format!(
                        "{VALIDATION_ENV}=1 but {} is not installed (Debian: vulkan-validationlayers)",
                        VALIDATION_LAYER.to_string_lossy()
                    )));
                }
                layers.push(VALIDATION_LAYER.as_ptr());
                extensions.push(ash::ext::debug_utils::NAME.as_ptr());
            }
            let app = vk::ApplicationInfo::default()
                .application_name(c"prt")
                .api_version(vk::API_VERSION_1_2);
            let instance = entry
                .create_instance(
                    &vk::InstanceCreateInfo::default()
                        .application_info(&app)
                        .enabled_layer_names(&layers)
                        .enabled_extension_names(&extensions),
                    None,
                )
                .map_err(|e| BackendError::NoAdapter(format!("create instance: {e}")))?;
            let messages: Box<Mutex<Vec<String>>> = Box::new(Mutex::new(Vec::new()));
            let debug = if validation {
                let utils = ash::ext::debug_utils::Instance::new(&entry, &instance);
                let info = vk::DebugUtilsMessengerCreateInfoEXT::default()
                    .message_severity(
                        vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                            | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
                    )
                    .message_type(
                        vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                            | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                            | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
                    )
                    .pfn_user_callback(Some(on_message))
                    .user_data(&*messages as *const Mutex<Vec<String>> as *mut c_void);
                let messenger = utils
                    .create_debug_utils_messenger(&info, None)
                    .map_err(vk_error("create debug messenger"))?;
                Some((utils, messenger))
            } else {
                None
            };
            let devices = instance
                .enumerate_physical_devices()
                .map_err(|e| BackendError::NoAdapter(format!("enumerate devices: {e}")))?;
            let wanted = vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE;
            let chosen = devices.iter().find_map(|&d| {
                instance
                    .get_physical_device_queue_family_properties(d)
                    .iter()
                    .position(|q| q.queue_flags.contains(wanted))
                    .map(|family| (d, family as u32))
            });
            let Some((physical, family)) = chosen else {
                if let Some((utils, messenger)) = &debug {
                    utils.destroy_debug_utils_messenger(*messenger, None);
                }
                instance.destroy_instance(None);
                return Err(BackendError::NoAdapter(
                    "no Vulkan device with a graphics and compute queue".into(),
                ));
            };
            let properties = instance.get_physical_device_properties(physical);
            let name = properties
                .device_name_as_c_str()
                .map(|c| c.to_string_lossy().into_owned())
                .unwrap_or_default();
            let priorities = [1.0f32];
            let queues = [vk::DeviceQueueCreateInfo::default()
                .queue_family_index(family)
                .queue_priorities(&priorities)];
            let device = instance
                .create_device(
                    physical,
                    &vk::DeviceCreateInfo::default().queue_create_infos(&queues),
                    None,
                )
                .map_err(vk_error("create device"))?;
            let queue = device.get_device_queue(family, 0);
            let command_pool = device
                .create_command_pool(
                    &vk::CommandPoolCreateInfo::default().queue_family_index(family),
                    None,
                )
                .map_err(vk_error("create command pool"))?;
            let fence = device
                .create_fence(&vk::FenceCreateInfo::default(), None)
                .map_err(vk_error("create fence"))?;
            let shared = Rc::new(Shared {
                _entry: entry,
                memory: instance.get_physical_device_memory_properties(physical),
                instance,
                debug,
                device,
                queue,
                command_pool,
                fence,
                messages,
            });
            let params = VulkanBuffer::new(&shared, 8, vk::BufferUsageFlags::UNIFORM_BUFFER)?;
            let placeholder = VulkanBuffer::new(&shared, 4, STORAGE)?;
            let version = properties.driver_version;
            Ok(Self {
                name,
                driver: format!(
                    "Vulkan {}.{}, driver {version:#x}",
                    vk::api_version_major(properties.api_version),
                    vk::api_version_minor(properties.api_version)
                ),
                shared,
                pipelines: RefCell::new(HashMap::new()),
                tables: RefCell::new(HashMap::new()),
                raster: RefCell::new(None),
                params,
                placeholder,
                max_storage_range: properties.limits.max_storage_buffer_range as u64,
            })
        }
    }

    /// What the validation layer reported so far (empty without [`VALIDATION_ENV`]).
    pub fn validation_messages(&self) -> Vec<String> {
        self.shared
            .messages
            .lock()
            .map(|m| m.clone())
            .unwrap_or_default()
    }

    /// Whether the validation layer is on.
    pub fn validating(&self) -> bool {
        self.shared.debug.is_some()
    }

    /// Proves the layer is live: makes one invalid call (a buffer of size 0, against
    /// VUID-VkBufferCreateInfo-size-00912) and returns the messages it produced.
    pub fn provoke_validation_message(&self) -> Vec<String> {
        let before = self.validation_messages().len();
        unsafe {
            let info = vk::BufferCreateInfo::default()
                .size(0)
                .usage(vk::BufferUsageFlags::STORAGE_BUFFER)
                .sharing_mode(vk::SharingMode::EXCLUSIVE);
            if let Ok(buffer) = self.shared.device.create_buffer(&info, None) {
                self.shared.device.destroy_buffer(buffer, None);
            }
        }
        let messages = self.validation_messages();
        let fresh = messages[before..].to_vec();
        if let Ok(mut list) = self.shared.messages.lock() {
            list.truncate(before);
        }
        fresh
    }

    fn with_pipeline<R>(
        &self,
        kernel: &Kernel,
        f: impl FnOnce(&ComputePipeline) -> R,
    ) -> Result<R, BackendError> {
        if let Some(e) = kernels::unsupported(kernel) {
            return Err(e);
        }
        let order = kernels::module_order(kernel);
        let key = (kernel.name(), order);
        if !self.pipelines.borrow().contains_key(&key) {
            let pipeline = self.build_pipeline(kernel, order)?;
            self.pipelines.borrow_mut().insert(key, pipeline);
        }
        Ok(f(&self.pipelines.borrow()[&key]))
    }

    fn build_pipeline(&self, kernel: &Kernel, order: u32) -> Result<ComputePipeline, BackendError> {
        let code = spirv::COMPUTE
            .iter()
            .find(|(n, o, _)| *n == kernel.name() && *o == order)
            .map(|(_, _, c)| *c)
            .ok_or_else(|| BackendError::Device(format!("no SPIR-V for {}", kernel.name())))?;
        let device = &self.shared.device;
        let bindings = kernels::bindings_of_module(kernel);
        unsafe {
            let module = crate::raster::shader_module(device, code)?;
            let layout_bindings: Vec<vk::DescriptorSetLayoutBinding> = bindings
                .iter()
                .map(|&(binding, uniform)| {
                    vk::DescriptorSetLayoutBinding::default()
                        .binding(binding)
                        .descriptor_type(if uniform {
                            vk::DescriptorType::UNIFORM_BUFFER
                        } else {
                            vk::DescriptorType::STORAGE_BUFFER
                        })
                        .descriptor_count(1)
                        .stage_flags(vk::ShaderStageFlags::COMPUTE)
                })
                .collect();
            let (set_layout, layout) = layouts(device, &layout_bindings)?;
            let stage = vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::COMPUTE)
                .module(module)
                .name(c"main");
            let info = vk::ComputePipelineCreateInfo::default()
                .stage(stage)
                .layout(layout);
            let pipeline = device
                .create_compute_pipelines(vk::PipelineCache::null(), &[info], None)
                .map_err(|(_, e)| BackendError::Device(format!("{}: {e}", kernel.name())))?[0];
            Ok(ComputePipeline {
                pipeline,
                layout,
                set_layout,
                module,
                bindings,
            })
        }
    }

    fn tables(
        &self,
        order: u32,
    ) -> Result<(Rc<VulkanBuffer>, Rc<VulkanBuffer>, f32), BackendError> {
        if let Some(t) = self.tables.borrow().get(&order) {
            return Ok(t.clone());
        }
        let t = kernels::table_data(order);
        let upload = |data: &[f32]| -> Result<Rc<VulkanBuffer>, BackendError> {
            let buffer = VulkanBuffer::new(&self.shared, data.len(), STORAGE)?;
            buffer.write(bytemuck::cast_slice(data));
            Ok(Rc::new(buffer))
        };
        let entry = (upload(&t.log_table)?, upload(&t.ol_table)?, t.inside_dc);
        self.tables.borrow_mut().insert(order, entry.clone());
        Ok(entry)
    }

    /// Writes a descriptor set of `entries` `(binding, buffer, uniform)` and runs `record`
    /// with it bound (descriptor pool created and destroyed around the submission).
    pub(crate) fn with_descriptors(
        &self,
        set_layout: vk::DescriptorSetLayout,
        entries: &[(u32, vk::Buffer, bool)],
        record: impl FnOnce(vk::CommandBuffer, vk::DescriptorSet),
    ) -> Result<(), BackendError> {
        let device = &self.shared.device;
        unsafe {
            let uniforms = entries.iter().filter(|e| e.2).count() as u32;
            let storage = entries.len() as u32 - uniforms;
            let mut sizes = Vec::new();
            if storage > 0 {
                sizes.push(vk::DescriptorPoolSize {
                    ty: vk::DescriptorType::STORAGE_BUFFER,
                    descriptor_count: storage,
                });
            }
            if uniforms > 0 {
                sizes.push(vk::DescriptorPoolSize {
                    ty: vk::DescriptorType::UNIFORM_BUFFER,
                    descriptor_count: uniforms,
                });
            }
            let pool = device
                .create_descriptor_pool(
                    &vk::DescriptorPoolCreateInfo::default()
                        .max_sets(1)
                        .pool_sizes(&sizes),
                    None,
                )
                .map_err(vk_error("create descriptor pool"))?;
            let layouts = [set_layout];
            let set = match device.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default()
                    .descriptor_pool(pool)
                    .set_layouts(&layouts),
            ) {
                Ok(sets) => sets[0],
                Err(e) => {
                    device.destroy_descriptor_pool(pool, None);
                    return Err(BackendError::Device(format!(
                        "allocate descriptor set: {e}"
                    )));
                }
            };
            let infos: Vec<[vk::DescriptorBufferInfo; 1]> = entries
                .iter()
                .map(|&(_, buffer, _)| {
                    [vk::DescriptorBufferInfo {
                        buffer,
                        offset: 0,
                        range: vk::WHOLE_SIZE,
                    }]
                })
                .collect();
            let writes: Vec<vk::WriteDescriptorSet> = entries
                .iter()
                .zip(&infos)
                .map(|(&(binding, _, uniform), info)| {
                    vk::WriteDescriptorSet::default()
                        .dst_set(set)
                        .dst_binding(binding)
                        .descriptor_type(if uniform {
                            vk::DescriptorType::UNIFORM_BUFFER
                        } else {
                            vk::DescriptorType::STORAGE_BUFFER
                        })
                        .buffer_info(info)
                })
                .collect();
            device.update_descriptor_sets(&writes, &[]);
            let result = self.shared.run(|cb| record(cb, set));
            device.destroy_descriptor_pool(pool, None);
            result
        }
    }
}

impl Backend for VulkanBackend {
    type Buffer = VulkanBuffer;

    fn adapter_info(&self) -> AdapterInfo {
        AdapterInfo {
            backend: "vulkan",
            device: self.name.clone(),
            driver: self.driver.clone(),
        }
    }

    fn create_buffer(
        &self,
        label: &'static str,
        words: usize,
    ) -> Result<VulkanBuffer, BackendError> {
        BackendError::check_size(label, words, self.max_storage_range)?;
        VulkanBuffer::new(&self.shared, words, STORAGE)
    }

    fn write_buffer(&self, buffer: &VulkanBuffer, data: &[u32]) -> Result<(), BackendError> {
        if data.len() > buffer.words {
            return Err(BackendError::Device(format!(
                "writing {} words into a buffer of {}",
                data.len(),
                buffer.words
            )));
        }
        buffer.write(data);
        Ok(())
    }

    fn read_buffer(&self, buffer: &VulkanBuffer) -> Result<Vec<u32>, BackendError> {
        Ok(buffer.read())
    }

    fn supports(&self, kernel: &Kernel) -> bool {
        kernels::unsupported(kernel).is_none()
    }

    fn prepare(&self, kernel: &Kernel) -> Result<(), BackendError> {
        self.with_pipeline(kernel, |_| ())?;
        if matches!(kernel, Kernel::AccumulateLog(_) | Kernel::Exp { .. }) {
            self.tables(kernels::module_order(kernel))?;
        }
        Ok(())
    }

    fn dispatch(&self, dispatch: &Dispatch<'_, VulkanBuffer>) -> Result<(), BackendError> {
        let (kernel, items) = (dispatch.kernel(), dispatch.items());
        if items == 0 {
            return Ok(());
        }
        let order = kernels::module_order(kernel);
        let tables = match kernel.table() {
            Some(_) => Some(self.tables(order)?),
            None => None,
        };
        let inside_dc = tables.as_ref().map_or(0.0, |t| t.2);
        self.params.write(&kernel.params_block(items, inside_dc)?);
        let (pipeline, layout, set_layout, module_bindings) = self.with_pipeline(kernel, |p| {
            (p.pipeline, p.layout, p.set_layout, p.bindings.clone())
        })?;
        // Slot k is binding k; an optional binding left out gets the placeholder.
        let slots: Vec<Option<&VulkanBuffer>> = dispatch.slots().map(|(_, b)| b).collect();
        let entries: Vec<(u32, vk::Buffer, bool)> = module_bindings
            .into_iter()
            .map(|(binding, uniform)| {
                let buffer = if binding == PARAMS_BINDING {
                    self.params.buffer
                } else if binding == LOG_TABLE.binding && kernel.table() == Some(LOG_TABLE) {
                    tables.as_ref().expect("accumulate has tables").0.buffer
                } else if binding == OL_TABLE.binding && kernel.table() == Some(OL_TABLE) {
                    tables.as_ref().expect("exp has tables").1.buffer
                } else {
                    slots
                        .get(binding as usize)
                        .copied()
                        .flatten()
                        .unwrap_or(&self.placeholder)
                        .buffer
                };
                (binding, buffer, uniform)
            })
            .collect();
        let device = &self.shared.device;
        self.with_descriptors(set_layout, &entries, |cb, set| unsafe {
            device.cmd_bind_pipeline(cb, vk::PipelineBindPoint::COMPUTE, pipeline);
            device.cmd_bind_descriptor_sets(
                cb,
                vk::PipelineBindPoint::COMPUTE,
                layout,
                0,
                &[set],
                &[],
            );
            device.cmd_dispatch(cb, items.div_ceil(64), 1, 1);
        })
    }

    fn raster(
        &self,
        pass: &RasterPass,
        positions: &VulkanBuffer,
        colors: &VulkanBuffer,
        indices: &VulkanBuffer,
        triangles: u32,
    ) -> Result<Image, BackendError> {
        crate::raster::draw(self, pass, positions, colors, indices, triangles)
    }

    fn sync(&self) -> Result<(), BackendError> {
        Ok(())
    }
}
