//! The Backend trait on wgpu: one device and queue, buffers with every usage the pipelines
//! need, compute pipelines built per kernel and order on demand (cached), readback through
//! mapped staging buffers.
//!
//! Work is recorded, not submitted: dispatches, buffer writes and the raster pass go into
//! one pending command encoder in program order, and the encoder is submitted only when the
//! host needs a result (a readback, the raster image, `sync`). A frame is therefore one
//! submission and one host wait (for its image). Each dispatch's parameter block takes its
//! own slot of a uniform ring (at the device's uniform offset alignment), uploaded just
//! before the submission; a write to a buffer while work is pending is a copy recorded in
//! the encoder (from a staging buffer), so it lands after the dispatches recorded before it.

use std::cell::{Cell, RefCell};
use std::collections::HashMap;

use kernel_contract::{
    AdapterInfo, Backend, BackendError, Dispatch, Image, Kernel, RasterPass, SubmitCounts,
};
use wgpu::util::DeviceExt as _;

use gpu_kernels::dispatch as kernels;
use gpu_kernels::PARAMS_BINDING;
use kernel_contract::kernels::LOG_TABLE;

/// A buffer on the device (32-bit words).
pub struct WgpuBuffer {
    buffer: wgpu::Buffer,
    words: usize,
}

/// The wgpu backend (Vulkan, Metal or DX12; its own device or the application's).
pub struct WgpuBackend {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    pipelines: RefCell<HashMap<(&'static str, u32), wgpu::ComputePipeline>>,
    tables: RefCell<HashMap<u32, (wgpu::Buffer, wgpu::Buffer, f32)>>,
    /// Raster pipelines by samples per pixel.
    raster: RefCell<HashMap<u32, wgpu::RenderPipeline>>,
    /// The last raster pass's targets, kept while passes keep their size.
    raster_targets: RefCell<Option<std::rc::Rc<crate::raster::RasterTargets>>>,
    /// The uniform ring of parameter blocks, [`PARAMS_SLOTS`] slots of `params_stride` bytes.
    params: wgpu::Buffer,
    params_stride: u64,
    placeholder: wgpu::Buffer,
    pending: RefCell<Option<Pending>>,
    counts: Cell<SubmitCounts>,
    /// Timestamp queries, where the device has them.
    timestamps: Option<Timestamps>,
    /// The last submission's timestamps, mapping (read after the next wait).
    in_flight: RefCell<Option<InFlight>>,
    device_times: RefCell<Option<Vec<(&'static str, f64)>>>,
}

/// Recorded work not yet submitted.
struct Pending {
    encoder: wgpu::CommandEncoder,
    /// The parameter blocks of the recorded dispatches, slot by slot.
    params: Vec<u8>,
    slots: u64,
    /// The name of each timed pass, in order (two queries each).
    timed: Vec<&'static str>,
}

/// A query set with a begin and an end timestamp per pass, and its resolve buffer.
struct Timestamps {
    queries: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    /// Nanoseconds per tick.
    period: f64,
}

/// A submission's resolved timestamps on their way to the host.
struct InFlight {
    staging: wgpu::Buffer,
    names: Vec<&'static str>,
    mapped: std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
}

/// Timed passes per submission (two queries each); more are split into submissions.
const TIMED_PASSES: u32 = PARAMS_SLOTS as u32 + 1;

/// Dispatches one submission holds at most (more are split into several submissions).
const PARAMS_SLOTS: u64 = 512;

const USAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_DST)
    .union(wgpu::BufferUsages::COPY_SRC)
    .union(wgpu::BufferUsages::INDEX);

fn device_error(e: impl std::fmt::Display) -> BackendError {
    BackendError::Device(e.to_string())
}

impl WgpuBackend {
    /// Runs on an application's own device and queue (`adapter` names them in
    /// [`Backend::adapter_info`]). The device needs the adapter's storage-buffer limits for
    /// large scenes; every feature the kernels use is core WebGPU.
    pub fn from_device(
        adapter: wgpu::AdapterInfo,
        device: wgpu::Device,
        queue: wgpu::Queue,
    ) -> Self {
        Self::on(adapter, device, queue)
    }

    /// The wgpu buffer behind `buffer`, to bind in the application's own passes (a storage
    /// buffer of 32-bit words; usage STORAGE | COPY_SRC | COPY_DST | INDEX).
    pub fn raw_buffer(buffer: &WgpuBuffer) -> &wgpu::Buffer {
        &buffer.buffer
    }

