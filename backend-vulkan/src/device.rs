//! Instance, device, memory, buffers, compute pipelines, dispatch and readback.
//!
//! Work is recorded into one pending command buffer, a memory barrier after every command,
//! and submitted (then waited on) only when the host needs a result: a readback, `sync`,
//! a buffer destroyed while work is pending, or a full parameter ring. A frame is one
//! submission and one wait. Each dispatch's parameter block has its own slot of a
//! host-visible uniform ring (at `minUniformBufferOffsetAlignment`), written by the host
//! before the slot is recorded; buffer writes while work is pending are recorded
//! (`vkCmdUpdateBuffer`), so they land in program order.
//!
//! Every Vulkan object is owned by a Rust value whose `Drop` destroys it, and each such value
//! exists from the moment its first handle is created (later handles start null, which every
//! `vkDestroy*` and `vkFree*` accepts), so an early return at any step leaks nothing.

use std::cell::{Cell, RefCell};
use std::collections::HashMap;
use std::ffi::{c_void, CStr};
use std::rc::Rc;
use std::sync::Mutex;

use ash::vk;
use gpu_kernels::dispatch as kernels;
use kernel_contract::kernels::{LOG_TABLE, PARAMS_BINDING};
use kernel_contract::{
    AdapterInfo, Backend, BackendError, Dispatch, Image, Kernel, RasterPass, SubmitCounts,
};

use crate::spirv;

/// Set to `1` to run with the Khronos validation layer.
pub const VALIDATION_ENV: &str = "PRT_VULKAN_VALIDATION";

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// The typed error of a failed call `what`: out of memory and device loss are told apart,
/// and the `vk::Result` is kept as the source.
pub(crate) fn vk_error(what: &str) -> impl Fn(vk::Result) -> BackendError + '_ {
    move |result| {
        let what = what.to_string();
        let source = Box::new(result);
        match result {
            vk::Result::ERROR_OUT_OF_DEVICE_MEMORY | vk::Result::ERROR_OUT_OF_HOST_MEMORY => {
                BackendError::OutOfMemory { what, source }
            }
            vk::Result::ERROR_DEVICE_LOST => BackendError::DeviceLost { what, source },
            _ => BackendError::Api { what, source },
        }
    }
}

/// The loader, the instance and the validation messenger with its message log.
struct Instance {
    instance: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    /// Read by [`on_message`] through the messenger's user data: boxed so it does not move,
    /// and dropped after the messenger (fields drop after `Drop::drop`).
    messages: Box<Mutex<Vec<String>>>,
    /// The loaded library; dropped last.
    _entry: ash::Entry,
}

impl Drop for Instance {
    fn drop(&mut self) {
        if let Some((utils, messenger)) = self.debug.take() {
            // SAFETY: the messenger was created from this instance and is destroyed once.
            unsafe { utils.destroy_debug_utils_messenger(messenger, None) };
        }
        // SAFETY: every child of the instance is gone: the device is destroyed by
        // `Shared::drop`, which runs before `Shared`'s `instance` field is dropped.
        unsafe { self.instance.destroy_instance(None) };
    }
}

/// What outlives every buffer: the device, its queue and the instance under it.
pub(crate) struct Shared {
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) memory: vk::PhysicalDeviceMemoryProperties,
    pub(crate) command_pool: vk::CommandPool,
    pub(crate) fence: vk::Fence,
    /// Work recorded and not yet submitted (see [`Shared::record`]).
    pending: RefCell<Option<Batch>>,
    /// The compute dispatches' descriptor sets, written once and reused (see [`SetCache`]).
    sets: RefCell<SetCache>,
    /// Storage buffers live in device-local memory, written and read through staging copies
    /// (a device with separate memory: see [`MEMORY_ENV`]); else host-visible and mapped.
    pub(crate) device_local: bool,
    counts: Cell<SubmitCounts>,
    /// Timestamp queries (a begin and an end per timed pass) and nanoseconds per tick,
    /// where the queue has them.
    pub(crate) timestamps: Option<(vk::QueryPool, f64)>,
    /// The last submission's pass times.
    device_times: RefCell<Option<Vec<(&'static str, f64)>>>,
    /// Dropped after the device (field order).
    instance: Instance,
}

/// A command buffer being recorded and the descriptor pools its sets came from (destroyed
/// once the submission has completed).
struct Batch {
    buffer: vk::CommandBuffer,
    pools: Vec<vk::DescriptorPool>,
    /// Staging buffers of the recorded copies, dropped once the submission completes.
    staging: Vec<VulkanBuffer>,
    /// The name of each timed pass, in order (two queries each).
    timed: Vec<&'static str>,
}

/// Timed passes per submission (two queries each); more are split into submissions.
const TIMED_PASSES: u32 = PARAMS_SLOTS as u32 + 1;

