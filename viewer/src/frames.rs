//! Where the window's frames come from: the frame pipeline on the wgpu backend, running on
//! the window's own device (the frame never leaves it), or on the CPU backend (its raster
//! image uploaded each frame). Both are set up again from the scene when a setting changes.

use backend_cpu::CpuBackend;
use backend_wgpu::WgpuBackend;
use runtime::reference::{compare, compare_full, reference_frame, ErrorStats, Lights};
use runtime::timing::StageTimes;
use runtime::{Backend, FramePipeline, FramePose, PairStats, RasterPass, RuntimeError};
use scene::Scene;

use crate::draw::FrameImage;

/// Which backend computes the frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SourceKind {
    /// wgpu on the window's device.
    Wgpu,
    /// The CPU backend; the window shows its image.
    Cpu,
}

impl SourceKind {
    /// Its name as `--backend` spells it.
    pub fn name(self) -> &'static str {
        match self {
            SourceKind::Wgpu => "wgpu",
            SourceKind::Cpu => "cpu",
        }
    }
}

/// A backend and the pipeline built on it for one scene.
// One per window, made when a setting changes: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
pub enum Source {
    /// On the window's device.
    Wgpu(WgpuBackend, FramePipeline<WgpuBackend>),
    /// On the CPU.
    Cpu(CpuBackend, FramePipeline<CpuBackend>),
}

/// The error of one frame against a ray-traced reference.
#[derive(Clone, Copy, Debug)]
pub struct ReferenceError {
    /// The frame.
    pub frame: usize,
    /// Rays per vertex.
    pub rays: usize,
    /// Against the environment image (what the user sees).
    pub full: ErrorStats,
    /// Against its SH projection (visibility alone).
    pub projected: ErrorStats,
    /// Seconds the tracing took.
    pub seconds: f64,
}

impl Source {
    /// Sets `scene` up on `kind` (the wgpu backend on `device` and `queue`).
    pub fn new(
        kind: SourceKind,
        gpu: &crate::draw::Gpu,
        scene: &Scene,
        sync_stages: bool,
    ) -> Result<Self, RuntimeError> {
        Ok(match kind {
            SourceKind::Wgpu => {
                let backend = WgpuBackend::from_device(
                    gpu.adapter.get_info(),
                    gpu.device.clone(),
                    gpu.queue.clone(),
                );
                // A kernel the backend lacks (the accurate exp) fails here, by name.
                let mut pipeline = FramePipeline::new(&backend, scene)?;
                pipeline.set_sync_stages(sync_stages);
                Source::Wgpu(backend, pipeline)
            }
            SourceKind::Cpu => {
                let backend = CpuBackend::new();
                let pipeline = FramePipeline::new(&backend, scene)?;
                Source::Cpu(backend, pipeline)
            }
        })
    }

    /// The pipeline's plan, for the overlay.
    pub fn plan(&self) -> &runtime::Plan {
        match self {
            Source::Wgpu(_, p) => &p.plan,
            Source::Cpu(_, p) => &p.plan,
        }
    }

    /// The adapter, for the overlay.
    pub fn adapter(&self) -> String {
        let info = match self {
            Source::Wgpu(b, _) => b.adapter_info(),
            Source::Cpu(b, _) => b.adapter_info(),
        };
        format!("{} ({})", info.device, info.backend)
    }

    /// Shades `pose` and hands the frame to `show` (the device buffers, submitted; or the
    /// CPU's image from `pass`'s camera). Returns the host's time per stage.
    pub fn frame<R>(
        &self,
        scene: &Scene,
        pose: &FramePose,
        pass: &RasterPass,
        show: impl FnOnce(FrameImage<'_>) -> R,
    ) -> Result<(StageTimes, R), RuntimeError> {
        match self {
            Source::Wgpu(backend, pipeline) => {
                let times = pipeline.shade_pose(backend, scene, pose)?;
                // The frame's compute work goes first; the window's passes follow it on the
                // same queue.
                backend.submit_recorded();
                let buffers = pipeline.frame_buffers();
                let shown = show(FrameImage::Device {
                    positions: WgpuBackend::raw_buffer(buffers.positions),
                    radiance: WgpuBackend::raw_buffer(buffers.radiance),
                    indices: WgpuBackend::raw_buffer(buffers.indices),
                    triangles: pipeline.layout.triangles as u32,
                });
                Ok((times, shown))
            }
            Source::Cpu(backend, pipeline) => {
                let mut times = pipeline.shade_pose(backend, scene, pose)?;
                let start = std::time::Instant::now();
                let image = pipeline.raster_view(backend, pass)?;
                times.add(runtime::timing::Stage::Raster, start.elapsed());
                Ok((times, show(FrameImage::Host(&image))))
            }
        }
    }

    /// The last frame's culling counts (a readback).
    pub fn pairs(&self) -> Result<PairStats, RuntimeError> {
        match self {
            Source::Wgpu(b, p) => p.pair_stats(b),
            Source::Cpu(b, p) => p.pair_stats(b),
        }
    }

    /// The error of the last frame (frame `frame` of `scene`, in the scene's own pose)
    /// against a reference traced with `rays` rays per vertex.
    pub fn reference_error(
        &self,
        scene: &Scene,
        frame: usize,
        rays: usize,
    ) -> Result<ReferenceError, RuntimeError> {
        let vertices = match self {
            Source::Wgpu(b, p) => p.vertices(b)?,
            Source::Cpu(b, p) => p.vertices(b)?,
        };
        let reference = reference_frame(
            scene,
            frame,
            rays,
            0x5EED + frame as u64,
            Lights::ProjectedAndFull,
        );
        Ok(ReferenceError {
            frame,
            rays,
            full: compare_full(&vertices.radiance, &reference).expect("the full light was traced"),
            projected: compare(&vertices.radiance, &reference),
            seconds: reference.seconds,
        })
    }
}