    /// The graphics APIs an instance opens: `WGPU_BACKEND` where set (e.g. `vulkan`,
    /// `metal`, `dx12`), else every primary API of the platform (Vulkan, Metal, DX12). GL is
    /// left out: GLES has no storage buffers in the vertex stage, which the raster pass reads.
    pub fn instance_backends() -> wgpu::Backends {
        wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY)
    }

    /// Opens the best adapter of [`Self::instance_backends`] (a GPU, or lavapipe).
    pub fn new() -> Result<Self, BackendError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: Self::instance_backends(),
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        }))
        .map_err(|e| {
            BackendError::NoAdapter(format!(
                "wgpu found no adapter for {:?}: {e}",
                Self::instance_backends()
            ))
        })?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("backend-wgpu"),
            required_limits: adapter.limits(),
            // Stage times inside one submission where the adapter can take timestamps.
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            ..Default::default()
        }))
        .map_err(device_error)?;
        Ok(Self::on(info, device, queue))
    }

    fn on(info: wgpu::AdapterInfo, device: wgpu::Device, queue: wgpu::Queue) -> Self {
        let software = info.device_type == wgpu::DeviceType::Cpu;
        let timestamps = (device.features().contains(wgpu::Features::TIMESTAMP_QUERY)
            && kernel_contract::timestamps_wanted(software))
        .then(|| Timestamps {
            queries: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("pass times"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * TIMED_PASSES,
            }),
            resolve: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("pass times resolve"),
                size: 16 * TIMED_PASSES as u64,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            period: f64::from(queue.get_timestamp_period()),
        });
        let params_stride = u64::from(device.limits().min_uniform_buffer_offset_alignment)
            .max(kernel_contract::layout::PARAMS_BYTES as u64);
        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params ring"),
            size: params_stride * PARAMS_SLOTS,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let placeholder = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("placeholder"),
            size: 16,
            usage: USAGE,
            mapped_at_creation: false,
        });
        Self {
            device,
            queue,
            info,
            pipelines: RefCell::new(HashMap::new()),
            tables: RefCell::new(HashMap::new()),
            raster: RefCell::new(HashMap::new()),
            raster_targets: RefCell::new(None),
            params,
            params_stride,
            placeholder,
            pending: RefCell::new(None),
            counts: Cell::new(SubmitCounts::default()),
            timestamps,
            in_flight: RefCell::new(None),
            device_times: RefCell::new(None),
        }
    }

    /// The query indices of the next timed pass named `name` (none without timestamps),
    /// submitting first when the query set is full.
    pub(crate) fn time_pass(&self, name: &'static str) -> Option<(&wgpu::QuerySet, u32)> {
        let t = self.timestamps.as_ref()?;
        if self
            .pending
            .borrow()
            .as_ref()
            .is_some_and(|p| p.timed.len() as u32 == TIMED_PASSES)
        {
            self.submit();
        }
        let mut pending = self.pending();
        pending.timed.push(name);
        Some((&t.queries, 2 * (pending.timed.len() as u32 - 1)))
    }

    /// Reads the timestamps of the submission just waited for.
    fn collect_times(&self) {
        let Some(flight) = self.in_flight.borrow_mut().take() else {
            return;
        };
        let period = self.timestamps.as_ref().map_or(1.0, |t| t.period);
        let times = match flight.mapped.try_recv() {
            Ok(Ok(())) => flight
                .staging
                .slice(..)
                .get_mapped_range()
                .ok()
                .map(|bytes| {
                    let ticks: &[u64] = bytemuck::cast_slice(&bytes);
                    flight
                        .names
                        .iter()
                        .zip(ticks.chunks_exact(2))
                        .map(|(name, t)| (*name, t[1].saturating_sub(t[0]) as f64 * period * 1e-9))
                        .collect()
                }),
            _ => None,
        };
        *self.device_times.borrow_mut() = times;
    }

    /// Runs `record` on the pending encoder (started if there is none).
    pub(crate) fn record<R>(&self, record: impl FnOnce(&mut wgpu::CommandEncoder) -> R) -> R {
        record(&mut self.pending().encoder)
    }

    /// The pending work, started if there is none.
    fn pending(&self) -> std::cell::RefMut<'_, Pending> {
        std::cell::RefMut::map(self.pending.borrow_mut(), |pending| {
            pending.get_or_insert_with(|| Pending {
                encoder: self.device.create_command_encoder(&Default::default()),
                params: Vec::new(),
                slots: 0,
                timed: Vec::new(),
            })
        })
    }

    /// Submits the pending work (its parameter blocks uploaded first), without waiting.
    pub(crate) fn submit(&self) {
        let Some(mut pending) = self.pending.borrow_mut().take() else {
            return;
        };
        if !pending.params.is_empty() {
            // Ordered after every earlier submission and before this one.
            self.queue.write_buffer(&self.params, 0, &pending.params);
        }
        let flight = match (&self.timestamps, pending.timed.is_empty()) {
            (Some(t), false) => {
                let bytes = 16 * pending.timed.len() as u64;
                let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("pass times readback"),
                    size: bytes,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                let queries = 2 * pending.timed.len() as u32;
                pending
                    .encoder
                    .resolve_query_set(&t.queries, 0..queries, &t.resolve, 0);
                pending
                    .encoder
                    .copy_buffer_to_buffer(&t.resolve, 0, &staging, 0, bytes);
                Some((staging, std::mem::take(&mut pending.timed)))
            }
            _ => None,
        };
        self.queue.submit([pending.encoder.finish()]);
        if let Some((staging, names)) = flight {
            // Mapped by the next wait.
            let (send, mapped) = std::sync::mpsc::channel();
            staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
                let _ = send.send(r);
            });
            *self.in_flight.borrow_mut() = Some(InFlight {
                staging,
                names,
                mapped,
            });
        }
        let mut counts = self.counts.get();
        counts.submissions += 1;
        self.counts.set(counts);
    }

    /// Waits on the host for everything submitted.
    pub(crate) fn wait(&self) -> Result<(), BackendError> {
        let mut counts = self.counts.get();
        counts.waits += 1;
        self.counts.set(counts);
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(device_error)?;
        self.collect_times();
        Ok(())
    }

    /// The byte offset of a free parameter slot holding `block` (`dispatch` makes room).
    fn params_slot(&self, block: &[u32; 8]) -> u64 {
        let mut pending = self.pending();
        debug_assert!(
            pending.slots < PARAMS_SLOTS,
            "dispatch submits a full ring first"
        );
        let offset = pending.slots * self.params_stride;
        pending.params.resize(offset as usize, 0);
        pending
            .params
            .extend_from_slice(bytemuck::cast_slice(block));
        pending.slots += 1;
        offset
    }

    fn pipeline(&self, kernel: &Kernel) -> Result<wgpu::ComputePipeline, BackendError> {
        if let Some(e) = kernels::unsupported(kernel) {
            return Err(e);
        }
        let order = kernels::module_order(kernel);
        let key = (kernel.name(), order);
        if let Some(p) = self.pipelines.borrow().get(&key) {
            return Ok(p.clone());
        }
        let source = gpu_kernels::module_source(kernel.name(), order);
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(kernel.name()),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            });
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(kernel.name()),
                layout: None,
                module: &module,
                entry_point: Some("main"),
                compilation_options: Default::default(),
                cache: None,
            });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(BackendError::Device(format!(
                "{} at order {order}: {e}",
                kernel.name()
            )));
        }
        self.pipelines.borrow_mut().insert(key, pipeline.clone());
        Ok(pipeline)
    }

    /// The sphere log table, the OL table and the inside DC of `order`, uploaded once.
    fn tables(&self, order: u32) -> (wgpu::Buffer, wgpu::Buffer, f32) {
        if let Some(t) = self.tables.borrow().get(&order) {
            return t.clone();
        }
        let t = kernels::table_data(order);
        let upload = |label: &str, data: &[f32]| {
            let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (4 * data.len().max(1)) as u64,
                usage: USAGE,
                mapped_at_creation: false,
            });
            self.queue
                .write_buffer(&buffer, 0, bytemuck::cast_slice(data));
            buffer
        };
        let entry = (
            upload("log_table", &t.log_table),
            upload("ol_table", &t.ol_table),
            t.inside_dc,
        );
        self.tables.borrow_mut().insert(order, entry.clone());
        entry
    }

    /// Copies of `buffers` to the host after all recorded work: one submission, one wait.
    fn read_many(&self, buffers: &[(&wgpu::Buffer, u64)]) -> Result<Vec<Vec<u8>>, BackendError> {
        let staging: Vec<wgpu::Buffer> = buffers
            .iter()
            .map(|(buffer, size)| {
                let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("readback"),
                    size: *size,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                self.record(|encoder| encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, *size));
                staging
            })
            .collect();
        self.submit();
        let (send, receive) = std::sync::mpsc::channel();
        for s in &staging {
            let send = send.clone();
            s.slice(..).map_async(wgpu::MapMode::Read, move |r| {
                let _ = send.send(r);
            });
        }
        self.wait()?;
        for _ in 0..staging.len() {
            receive
                .recv()
                .map_err(device_error)?
                .map_err(device_error)?;
        }
        staging
            .iter()
            .map(|s| {
                let bytes = s
                    .slice(..)
                    .get_mapped_range()
                    .map_err(device_error)?
                    .to_vec();
                s.unmap();
                Ok(bytes)
            })
            .collect()
    }

    fn read_bytes(&self, buffer: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, BackendError> {
        Ok(self.read_many(&[(buffer, size)])?.remove(0))
    }
}