impl Drop for Shared {
    fn drop(&mut self) {
        // SAFETY: the last `Rc<Shared>` is going, so no buffer, pipeline or command buffer of
        // this device is left; waiting for idle first makes sure nothing is pending. The
        // pool and fence may be null (set-up failed before them), which destroy accepts.
        unsafe {
            let _ = self.device.device_wait_idle();
            // Recorded work never submitted: its pools go (the command buffer goes with the
            // command pool).
            if let Some(batch) = self.pending.get_mut().take() {
                for pool in batch.pools {
                    self.device.destroy_descriptor_pool(pool, None);
                }
            }
            // The cached sets go with their pools.
            for pool in self.sets.get_mut().pools.drain(..) {
                self.device.destroy_descriptor_pool(pool, None);
            }
            if let Some((pool, _)) = self.timestamps {
                self.device.destroy_query_pool(pool, None);
            }
            self.device.destroy_fence(self.fence, None);
            self.device.destroy_command_pool(self.command_pool, None);
            self.device.destroy_device(None);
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
        let info = vk::MemoryAllocateInfo::default()
            .allocation_size(needs.size)
            .memory_type_index(kind);
        // SAFETY: a valid allocate info for a memory type of this device.
        unsafe { self.device.allocate_memory(&info, None) }.map_err(vk_error("allocate memory"))
    }

    /// Records with `record` into the pending command buffer (begun if there is none),
    /// followed by a barrier that makes its shader, transfer and attachment writes visible
    /// to every later command. Nothing is submitted until [`Shared::flush`].
    pub(crate) fn record(
        &self,
        record: impl FnOnce(vk::CommandBuffer),
    ) -> Result<(), BackendError> {
        let buffer = self.begin()?;
        record(buffer);
        self.barrier(
            buffer,
            vk::PipelineStageFlags::COMPUTE_SHADER
                | vk::PipelineStageFlags::VERTEX_INPUT
                | vk::PipelineStageFlags::VERTEX_SHADER
                | vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::SHADER_READ
                | vk::AccessFlags::SHADER_WRITE
                | vk::AccessFlags::INDEX_READ
                | vk::AccessFlags::TRANSFER_READ
                | vk::AccessFlags::TRANSFER_WRITE,
        );
        Ok(())
    }

    /// The pending command buffer, begun (its timestamp queries reset) if there is none.
    fn begin(&self) -> Result<vk::CommandBuffer, BackendError> {
        if self.pending.borrow().is_none() {
            let info = vk::CommandBufferAllocateInfo::default()
                .command_pool(self.command_pool)
                .level(vk::CommandBufferLevel::PRIMARY)
                .command_buffer_count(1);
            // SAFETY: the pool belongs to this device; the backend is single-threaded (it
            // holds `Rc`s), so the pool is never used from two threads.
            let buffer = unsafe { self.device.allocate_command_buffers(&info) }
                .map_err(vk_error("allocate command buffer"))?[0];
            let begin = vk::CommandBufferBeginInfo::default()
                .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
            // SAFETY: a freshly allocated primary command buffer in the initial state.
            if let Err(e) = unsafe { self.device.begin_command_buffer(buffer, &begin) } {
                // SAFETY: never submitted.
                unsafe {
                    self.device
                        .free_command_buffers(self.command_pool, &[buffer])
                };
                return Err(vk_error("begin command buffer")(e));
            }
            if let Some((queries, _)) = self.timestamps {
                // SAFETY: the buffer is recording, outside a render pass; the pool has
                // 2 * TIMED_PASSES queries.
                unsafe {
                    self.device
                        .cmd_reset_query_pool(buffer, queries, 0, 2 * TIMED_PASSES)
                };
            }
            *self.pending.borrow_mut() = Some(Batch {
                buffer,
                pools: Vec::new(),
                staging: Vec::new(),
                timed: Vec::new(),
            });
        }
        Ok(self.pending.borrow().as_ref().expect("begun above").buffer)
    }

    /// [`Shared::record`] between two timestamps named `name` (where the queue has them;
    /// a full query pool submits first).
    pub(crate) fn record_timed(
        &self,
        name: &'static str,
        record: impl FnOnce(vk::CommandBuffer),
    ) -> Result<(), BackendError> {
        let Some((queries, _)) = self.timestamps else {
            return self.record(record);
        };
        if self
            .pending
            .borrow()
            .as_ref()
            .is_some_and(|b| b.timed.len() as u32 == TIMED_PASSES)
        {
            self.flush()?;
        }
        self.begin()?;
        let first = {
            let mut pending = self.pending.borrow_mut();
            let batch = pending.as_mut().expect("begun above");
            batch.timed.push(name);
            2 * (batch.timed.len() as u32 - 1)
        };
        let device = &self.device;
        self.record(|cb| {
            // SAFETY: the buffer is recording outside a render pass; `first` and `first + 1`
            // are queries of the pool, reset at the batch's start and written once.
            unsafe {
                device.cmd_write_timestamp(cb, vk::PipelineStageFlags::TOP_OF_PIPE, queries, first);
                record(cb);
                device.cmd_write_timestamp(
                    cb,
                    vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                    queries,
                    first + 1,
                );
            }
        })
    }

    /// The device time of each timed pass of the last submission.
    pub(crate) fn device_times(&self) -> Option<Vec<(&'static str, f64)>> {
        self.device_times.borrow().clone()
    }

    /// Keeps `pool` until the pending work that uses its sets has completed.
    /// Keeps `staging` until the pending work (whose copy reads or writes it) completes.
    fn keep_staging(&self, staging: VulkanBuffer) {
        self.pending
            .borrow_mut()
            .as_mut()
            .expect("staging is kept for recorded copies")
            .staging
            .push(staging);
    }

    fn keep_pool(&self, pool: vk::DescriptorPool) {
        self.pending
            .borrow_mut()
            .as_mut()
            .expect("sets are allocated for recorded work")
            .pools
            .push(pool);
    }

    /// Whether work is recorded and not yet submitted.
    pub(crate) fn has_pending(&self) -> bool {
        self.pending.borrow().is_some()
    }

    /// Submits the pending work and waits for it (nothing when nothing is pending).
    pub(crate) fn flush(&self) -> Result<(), BackendError> {
        let Some(batch) = self.pending.borrow_mut().take() else {
            return Ok(());
        };
        let result = self.submit_and_wait(batch.buffer);
        if let (Ok(()), Some((queries, period)), false) =
            (&result, self.timestamps, batch.timed.is_empty())
        {
            let mut ticks = vec![0u64; 2 * batch.timed.len()];
            // SAFETY: the submission that wrote these queries has completed (fence waited),
            // and the slice holds one u64 per query.
            let read = unsafe {
                self.device.get_query_pool_results(
                    queries,
                    0,
                    &mut ticks,
                    vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
                )
            };
            *self.device_times.borrow_mut() = read.ok().map(|()| {
                batch
                    .timed
                    .iter()
                    .zip(ticks.chunks_exact(2))
                    .map(|(name, t)| (*name, t[1].saturating_sub(t[0]) as f64 * period * 1e-9))
                    .collect()
            });
        }
        // SAFETY: `submit_and_wait` returned after the fence wait (or before the submit), so
        // neither the command buffer nor the sets of these pools are in use.
        unsafe {
            self.device
                .free_command_buffers(self.command_pool, &[batch.buffer]);
            for pool in batch.pools {
                self.device.destroy_descriptor_pool(pool, None);
            }
        }
        // The staging buffers' copies have completed (or never ran).
        drop(batch.staging);
        result
    }

    fn barrier(
        &self,
        buffer: vk::CommandBuffer,
        dst_stage: vk::PipelineStageFlags,
        dst_access: vk::AccessFlags,
    ) {
        let barrier = vk::MemoryBarrier::default()
            .src_access_mask(
                vk::AccessFlags::SHADER_WRITE
                    | vk::AccessFlags::TRANSFER_WRITE
                    | vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
            )
            .dst_access_mask(dst_access);
        // SAFETY: the buffer is recording, outside any render pass (recorders end their
        // passes).
        unsafe {
            self.device.cmd_pipeline_barrier(
                buffer,
                vk::PipelineStageFlags::COMPUTE_SHADER
                    | vk::PipelineStageFlags::TRANSFER
                    | vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
                dst_stage,
                vk::DependencyFlags::empty(),
                &[barrier],
                &[],
                &[],
            )
        };
    }

    fn submit_and_wait(&self, buffer: vk::CommandBuffer) -> Result<(), BackendError> {
        // Everything written becomes visible to the host.
        self.barrier(
            buffer,
            vk::PipelineStageFlags::HOST,
            vk::AccessFlags::HOST_READ,
        );
        // SAFETY: the buffer is recording.
        unsafe { self.device.end_command_buffer(buffer) }
            .map_err(vk_error("end command buffer"))?;
        let buffers = [buffer];
        let submit = vk::SubmitInfo::default().command_buffers(&buffers);
        // SAFETY: the buffer is executable, every resource it names lives until the wait
        // below returns (buffers flush before they are destroyed), and the fence is
        // unsignalled (reset after every wait).
        unsafe { self.device.queue_submit(self.queue, &[submit], self.fence) }
            .map_err(vk_error("queue submit"))?;
        // SAFETY: the fence belongs to this device.
        let waited = unsafe { self.device.wait_for_fences(&[self.fence], true, u64::MAX) }
            .map_err(vk_error("wait for fence"));
        let mut counts = self.counts.get();
        counts.submissions += 1;
        counts.waits += 1;
        self.counts.set(counts);
        // SAFETY: the fence's submission has completed (or the device is lost, when the
        // reset fails and says so).
        unsafe { self.device.reset_fences(&[self.fence]) }.map_err(vk_error("reset fence"))?;
        waited
    }

    pub(crate) fn counts(&self) -> SubmitCounts {
        self.counts.get()
    }
}

/// The validation layer's callback: appends the message to the log its user data points at.
///
/// # Safety
/// Called by the loader with a valid callback data pointer and the user data given at
/// creation, a `*const Mutex<Vec<String>>` that outlives the messenger.
unsafe extern "system" fn on_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _kind: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: the loader passes a valid callback data pointer for the call's duration.
    let data = unsafe { &*data };
    let text = if data.p_message.is_null() {
        String::from("(no message)")
    } else {
        // SAFETY: a non-null `p_message` is a NUL-terminated string for the call's duration.
        unsafe { CStr::from_ptr(data.p_message) }
            .to_string_lossy()
            .into_owned()
    };
    // SAFETY: `user` is the boxed log of `Instance`, which outlives the messenger.
    let messages = unsafe { &*(user as *const Mutex<Vec<String>>) };
    if let Ok(mut list) = messages.lock() {
        list.push(format!("{severity:?}: {text}"));
    }
    vk::FALSE
}

