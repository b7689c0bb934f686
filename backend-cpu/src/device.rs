//! Buffers and dispatch of the CPU backend.

use rayon::prelude::*;
use sh_core::lanes::Isa;
use std::sync::RwLock;

use kernel_contract::{
    Access, AdapterInfo, Backend, BackendError, Dispatch, Image, Kernel, RasterPass,
};

use crate::kernels::{self, Bound};
use crate::raster::{render, Frame, Vertices};

/// The CPU backend (rayon's global thread pool).
#[derive(Debug)]
pub struct CpuBackend {
    /// The last raster pass's framebuffer, reused by the next one of the same size (a fresh
    /// one every frame cost more in page faults than in drawing).
    frame: std::sync::Mutex<Option<Frame>>,
    /// The instruction set of the kernels that have lanes paths.
    isa: Isa,
}

impl Default for CpuBackend {
    fn default() -> Self {
        Self::with_isa(Isa::active())
    }
}

/// A buffer of 32-bit words in host memory.
#[derive(Debug)]
pub struct CpuBuffer {
    label: &'static str,
    words: RwLock<Vec<u32>>,
}

impl CpuBackend {
    /// The backend on rayon's global pool, its kernels on [`Isa::active`] (the best
    /// instruction set this CPU has, unless `PRT_CPU_ISA` names another).
    pub fn new() -> Self {
        Self::default()
    }

    /// The backend with its kernels on `isa` (the conformance suite runs the scalar path
    /// beside the vectorised one). Panics when this CPU lacks `isa` ([`Isa::available`]).
    pub fn with_isa(isa: Isa) -> Self {
        isa.assert_available();
        Self {
            frame: Default::default(),
            isa,
        }
    }

    /// The instruction set the kernels run on.
    pub fn isa(&self) -> Isa {
        self.isa
    }
}

fn check_len(kernel: &Kernel, name: &str, words: usize, need: usize) -> Result<(), BackendError> {
    if words < need {
        return Err(BackendError::Bindings {
            kernel: kernel.name(),
            reason: format!("{name} holds {words} words, {need} needed"),
        });
    }
    Ok(())
}

impl Backend for CpuBackend {
    type Buffer = CpuBuffer;

    fn adapter_info(&self) -> AdapterInfo {
        AdapterInfo {
            backend: "cpu",
            device: format!(
                "CPU ({} kernels), {} rayon threads",
                self.isa.name(),
                rayon::current_num_threads()
            ),
            driver: "backend-cpu".into(),
        }
    }

    fn create_buffer(&self, label: &'static str, words: usize) -> Result<CpuBuffer, BackendError> {
        Ok(CpuBuffer {
            label,
            words: RwLock::new(vec![0; words.max(1)]),
        })
    }

    fn write_buffer(&self, buffer: &CpuBuffer, data: &[u32]) -> Result<(), BackendError> {
        let mut words = buffer.words.write().expect("buffer lock");
        if data.len() > words.len() {
            return Err(BackendError::Device(format!(
                "writing {} words into {} of {}",
                data.len(),
                buffer.label,
                words.len()
            )));
        }
        words[..data.len()].copy_from_slice(data);
        Ok(())
    }

    fn read_buffer(&self, buffer: &CpuBuffer) -> Result<Vec<u32>, BackendError> {
        Ok(buffer.words.read().expect("buffer lock").clone())
    }

    fn supports(&self, kernel: &Kernel) -> bool {
        kernels::prepare(kernel).is_ok()
    }

    fn prepare(&self, kernel: &Kernel) -> Result<(), BackendError> {
        kernels::prepare(kernel)
    }

    fn dispatch(&self, dispatch: &Dispatch<'_, CpuBuffer>) -> Result<(), BackendError> {
        let kernel = dispatch.kernel();
        let items = dispatch.items() as usize;
        let mut reads = Vec::new();
        let mut writes = Vec::new();
        for (binding, slot) in dispatch.slots() {
            let Some(buffer) = slot else { continue };
            let need = kernel.words_needed(binding, items);
            match binding.access {
                Access::Read => {
                    let guard = buffer.words.read().expect("buffer lock");
                    check_len(kernel, binding.name, guard.len(), need)?;
                    reads.push((binding.name, guard));
                }
                Access::ReadWrite => {
                    let guard = buffer.words.write().expect("buffer lock");
                    check_len(kernel, binding.name, guard.len(), need)?;
                    writes.push((binding.name, guard));
                }
            }
        }
        let mut bound = Bound::new(
            kernel,
            reads
                .iter()
                .map(|(name, g)| (*name, g.as_slice()))
                .collect(),
            writes
                .iter_mut()
                .map(|(name, g)| (*name, g.as_mut_slice()))
                .collect(),
        );
        kernels::run(kernel, &mut bound, items, self.isa)
    }

    fn raster(
        &self,
        pass: &RasterPass,
        positions: &CpuBuffer,
        colors: &CpuBuffer,
        indices: &CpuBuffer,
        triangles: u32,
    ) -> Result<Image, BackendError> {
        let positions = positions.words.read().expect("lock");
        let colors = colors.words.read().expect("lock");
        let indices = indices.words.read().expect("lock");
        let positions: &[[f32; 4]] = bytemuck::cast_slice(&positions);
        let colors: &[[f32; 4]] = bytemuck::cast_slice(&colors);
        let triangles = triangles as usize;
        if indices.len() < 3 * triangles {
            return Err(BackendError::Bindings {
                kernel: "raster",
                reason: format!("{} index words for {triangles} triangles", indices.len()),
            });
        }
        let indices: &[[u32; 3]] = bytemuck::cast_slice(&indices[..3 * triangles]);
        let limit = positions.len().min(colors.len());
        let beyond = |i: &u32| *i as usize >= limit;
        if let Some(bad) = indices
            .par_chunks(1 << 16)
            .find_map_first(|chunk| chunk.iter().flatten().copied().find(beyond))
        {
            return Err(BackendError::Bindings {
                kernel: "raster",
                reason: format!("index {bad} beyond the {limit} vertices"),
            });
        }
        if !matches!(pass.samples, 1 | kernel_contract::MSAA_SAMPLES) {
            return Err(BackendError::Bindings {
                kernel: "raster",
                reason: format!("{} samples per pixel (1 or 4)", pass.samples),
            });
        }
        let mut kept = self.frame.lock().expect("frame lock");
        let frame = kept.get_or_insert_with(|| Frame::new(0, 0, 1, pass.clear).on(self.isa));
        let vertices = Vertices::Transformed {
            positions,
            view_projection: &pass.view_projection,
        };
        let size = (
            pass.width as usize,
            pass.height as usize,
            pass.samples as usize,
        );
        let (color, coverage) = render(frame, size, pass.clear, vertices, colors, indices);
        Ok(Image {
            width: frame.width,
            height: frame.height,
            color,
            coverage,
        })
    }

    fn sync(&self) -> Result<(), BackendError> {
        Ok(())
    }
}