impl Backend for WgpuBackend {
    type Buffer = WgpuBuffer;

    fn adapter_info(&self) -> AdapterInfo {
        AdapterInfo {
            backend: "wgpu",
            device: format!("{} ({:?})", self.info.name, self.info.device_type),
            driver: format!("{} {}", self.info.driver, self.info.driver_info),
        }
    }

    fn create_buffer(&self, label: &'static str, words: usize) -> Result<WgpuBuffer, BackendError> {
        let words = words.max(1);
        let limits = self.device.limits();
        let limit = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        BackendError::check_size(label, words, limit)?;
        Ok(WgpuBuffer {
            buffer: self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: 4 * words as u64,
                usage: USAGE,
                mapped_at_creation: false,
            }),
            words,
        })
    }

    fn write_buffer(&self, buffer: &WgpuBuffer, data: &[u32]) -> Result<(), BackendError> {
        if data.len() > buffer.words {
            return Err(BackendError::Device(format!(
                "writing {} words into a buffer of {}",
                data.len(),
                buffer.words
            )));
        }
        if data.is_empty() {
            return Ok(());
        }
        if self.pending.borrow().is_some() {
            // After the recorded dispatches that read the old contents.
            let staging = self
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("upload"),
                    contents: bytemuck::cast_slice(data),
                    usage: wgpu::BufferUsages::COPY_SRC,
                });
            let size = 4 * data.len() as u64;
            self.record(|encoder| {
                encoder.copy_buffer_to_buffer(&staging, 0, &buffer.buffer, 0, size)
            });
        } else {
            self.queue
                .write_buffer(&buffer.buffer, 0, bytemuck::cast_slice(data));
        }
        Ok(())
    }

    fn read_buffer(&self, buffer: &WgpuBuffer) -> Result<Vec<u32>, BackendError> {
        let bytes = self.read_bytes(&buffer.buffer, 4 * buffer.words as u64)?;
        Ok(bytemuck::cast_slice(&bytes).to_vec())
    }

    fn supports(&self, kernel: &Kernel) -> bool {
        kernels::unsupported(kernel).is_none()
    }

    fn prepare(&self, kernel: &Kernel) -> Result<(), BackendError> {
        self.pipeline(kernel)?;
        if matches!(kernel, Kernel::AccumulateLog(_) | Kernel::Exp { .. }) {
            self.tables(kernels::module_order(kernel));
        }
        Ok(())
    }

    fn dispatch(&self, dispatch: &Dispatch<'_, WgpuBuffer>) -> Result<(), BackendError> {
        let (kernel, items) = (dispatch.kernel(), dispatch.items());
        if items == 0 {
            return Ok(());
        }
        let pipeline = self.pipeline(kernel)?;
        let (log_table, ol_table, inside_dc) = self.tables(kernels::module_order(kernel));
        // Room for both the parameter slot and the timed pass in one submission.
        if self
            .pending
            .borrow()
            .as_ref()
            .is_some_and(|p| p.slots == PARAMS_SLOTS || p.timed.len() as u32 == TIMED_PASSES)
        {
            self.submit();
        }
        let params_offset = self.params_slot(&kernel.params_block(items, inside_dc)?);
        // Slot k is binding k; an optional binding left out gets the placeholder.
        let mut entries: Vec<wgpu::BindGroupEntry> = dispatch
            .slots()
            .enumerate()
            .map(|(k, (_, slot))| wgpu::BindGroupEntry {
                binding: k as u32,
                resource: slot
                    .map_or(&self.placeholder, |b| &b.buffer)
                    .as_entire_binding(),
            })
            .collect();
        entries.push(wgpu::BindGroupEntry {
            binding: PARAMS_BINDING,
            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: &self.params,
                offset: params_offset,
                size: std::num::NonZeroU64::new(kernel_contract::layout::PARAMS_BYTES as u64),
            }),
        });
        if let Some(table) = kernel.table() {
            let buffer = if table == LOG_TABLE {
                &log_table
            } else {
                &ol_table
            };
            entries.push(wgpu::BindGroupEntry {
                binding: table.binding,
                resource: buffer.as_entire_binding(),
            });
        }
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(kernel.name()),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        let timed = self.time_pass(kernel.name());
        self.record(|encoder| {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(kernel.name()),
                timestamp_writes: timed.map(|(query_set, first)| {
                    wgpu::ComputePassTimestampWrites {
                        query_set,
                        beginning_of_pass_write_index: Some(first),
                        end_of_pass_write_index: Some(first + 1),
                    }
                }),
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &group, &[]);
            pass.dispatch_workgroups(items.div_ceil(64), 1, 1);
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(BackendError::Bindings {
                kernel: kernel.name(),
                reason: e.to_string(),
            });
        }
        Ok(())
    }

    fn raster(
        &self,
        pass: &RasterPass,
        positions: &WgpuBuffer,
        colors: &WgpuBuffer,
        indices: &WgpuBuffer,
        triangles: u32,
    ) -> Result<Image, BackendError> {
        crate::raster::draw(self, pass, positions, colors, indices, triangles)
    }

    fn sync(&self) -> Result<(), BackendError> {
        self.submit();
        self.wait()
    }

    fn read_buffers(&self, buffers: &[&WgpuBuffer]) -> Result<Vec<Vec<u32>>, BackendError> {
        let sized: Vec<(&wgpu::Buffer, u64)> = buffers
            .iter()
            .map(|b| (&b.buffer, 4 * b.words as u64))
            .collect();
        Ok(self
            .read_many(&sized)?
            .iter()
            .map(|bytes| bytemuck::cast_slice(bytes).to_vec())
            .collect())
    }

    fn submit_counts(&self) -> SubmitCounts {
        self.counts.get()
    }

    fn device_times(&self) -> Option<Vec<(&'static str, f64)>> {
        self.device_times.borrow().clone()
    }
}