/// A descriptor set layout and a pipeline layout with that one set, destroyed on drop.
pub(crate) struct Layouts {
    shared: Rc<Shared>,
    pub(crate) set_layout: vk::DescriptorSetLayout,
    pub(crate) layout: vk::PipelineLayout,
}

impl Drop for Layouts {
    fn drop(&mut self) {
        // SAFETY: no pipeline built with them is pending (every submission is waited on, and
        // the backend flushes recorded work before its pipelines go);
        // null handles (a failed creation) are accepted.
        unsafe {
            let device = &self.shared.device;
            device.destroy_pipeline_layout(self.layout, None);
            device.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}

impl Layouts {
    /// The layouts of `bindings`.
    pub(crate) fn new(
        shared: &Rc<Shared>,
        bindings: &[vk::DescriptorSetLayoutBinding],
    ) -> Result<Self, BackendError> {
        let mut this = Self {
            shared: shared.clone(),
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
        };
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(bindings);
        // SAFETY: a valid create info of this device.
        this.set_layout = unsafe { shared.device.create_descriptor_set_layout(&info, None) }
            .map_err(vk_error("create descriptor set layout"))?;
        let set_layouts = [this.set_layout];
        let info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
        // SAFETY: the set layout was just created on this device.
        this.layout = unsafe { shared.device.create_pipeline_layout(&info, None) }
            .map_err(vk_error("create pipeline layout"))?;
        Ok(this)
    }
}

/// A shader module of this device, destroyed on drop.
pub(crate) struct ShaderModule {
    shared: Rc<Shared>,
    pub(crate) module: vk::ShaderModule,
}

impl Drop for ShaderModule {
    fn drop(&mut self) {
        // SAFETY: modules are only read while pipelines are created, long finished here.
        unsafe { self.shared.device.destroy_shader_module(self.module, None) };
    }
}

impl ShaderModule {
    /// The module of SPIR-V `bytes` (little-endian words).
    pub(crate) fn new(shared: &Rc<Shared>, bytes: &[u8]) -> Result<Self, BackendError> {
        let words: Vec<u32> = bytes
            .chunks_exact(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        let info = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: the words are SPIR-V that naga wrote and validated at build time.
        let module = unsafe { shared.device.create_shader_module(&info, None) }
            .map_err(vk_error("create shader module"))?;
        Ok(Self {
            shared: shared.clone(),
            module,
        })
    }
}

/// A buffer of 32-bit words in host-visible memory, mapped for its life.
pub struct VulkanBuffer {
    shared: Rc<Shared>,
    pub(crate) buffer: vk::Buffer,
    memory: vk::DeviceMemory,
    /// The mapping, `words` long (null until mapped).
    mapped: *mut u32,
    pub(crate) words: usize,
}

impl Drop for VulkanBuffer {
    fn drop(&mut self) {
        // Recorded work may use the buffer: it completes first. A failed flush leaves
        // nothing pending (the device is lost), so destroying is still allowed.
        if self.shared.has_pending() {
            let _ = self.shared.flush();
        }
        self.shared.forget_sets_of(self.buffer);
        // SAFETY: no submission using the buffer is pending (flushed above; every
        // submission is waited on); null handles from a failed creation are accepted, and
        // an unmapped buffer is not unmapped.
        unsafe {
            if !self.mapped.is_null() {
                self.shared.device.unmap_memory(self.memory);
            }
            self.shared.device.destroy_buffer(self.buffer, None);
            self.shared.device.free_memory(self.memory, None);
        }
    }
}

impl VulkanBuffer {
    /// A zeroed buffer of `words` words: in device-local memory (not mapped) when the
    /// device keeps storage buffers there and this is one, else host-visible and mapped.
    pub(crate) fn new(
        shared: &Rc<Shared>,
        words: usize,
        usage: vk::BufferUsageFlags,
    ) -> Result<Self, BackendError> {
        let staged = shared.device_local && usage.contains(vk::BufferUsageFlags::STORAGE_BUFFER);
        Self::with_memory(shared, words, usage, staged)
    }

    fn with_memory(
        shared: &Rc<Shared>,
        words: usize,
        usage: vk::BufferUsageFlags,
        device_local: bool,
    ) -> Result<Self, BackendError> {
        let words = words.max(1);
        let mut this = Self {
            shared: shared.clone(),
            buffer: vk::Buffer::null(),
            memory: vk::DeviceMemory::null(),
            mapped: std::ptr::null_mut(),
            words,
        };
        let device = &shared.device;
        let usage = if device_local {
            usage | vk::BufferUsageFlags::TRANSFER_SRC | vk::BufferUsageFlags::TRANSFER_DST
        } else {
            usage
        };
        let info = vk::BufferCreateInfo::default()
            .size(4 * words as u64)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: a valid create info with a non-zero size.
        this.buffer =
            unsafe { device.create_buffer(&info, None) }.map_err(vk_error("create buffer"))?;
        // SAFETY: the buffer was just created on this device.
        let needs = unsafe { device.get_buffer_memory_requirements(this.buffer) };
        this.memory = if device_local {
            shared.allocate(needs, &[vk::MemoryPropertyFlags::DEVICE_LOCAL])?
        } else {
            shared.allocate(
                needs,
                &[vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT],
            )?
        };
        // SAFETY: fresh memory of a type the buffer allows, large enough, bound once.
        unsafe { device.bind_buffer_memory(this.buffer, this.memory, 0) }
            .map_err(vk_error("bind buffer memory"))?;
        if device_local {
            let buffer = this.buffer;
            // Zeroed on the device, in order with the work recorded after it.
            shared.record(|cb| {
                // SAFETY: outside a render pass; the whole of a TRANSFER_DST buffer.
                unsafe { device.cmd_fill_buffer(cb, buffer, 0, vk::WHOLE_SIZE, 0) }
            })?;
            return Ok(this);
        }
        // SAFETY: host-visible memory, not mapped yet.
        let mapped = unsafe {
            device.map_memory(this.memory, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty())
        }
        .map_err(vk_error("map memory"))?;
        this.mapped = mapped.cast::<u32>();
        // SAFETY: the mapping covers the allocation, at least `4 * words` bytes, and
        // `map_memory` aligns it to at least 4 bytes (minMemoryMapAlignment >= 64).
        unsafe { std::ptr::write_bytes(this.mapped, 0, words) };
        Ok(this)
    }

    /// A host-visible, mapped buffer to copy through.
    fn staging(shared: &Rc<Shared>, words: usize) -> Result<Self, BackendError> {
        Self::with_memory(
            shared,
            words,
            vk::BufferUsageFlags::TRANSFER_SRC | vk::BufferUsageFlags::TRANSFER_DST,
            false,
        )
    }

    /// Records a copy of the leading `words` words from `from` to `to`.
    fn record_copy(
        &self,
        from: vk::Buffer,
        to: vk::Buffer,
        words: usize,
    ) -> Result<(), BackendError> {
        let device = &self.shared.device;
        self.shared.record(|cb| {
            let region = vk::BufferCopy {
                src_offset: 0,
                dst_offset: 0,
                size: 4 * words as u64,
            };
            // SAFETY: outside a render pass; both buffers hold `words` words and have the
            // transfer usages; the staging side is kept until the submission completes.
            unsafe { device.cmd_copy_buffer(cb, from, to, &[region]) }
        })
    }

    /// Replaces the leading `data.len()` words, in program order with recorded work: while
    /// work is pending (or always, for a device-local buffer), a write of at most 64 KiB is
    /// recorded (`vkCmdUpdateBuffer`); a larger one is a recorded copy from a staging buffer
    /// into a device-local buffer, and waits for the pending work first into a mapped one.
    pub(crate) fn write(&self, data: &[u32]) -> Result<(), BackendError> {
        if data.len() > self.words {
            return Err(BackendError::Device(format!(
                "writing {} words into a buffer of {}",
                data.len(),
                self.words
            )));
        }
        if data.is_empty() {
            return Ok(());
        }
        if self.mapped.is_null() && data.len() > UPDATE_WORDS {
            // Device-local: through a staging buffer, recorded in program order.
            let staging = Self::staging(&self.shared, data.len())?;
            // SAFETY: the fresh staging mapping holds `data.len()` words; no device work
            // uses it yet.
            unsafe { std::ptr::copy_nonoverlapping(data.as_ptr(), staging.mapped, data.len()) };
            self.record_copy(staging.buffer, self.buffer, data.len())?;
            self.shared.keep_staging(staging);
            return Ok(());
        }
        if self.shared.has_pending() || self.mapped.is_null() {
            if data.len() <= UPDATE_WORDS {
                let device = &self.shared.device;
                return self.shared.record(|cb| {
                    // SAFETY: outside a render pass; at most 65536 bytes, a multiple of 4, at
                    // offset 0 of a buffer with TRANSFER_DST usage that holds them.
                    unsafe {
                        device.cmd_update_buffer(cb, self.buffer, 0, bytemuck::cast_slice(data))
                    }
                });
            }
            self.shared.flush()?;
        }
        // SAFETY: the mapping holds `words >= data.len()` words; no device work reads or
        // writes the buffer now (nothing is pending), and host memory is coherent.
        unsafe { std::ptr::copy_nonoverlapping(data.as_ptr(), self.mapped, data.len()) };
        Ok(())
    }

    /// Writes `block` at word `offset`, for a parameter slot no recorded work reads yet.
    fn write_slot(&self, offset: usize, block: &[u32]) {
        assert!(offset + block.len() <= self.words, "a slot inside the ring");
        // SAFETY: in bounds (asserted); the caller's slot is read by no pending command, so
        // the host may write it while other slots are in use; host memory is coherent.
        unsafe {
            std::ptr::copy_nonoverlapping(block.as_ptr(), self.mapped.add(offset), block.len())
        };
    }

    /// The buffer's words, after all recorded work.
    pub(crate) fn read(&self) -> Result<Vec<u32>, BackendError> {
        if self.mapped.is_null() {
            // Device-local: copied to a staging buffer after the recorded work.
            let staging = Self::staging(&self.shared, self.words)?;
            self.record_copy(self.buffer, staging.buffer, self.words)?;
            return staging.read();
        }
        self.shared.flush()?;
        // SAFETY: the mapping holds `words` initialised words (zeroed at creation) and no
        // device work writes them now (nothing is pending).
        Ok(unsafe { std::slice::from_raw_parts(self.mapped, self.words) }.to_vec())
    }
}

/// `vkCmdUpdateBuffer` writes at most 65536 bytes.
const UPDATE_WORDS: usize = 65536 / 4;

/// One order's sphere log table, OL table and inside-sphere DC log.
type Tables = (Rc<VulkanBuffer>, Rc<VulkanBuffer>, f32);

/// A compute pipeline with its layouts and module, destroyed on drop.
struct ComputePipeline {
    pipeline: vk::Pipeline,
    layouts: Layouts,
    _module: ShaderModule,
    bindings: Vec<(u32, bool)>,
}

impl Drop for ComputePipeline {
    fn drop(&mut self) {
        // SAFETY: no dispatch with it is pending (every submission is waited on, and the
        // backend flushes recorded work before its pipelines go).
        unsafe {
            self.layouts
                .shared
                .device
                .destroy_pipeline(self.pipeline, None)
        };
    }
}

/// A descriptor pool holding one set, destroyed on drop.
struct DescriptorPool<'a> {
    shared: &'a Shared,
    pool: vk::DescriptorPool,
}

impl Drop for DescriptorPool<'_> {
    fn drop(&mut self) {
        // SAFETY: dropped only before its set was recorded (an error on the way); once
        // recorded, the pool is handed to the pending batch instead (`into_batch`).
        unsafe { self.shared.device.destroy_descriptor_pool(self.pool, None) };
    }
}

impl DescriptorPool<'_> {
    /// Hands the pool to the pending batch, which destroys it after the submission.
    fn into_batch(self) {
        let this = std::mem::ManuallyDrop::new(self);
        this.shared.keep_pool(this.pool);
    }
}

/// The descriptor sets of compute dispatches, one per pipeline layout and set of buffers,
/// written once and bound again every frame (a frame dispatches the same kernels on the
/// same buffers; only the parameter block's place in the ring changes, and that is a
/// dynamic offset). A buffer's sets are freed when the buffer is destroyed, so a handle
/// the driver hands out again never finds a stale set.
#[derive(Default)]
pub(crate) struct SetCache {
    /// Pools of [`SETS_PER_POOL`] sets, freed one by one (`FREE_DESCRIPTOR_SET`).
    pools: Vec<vk::DescriptorPool>,
    sets: HashMap<SetKey, (vk::DescriptorPool, vk::DescriptorSet)>,
}

/// A set's layout and, per binding, its buffer, offset and range.
type SetKey = (vk::DescriptorSetLayout, Vec<(u32, vk::Buffer, u64, u64)>);

/// Sets per pool of the cache, and the storage descriptors a set may hold on average.
const SETS_PER_POOL: u32 = 256;
const STORAGE_PER_SET: u32 = 24;

impl Shared {
    /// The cached set of `entries` for `layout`, allocated and written the first time.
    fn cached_set(
        &self,
        layout: vk::DescriptorSetLayout,
        entries: &[Descriptor],
    ) -> Result<vk::DescriptorSet, BackendError> {
        let key: SetKey = (
            layout,
            entries
                .iter()
                .map(|e| (e.binding, e.buffer, e.offset, e.range))
                .collect(),
        );
        let mut cache = self.sets.borrow_mut();
        if let Some((_, set)) = cache.sets.get(&key) {
            return Ok(*set);
        }
        let layouts = [layout];
        let mut allocated = None;
        if let Some(&pool) = cache.pools.last() {
            let info = vk::DescriptorSetAllocateInfo::default()
                .descriptor_pool(pool)
                .set_layouts(&layouts);
            // SAFETY: a live pool of this device and a live layout; a full pool returns an
            // error, not undefined behaviour.
            if let Ok(sets) = unsafe { self.device.allocate_descriptor_sets(&info) } {
                allocated = Some((pool, sets[0]));
            }
        }
        let (pool, set) = match allocated {
            Some(found) => found,
            None => {
                let sizes = [
                    vk::DescriptorPoolSize {
                        ty: vk::DescriptorType::STORAGE_BUFFER,
                        descriptor_count: SETS_PER_POOL * STORAGE_PER_SET,
                    },
                    vk::DescriptorPoolSize {
                        ty: vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC,
                        descriptor_count: SETS_PER_POOL,
                    },
                ];
                let info = vk::DescriptorPoolCreateInfo::default()
                    .flags(vk::DescriptorPoolCreateFlags::FREE_DESCRIPTOR_SET)
                    .max_sets(SETS_PER_POOL)
                    .pool_sizes(&sizes);
                // SAFETY: a valid create info of this device.
                let pool = unsafe { self.device.create_descriptor_pool(&info, None) }
                    .map_err(vk_error("create descriptor pool"))?;
                cache.pools.push(pool);
                let info = vk::DescriptorSetAllocateInfo::default()
                    .descriptor_pool(pool)
                    .set_layouts(&layouts);
                // SAFETY: a fresh pool with room for a set of any compute layout.
                let set = unsafe { self.device.allocate_descriptor_sets(&info) }
                    .map_err(vk_error("allocate descriptor set"))?[0];
                (pool, set)
            }
        };
        // SAFETY: the set is new (no command buffer uses it); each entry names a binding of
        // its layout with a live buffer of the right usage.
        unsafe { write_set(&self.device, set, entries, compute_descriptor_type) };
        cache.sets.insert(key, (pool, set));
        Ok(set)
    }