impl WgpuBackend {
    /// The device the backend runs on (its own, or the application's).
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// The queue the backend submits to.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    /// Submits the recorded work without waiting, so that what the application submits to
    /// [`Self::queue`] next runs after it (a renderer drawing [`Self::raw_buffer`]s of the
    /// frame just shaded). A no-op when nothing is recorded.
    pub fn submit_recorded(&self) {
        self.submit();
    }

    pub(crate) fn raster_pipeline(&self, samples: u32) -> wgpu::RenderPipeline {
        if let Some(p) = self.raster.borrow().get(&samples) {
            return p.clone();
        }
        let p = crate::raster::raster_pipeline(&self.device, samples);
        self.raster.borrow_mut().insert(samples, p.clone());
        p
    }

    /// The raster targets of `size` (width, height, samples), made when the size changes.
    pub(crate) fn raster_targets(
        &self,
        size: (u32, u32, u32),
    ) -> std::rc::Rc<crate::raster::RasterTargets> {
        let mut kept = self.raster_targets.borrow_mut();
        match &*kept {
            Some(targets) if targets.size == size => targets.clone(),
            _ => kept
                .insert(std::rc::Rc::new(crate::raster::RasterTargets::new(
                    &self.device,
                    size,
                )))
                .clone(),
        }
    }

    pub(crate) fn read_raw(
        &self,
        buffer: &wgpu::Buffer,
        size: u64,
    ) -> Result<Vec<u8>, BackendError> {
        self.read_bytes(buffer, size)
    }
}