    /// Frees the cached sets that bind `buffer` (it is being destroyed, nothing pending).
    fn forget_sets_of(&self, buffer: vk::Buffer) {
        let mut cache = self.sets.borrow_mut();
        cache.sets.retain(|(_, bindings), (pool, set)| {
            if bindings.iter().all(|b| b.1 != buffer) {
                return true;
            }
            // SAFETY: no submission is pending (the buffer's drop flushed first), so no
            // command buffer uses the set; its pool allows freeing single sets.
            let _ = unsafe { self.device.free_descriptor_sets(*pool, &[*set]) };
            false
        });
    }
}

/// The Vulkan backend.
pub struct VulkanBackend {
    pub(crate) shared: Rc<Shared>,
    name: String,
    driver: String,
    pipelines: RefCell<HashMap<(&'static str, u32), ComputePipeline>>,
    tables: RefCell<HashMap<u32, Tables>>,
    /// Raster pipelines by samples per pixel.
    pub(crate) raster: RefCell<std::collections::HashMap<u32, crate::raster::RasterPipeline>>,
    /// The uniform ring of parameter blocks: [`PARAMS_SLOTS`] slots of `params_stride` words.
    params: VulkanBuffer,
    params_stride: usize,
    /// Slots used since the last submission.
    params_used: Cell<usize>,
    placeholder: VulkanBuffer,
    /// `maxStorageBufferRange`: every buffer may be bound as a storage buffer whole.
    max_storage_range: u64,
}

impl Drop for VulkanBackend {
    fn drop(&mut self) {
        // Recorded work names the backend's pipelines and tables: it completes before they
        // are destroyed. A failure here means a lost device, where nothing is pending.
        let _ = self.shared.flush();
    }
}

/// Dispatches one submission holds at most (more are split into several submissions).
const PARAMS_SLOTS: usize = 512;

/// Every buffer the pipelines create can be a storage buffer, the index buffer, or a copy end.
/// Where storage buffers live: `device-local` (staging copies for writes and reads) or
/// `host-visible` (mapped for life); unset, device-local on discrete GPUs only.
pub const MEMORY_ENV: &str = "PRT_VULKAN_MEMORY";

/// Whether storage buffers go to device-local memory on a device of `device_type`.
fn device_local_buffers(device_type: vk::PhysicalDeviceType) -> Result<bool, BackendError> {
    match std::env::var(MEMORY_ENV).as_deref() {
        Ok("device-local") => Ok(true),
        Ok("host-visible") => Ok(false),
        Ok(other) => Err(BackendError::Device(format!(
            "{MEMORY_ENV}={other}: device-local or host-visible"
        ))),
        Err(_) => Ok(device_type == vk::PhysicalDeviceType::DISCRETE_GPU),
    }
}

pub(crate) const STORAGE: vk::BufferUsageFlags = vk::BufferUsageFlags::from_raw(
    vk::BufferUsageFlags::STORAGE_BUFFER.as_raw()
        | vk::BufferUsageFlags::INDEX_BUFFER.as_raw()
        | vk::BufferUsageFlags::TRANSFER_SRC.as_raw()
        | vk::BufferUsageFlags::TRANSFER_DST.as_raw(),
);

impl VulkanBackend {
    /// Opens the first Vulkan device with a graphics and compute queue (a GPU, or lavapipe),
    /// with the validation layer when [`VALIDATION_ENV`] is `1`.
    pub fn new() -> Result<Self, BackendError> {
        Self::with_validation(std::env::var(VALIDATION_ENV).is_ok_and(|v| v == "1"))
    }

    /// [`Self::new`] with the validation layer on or off whatever the environment says.
    pub fn with_validation(validation: bool) -> Result<Self, BackendError> {
        Self::with_options(validation, None)
    }

    /// [`Self::new`] with storage buffers in device-local memory (staging copies) or in
    /// host-visible memory, whatever the device and [`MEMORY_ENV`] say.
    pub fn with_device_local_buffers(device_local: bool) -> Result<Self, BackendError> {
        Self::with_options(
            std::env::var(VALIDATION_ENV).is_ok_and(|v| v == "1"),
            Some(device_local),
        )
    }

    /// Whether storage buffers live in device-local memory (written and read by copies).
    pub fn device_local_buffers(&self) -> bool {
        self.shared.device_local
    }

    fn with_options(validation: bool, device_local: Option<bool>) -> Result<Self, BackendError> {
        let instance = create_instance(validation)?;
        let (physical, family) = choose_device(&instance.instance)?;
        // SAFETY: `physical` was enumerated from this instance.
        let properties = unsafe { instance.instance.get_physical_device_properties(physical) };
        // SAFETY: as above.
        let memory = unsafe {
            instance
                .instance
                .get_physical_device_memory_properties(physical)
        };
        let priorities = [1.0f32];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(family)
            .queue_priorities(&priorities)];
        let info = vk::DeviceCreateInfo::default().queue_create_infos(&queues);
        // SAFETY: `family` is a queue family of `physical` with graphics and compute.
        let device = unsafe { instance.instance.create_device(physical, &info, None) }
            .map_err(vk_error("create device"))?;
        // SAFETY: queue 0 of the family the device was created with.
        let queue = unsafe { device.get_device_queue(family, 0) };
        let mut shared = Shared {
            device,
            queue,
            memory,
            command_pool: vk::CommandPool::null(),
            fence: vk::Fence::null(),
            pending: RefCell::new(None),
            sets: RefCell::new(SetCache::default()),
            device_local: match device_local {
                Some(chosen) => chosen,
                None => device_local_buffers(properties.device_type)?,
            },
            counts: Cell::new(SubmitCounts::default()),
            timestamps: None,
            device_times: RefCell::new(None),
            instance,
        };
        let pool_info = vk::CommandPoolCreateInfo::default().queue_family_index(family);
        // SAFETY: a valid create info of this device's queue family.
        shared.command_pool = unsafe { shared.device.create_command_pool(&pool_info, None) }
            .map_err(vk_error("create command pool"))?;
        // SAFETY: a valid, unsignalled fence create info.
        shared.fence = unsafe {
            shared
                .device
                .create_fence(&vk::FenceCreateInfo::default(), None)
        }
        .map_err(vk_error("create fence"))?;
        // SAFETY: `physical` was enumerated from this instance.
        let families = unsafe {
            shared
                .instance
                .instance
                .get_physical_device_queue_family_properties(physical)
        };
        let software = properties.device_type == vk::PhysicalDeviceType::CPU;
        if properties.limits.timestamp_compute_and_graphics == vk::TRUE
            && families[family as usize].timestamp_valid_bits > 0
            && kernel_contract::timestamps_wanted(software)
        {
            let info = vk::QueryPoolCreateInfo::default()
                .query_type(vk::QueryType::TIMESTAMP)
                .query_count(2 * TIMED_PASSES);
            // SAFETY: a valid create info of this device.
            let pool = unsafe { shared.device.create_query_pool(&info, None) }
                .map_err(vk_error("create query pool"))?;
            shared.timestamps = Some((pool, f64::from(properties.limits.timestamp_period)));
        }
        let shared = Rc::new(shared);
        let stride = (properties.limits.min_uniform_buffer_offset_alignment as usize)
            .max(kernel_contract::layout::PARAMS_BYTES)
            / 4;
        let params = VulkanBuffer::new(
            &shared,
            stride * PARAMS_SLOTS,
            vk::BufferUsageFlags::UNIFORM_BUFFER,
        )?;
        let placeholder = VulkanBuffer::new(&shared, 4, STORAGE)?;
        let name = properties
            .device_name_as_c_str()
            .map(|c| c.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(Self {
            name,
            driver: format!(
                "Vulkan {}.{}, driver {:#x}",
                vk::api_version_major(properties.api_version),
                vk::api_version_minor(properties.api_version),
                properties.driver_version
            ),
            shared,
            pipelines: RefCell::new(HashMap::new()),
            tables: RefCell::new(HashMap::new()),
            raster: RefCell::new(std::collections::HashMap::new()),
            params,
            params_stride: stride,
            params_used: Cell::new(0),
            placeholder,
            max_storage_range: properties.limits.max_storage_buffer_range as u64,
        })
    }

    /// Descriptor sets the compute dispatches hold, written once and bound again each frame
    /// (one per kernel and set of buffers; freed with their buffers).
    pub fn cached_descriptor_sets(&self) -> usize {
        self.shared.sets.borrow().sets.len()
    }

    /// What the validation layer reported so far (empty without [`VALIDATION_ENV`]).
    pub fn validation_messages(&self) -> Vec<String> {
        self.shared
            .instance
            .messages
            .lock()
            .map(|m| m.clone())
            .unwrap_or_default()
    }

    /// Whether the validation layer is on.
    pub fn validating(&self) -> bool {
        self.shared.instance.debug.is_some()
    }

    /// Proves the layer is live: makes one invalid call (a buffer of size 0, against
    /// VUID-VkBufferCreateInfo-size-00912) and returns the messages it produced.
    pub fn provoke_validation_message(&self) -> Vec<String> {
        let before = self.validation_messages().len();
        let info = vk::BufferCreateInfo::default()
            .size(0)
            .usage(vk::BufferUsageFlags::STORAGE_BUFFER)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: deliberately invalid (size 0) for the layer to report; the layer catches
        // it before the driver, and a buffer it returns anyway is destroyed at once.
        if let Ok(buffer) = unsafe { self.shared.device.create_buffer(&info, None) } {
            // SAFETY: the buffer was just created and is used by nothing.
            unsafe { self.shared.device.destroy_buffer(buffer, None) };
        }
        let messages = self.validation_messages();
        let fresh = messages[before..].to_vec();
        if let Ok(mut list) = self.shared.instance.messages.lock() {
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
        let module = ShaderModule::new(&self.shared, code)?;
        let bindings = kernels::bindings_of_module(kernel);
        let layout_bindings: Vec<vk::DescriptorSetLayoutBinding> = bindings
            .iter()
            .map(|&(binding, uniform)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(binding)
                    .descriptor_type(compute_descriptor_type(binding, uniform))
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let layouts = Layouts::new(&self.shared, &layout_bindings)?;
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module.module)
            .name(c"main");
        let info = vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(layouts.layout);
        // SAFETY: the module's `main` entry point matches the layout (both from the contract:
        // `bindings_of_module` lists every binding the module declares).
        let pipelines = unsafe {
            self.shared
                .device
                .create_compute_pipelines(vk::PipelineCache::null(), &[info], None)
        }
        .map_err(|(_, e)| vk_error(kernel.name())(e))?;
        Ok(ComputePipeline {
            pipeline: pipelines[0],
            layouts,
            _module: module,
            bindings,
        })
    }

    fn tables(&self, order: u32) -> Result<Tables, BackendError> {
        if let Some(t) = self.tables.borrow().get(&order) {
            return Ok(t.clone());
        }
        let t = kernels::table_data(order);
        let upload = |data: &[f32]| -> Result<Rc<VulkanBuffer>, BackendError> {
            let buffer = VulkanBuffer::new(&self.shared, data.len(), STORAGE)?;
            buffer.write(bytemuck::cast_slice(data))?;
            Ok(Rc::new(buffer))
        };
        let entry = (upload(&t.log_table)?, upload(&t.ol_table)?, t.inside_dc);
        self.tables.borrow_mut().insert(order, entry.clone());
        Ok(entry)
    }

    /// Writes a descriptor set of `entries` and records `record` with it (the set's pool
    /// lives until the pending work completes).
    pub(crate) fn with_descriptors(
        &self,
        name: &'static str,
        set_layout: vk::DescriptorSetLayout,
        entries: &[Descriptor],
        record: impl FnOnce(vk::CommandBuffer, vk::DescriptorSet),
    ) -> Result<(), BackendError> {
        let device = &self.shared.device;
        let uniforms = entries.iter().filter(|e| e.uniform).count() as u32;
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
        let info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(1)
            .pool_sizes(&sizes);
        let pool = DescriptorPool {
            shared: &self.shared,
            // SAFETY: a valid create info of this device.
            pool: unsafe { device.create_descriptor_pool(&info, None) }
                .map_err(vk_error("create descriptor pool"))?,
        };
        let layouts = [set_layout];
        let info = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(pool.pool)
            .set_layouts(&layouts);
        // SAFETY: the pool has room for exactly this set of this layout.
        let set = unsafe { device.allocate_descriptor_sets(&info) }
            .map_err(vk_error("allocate descriptor set"))?[0];
        // SAFETY: the set is not in use; each entry names a binding of its layout with a
        // live buffer of the right usage.
        unsafe { write_set(device, set, entries, |_, uniform| descriptor_type(uniform)) };
        self.shared.record_timed(name, |cb| record(cb, set))?;
        pool.into_batch();
        Ok(())
    }
}

/// One buffer of a descriptor set.
pub(crate) struct Descriptor {
    pub(crate) binding: u32,
    pub(crate) buffer: vk::Buffer,
    /// A uniform buffer (else storage).
    pub(crate) uniform: bool,
    pub(crate) offset: u64,
    pub(crate) range: u64,
}

impl Descriptor {
    /// The whole of `buffer` at `binding`.
    pub(crate) fn whole(binding: u32, buffer: vk::Buffer, uniform: bool) -> Self {
        Self {
            binding,
            buffer,
            uniform,
            offset: 0,
            range: vk::WHOLE_SIZE,
        }
    }
}

/// Writes `entries` into `set`, each binding of the type `kind(binding, uniform)` gives.
///
/// # Safety
/// No pending command buffer may use `set`, and each entry must name a binding of the
/// set's layout, of that type, with a live buffer of the right usage.
unsafe fn write_set(
    device: &ash::Device,
    set: vk::DescriptorSet,
    entries: &[Descriptor],
    kind: impl Fn(u32, bool) -> vk::DescriptorType,
) {
    let infos: Vec<[vk::DescriptorBufferInfo; 1]> = entries
        .iter()
        .map(|e| {
            [vk::DescriptorBufferInfo {
                buffer: e.buffer,
                offset: e.offset,
                range: e.range,
            }]
        })
        .collect();
    let writes: Vec<vk::WriteDescriptorSet> = entries
        .iter()
        .zip(&infos)
        .map(|(e, info)| {
            vk::WriteDescriptorSet::default()
                .dst_set(set)
                .dst_binding(e.binding)
                .descriptor_type(kind(e.binding, e.uniform))
                .buffer_info(info)
        })
        .collect();
    // SAFETY: the caller's contract; the infos outlive the call.
    unsafe { device.update_descriptor_sets(&writes, &[]) };
}

/// A compute kernel's binding: the parameter block is a dynamic uniform buffer (its slot in
/// the ring is the dispatch's dynamic offset, so the set stays the same), the rest storage.
fn compute_descriptor_type(binding: u32, uniform: bool) -> vk::DescriptorType {
    if uniform && binding == PARAMS_BINDING {
        vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC
    } else {
        descriptor_type(uniform)
    }
}

/// Uniform or storage buffer.
fn descriptor_type(uniform: bool) -> vk::DescriptorType {
    if uniform {
        vk::DescriptorType::UNIFORM_BUFFER
    } else {
        vk::DescriptorType::STORAGE_BUFFER
    }
}

/// The loader and an instance, with the validation layer and its messenger when asked for.
fn create_instance(validation: bool) -> Result<Instance, BackendError> {
    // SAFETY: loads the system's Vulkan loader; its initialisation has no preconditions
    // on this process.
    let entry = unsafe { ash::Entry::load() }
        .map_err(|e| BackendError::NoAdapter(format!("no Vulkan loader: {e}")))?;
    let mut layers = Vec::new();
    let mut extensions = Vec::new();
    if validation {
        // SAFETY: a plain query of the loader.
        let available = unsafe { entry.enumerate_instance_layer_properties() }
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
    let info = vk::InstanceCreateInfo::default()
        .application_info(&app)
        .enabled_layer_names(&layers)
        .enabled_extension_names(&extensions);
    // SAFETY: the layer and extension names are NUL-terminated statics that were checked
    // to exist (the extension comes with the layer).
    let raw = unsafe { entry.create_instance(&info, None) }
        .map_err(|e| BackendError::NoAdapter(format!("create instance: {e}")))?;
    let mut instance = Instance {
        instance: raw,
        debug: None,
        messages: Box::new(Mutex::new(Vec::new())),
        _entry: entry,
    };
    if validation {
        let utils = ash::ext::debug_utils::Instance::new(&instance._entry, &instance.instance);
        let user = &*instance.messages as *const Mutex<Vec<String>> as *mut c_void;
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
            .user_data(user);
        // SAFETY: the instance has the debug utils extension; `user` points at the boxed log,
        // which outlives the messenger (see `Instance`).
        let messenger = unsafe { utils.create_debug_utils_messenger(&info, None) }
            .map_err(vk_error("create debug messenger"))?;
        instance.debug = Some((utils, messenger));
    }
    Ok(instance)
}

/// The first physical device with a queue family that does graphics and compute.
fn choose_device(instance: &ash::Instance) -> Result<(vk::PhysicalDevice, u32), BackendError> {
    // SAFETY: a plain query of a live instance.
    let devices = unsafe { instance.enumerate_physical_devices() }
        .map_err(|e| BackendError::NoAdapter(format!("enumerate devices: {e}")))?;
    let wanted = vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE;
    devices
        .iter()
        .find_map(|&d| {
            // SAFETY: `d` was enumerated from this instance.
            let families = unsafe { instance.get_physical_device_queue_family_properties(d) };
            families
                .iter()
                .position(|q| q.queue_flags.contains(wanted))
                .map(|family| (d, family as u32))
        })
        .ok_or_else(|| {
            BackendError::NoAdapter("no Vulkan device with a graphics and compute queue".into())
        })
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
        buffer.write(data)
    }

    fn read_buffer(&self, buffer: &VulkanBuffer) -> Result<Vec<u32>, BackendError> {
        buffer.read()
    }

    fn read_buffers(&self, buffers: &[&VulkanBuffer]) -> Result<Vec<Vec<u32>>, BackendError> {
        // Device-local buffers' copies are recorded together: one submission, one wait.
        let staged: Vec<Option<VulkanBuffer>> = buffers
            .iter()
            .map(|b| {
                if b.mapped.is_null() {
                    let staging = VulkanBuffer::staging(&self.shared, b.words)?;
                    b.record_copy(b.buffer, staging.buffer, b.words)?;
                    Ok(Some(staging))
                } else {
                    Ok(None)
                }
            })
            .collect::<Result<_, BackendError>>()?;
        self.shared.flush()?;
        buffers
            .iter()
            .zip(&staged)
            .map(|(b, s)| s.as_ref().unwrap_or(b).read())
            .collect()
    }

    fn supports(&self, kernel: &Kernel) -> bool {
        kernels::unsupported(kernel).is_none()
    }

    fn prepare(&self, kernel: &Kernel) -> Result<(), BackendError> {
        self.with_pipeline(kernel, |_| ())?;
        if kernel.table().is_some() {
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
        let block = kernel.params_block(items, inside_dc)?;
        if self.params_used.get() == PARAMS_SLOTS {
            self.shared.flush()?;
        }
        if !self.shared.has_pending() {
            self.params_used.set(0);
        }
        let slot = self.params_used.get();
        self.params_used.set(slot + 1);
        self.params.write_slot(slot * self.params_stride, &block);
        let (pipeline, layout, set_layout, module_bindings) = self.with_pipeline(kernel, |p| {
            (
                p.pipeline,
                p.layouts.layout,
                p.layouts.set_layout,
                p.bindings.clone(),
            )
        })?;
        // Slot k is binding k; an optional binding left out gets the placeholder.
        let slots: Vec<Option<&VulkanBuffer>> = dispatch.slots().map(|(_, b)| b).collect();
        // The kernel's constant table, at its binding.
        let table = kernel
            .table()
            .zip(tables.as_ref())
            .map(|(t, (log, ol, _))| {
                (
                    t.binding,
                    if t == LOG_TABLE {
                        log.buffer
                    } else {
                        ol.buffer
                    },
                )
            });
        let entries: Vec<Descriptor> = module_bindings
            .into_iter()
            .map(|(binding, uniform)| {
                if binding == PARAMS_BINDING {
                    // The slot is the dynamic offset at bind time.
                    return Descriptor {
                        binding,
                        buffer: self.params.buffer,
                        uniform,
                        offset: 0,
                        range: kernel_contract::layout::PARAMS_BYTES as u64,
                    };
                }
                let buffer = if let Some((_, buffer)) = table.filter(|(b, _)| *b == binding) {
                    buffer
                } else {
                    slots
                        .get(binding as usize)
                        .copied()
                        .flatten()
                        .unwrap_or(&self.placeholder)
                        .buffer
                };
                Descriptor::whole(binding, buffer, uniform)
            })
            .collect();
        let device = &self.shared.device;
        let set = self.shared.cached_set(set_layout, &entries)?;
        let params_offset = (4 * slot * self.params_stride) as u32;
        self.shared.record_timed(kernel.name(), |cb| {
            // SAFETY: `cb` is recording outside a render pass; the pipeline, its layout and
            // the cached set (written for that layout, freed only when one of its buffers is
            // destroyed, after the pending work completes) outlive the submission; the
            // dynamic offset is a slot of the ring, a multiple of the uniform offset
            // alignment (the stride is).
            unsafe {
                device.cmd_bind_pipeline(cb, vk::PipelineBindPoint::COMPUTE, pipeline);
                device.cmd_bind_descriptor_sets(
                    cb,
                    vk::PipelineBindPoint::COMPUTE,
                    layout,
                    0,
                    &[set],
                    &[params_offset],
                );
                device.cmd_dispatch(cb, items.div_ceil(64), 1, 1);
            }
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
        self.shared.flush()
    }

    fn submit_counts(&self) -> SubmitCounts {
        self.shared.counts()
    }

    fn device_times(&self) -> Option<Vec<(&'static str, f64)>> {
        self.shared.device_times()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_become_typed_errors() {
        let e = vk_error("allocate memory")(vk::Result::ERROR_OUT_OF_DEVICE_MEMORY);
        match &e {
            BackendError::OutOfMemory { what, source } => {
                assert_eq!(what, "allocate memory");
                assert_eq!(
                    source.downcast_ref::<vk::Result>(),
                    Some(&vk::Result::ERROR_OUT_OF_DEVICE_MEMORY)
                );
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            vk_error("submit")(vk::Result::ERROR_DEVICE_LOST),
            BackendError::DeviceLost { .. }
        ));
        assert!(matches!(
            vk_error("x")(vk::Result::ERROR_FORMAT_NOT_SUPPORTED),
            BackendError::Api { .. }
        ));
        assert!(e.to_string().contains("allocate memory: out of memory"));
    }
}
