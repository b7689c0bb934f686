//! Backend against backend: the same scene and frames rendered on a backend and on the CPU
//! reference, compared per vertex (relative-plus-absolute tolerance on radiance) and per
//! pixel (tone-mapped 8-bit channels). On a mismatch the expected, actual and difference
//! images are written to `target/conformance/<backend>-<adapter>/`.

use std::path::PathBuf;

use backend_cpu::CpuBackend;
use runtime::image::{tone_map, Image};
use runtime::{Backend, FramePipeline};
use scene::Scene;

/// Per-vertex radiance may differ by `max(relative * |a + b|, absolute)`.
#[derive(Clone, Copy, Debug)]
pub struct Tolerance {
    /// Relative part.
    pub relative: f32,
    /// Absolute floor.
    pub absolute: f32,
}

/// f32 kernels with different operation orders and FMA contraction, and the GPU's `exp`,
/// `acos`, `log` and `sqrt` within their WGSL error bounds, differ from the CPU's in the last
/// few bits; SHEXP's squarings amplify that, so the radiance tolerance is 1e-3 relative.
pub const RADIANCE: Tolerance = Tolerance {
    relative: 1e-3,
    absolute: 1e-4,
};

/// The stiff cases' tolerance: HYB and PS square their result up to six times there (and OL
/// reads the last table entry), which multiplies a last-bit difference of `exp` by up to 2^6.
pub const STIFF_RADIANCE: Tolerance = Tolerance {
    relative: 2e-3,
    absolute: 1e-4,
};

/// Vertex values allowed beyond the tolerance, as a fraction of all, and how far beyond (in
/// tolerances) any may be. The kernels take discrete decisions at thresholds (culling angle,
/// horizon, own-sphere margin, inside a sphere); a pair within an ulp of one can fall on
/// either side on two backends and change that vertex by one small sphere's share (measured
/// on the default scene: 1 vertex in 6515 per frame, 2.8 tolerances).
pub const VERTEX_FLIP_FRACTION: f64 = 5e-4;
/// No vertex may be beyond this many tolerances.
pub const VERTEX_FLIP_LIMIT: f32 = 20.0;

/// Images: at least this fraction of channel values within `NEAR` of the CPU's, none beyond
/// `FAR` (8-bit steps after tone mapping) except the driver allowance below.
pub const PIXEL_FRACTION: f64 = 0.999;
/// Channels within this many 8-bit steps count as near.
pub const NEAR: u8 = 2;
/// No channel beyond this many steps but the driver allowance.
pub const FAR: u8 = 8;

/// Pixels per frame that may differ beyond `FAR`, by adapter, with the reason. llvmpipe
/// snaps to the same 1/256 pixel grid as the CPU rasterizer, but its vertex shader computes
/// clip positions with fused multiply-adds, so a vertex can land one grid step away and an
/// edge pixel whose center lies within that step of a silhouette changes hands (measured: at
/// most 2 pixels per 640x360 frame).
pub fn edge_pixel_allowance(adapter: &runtime::AdapterInfo) -> (usize, &'static str) {
    if adapter.device.contains("llvmpipe") {
        (
            4,
            "llvmpipe: FMA in the vertex stage moves silhouette pixels",
        )
    } else {
        (0, "no allowance")
    }
}

/// What one case measured.
#[derive(Clone, Debug)]
pub struct CaseReport {
    /// The case's name.
    pub case: String,
    /// Vertex values beyond tolerance.
    pub vertices_outside: usize,
    /// Vertex values compared.
    pub vertex_values: usize,
    /// The worst value, in tolerances.
    pub worst_vertex: f32,
    /// The largest channel difference, 8-bit steps.
    pub max_pixel: u8,
    /// The 99.9th percentile channel difference.
    pub p999_pixel: u8,
    /// Fraction of channels within `NEAR`.
    pub within_near: f64,
    /// The most pixels beyond `FAR` in one frame.
    pub beyond_far: usize,
    /// Pixels per frame allowed beyond `FAR` on this adapter.
    pub allowance: usize,
}

impl CaseReport {
    /// Whether the case is within every bound.
    pub fn passed(&self) -> bool {
        self.vertices_outside as f64 <= VERTEX_FLIP_FRACTION * self.vertex_values as f64
            && self.worst_vertex <= VERTEX_FLIP_LIMIT
            && self.beyond_far <= self.allowance
            && self.within_near >= PIXEL_FRACTION
    }
}

/// Two tone-mapped 8-bit RGB images of one size, channel by channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelReport {
    /// The largest channel difference, 8-bit steps.
    pub max: u8,
    /// The 99.9th percentile channel difference.
    pub p999: u8,
    /// Fraction of channels within [`NEAR`].
    pub within_near: f64,
    /// Pixels with a channel beyond [`FAR`].
    pub beyond_far: usize,
}

impl PixelReport {
    /// Whether the images agree as the conformance suite requires of two backends
    /// (`allowance` pixels beyond [`FAR`], from [`edge_pixel_allowance`]).
    pub fn passed(&self, allowance: usize) -> bool {
        self.within_near >= PIXEL_FRACTION && self.beyond_far <= allowance
    }
}

/// Compares `a` and `b` (RGB bytes, one size) as the conformance suite compares frames.
pub fn compare_pixels(a: &[u8], b: &[u8]) -> PixelReport {
    channel_stats(a, b).0
}

fn channel_stats(a: &[u8], b: &[u8]) -> (PixelReport, Vec<u8>) {
    let mut diffs: Vec<u8> = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).collect();
    let within_near =
        diffs.iter().filter(|d| **d <= NEAR).count() as f64 / diffs.len().max(1) as f64;
    let beyond_far = diffs
        .chunks_exact(3)
        .filter(|p| p.iter().any(|d| *d > FAR))
        .count();
    let image = diffs.clone();
    diffs.sort_unstable();
    let max = diffs.last().copied().unwrap_or(0);
    let p999 = diffs[((diffs.len() as f64 * 0.999) as usize).min(diffs.len().saturating_sub(1))];
    (
        PixelReport {
            max,
            p999,
            within_near,
            beyond_far,
        },
        image,
    )
}

fn write_png(path: &std::path::Path, width: usize, height: usize, rgb: &[u8]) {
    let _ = image::save_buffer(
        path,
        rgb,
        width as u32,
        height as u32,
        image::ColorType::Rgb8,
    );
}

fn artifacts_dir<B: Backend>(backend: &B) -> PathBuf {
    let info = backend.adapter_info();
    let adapter: String = info
        .device
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../target/conformance")
        .join(format!("{}-{adapter}", info.backend));
    let _ = std::fs::create_dir_all(&dir);
    dir
}

/// Renders `frames` of `scene` on `backend` and on the CPU's scalar path and compares them.
pub fn compare_with_cpu<B: Backend>(
    backend: &B,
    case: &str,
    scene: &Scene,
    frames: &[usize],
    tolerance: Tolerance,
) -> CaseReport {
    // The reference is the scalar path (the vectorised kernels are compared with it too).
    let cpu = CpuBackend::with_isa(sh_core::lanes::Isa::Scalar);
    let expected = FramePipeline::new(&cpu, scene).expect("cpu pipeline");
    let actual = FramePipeline::new(backend, scene).expect("backend pipeline");
    let mut report = CaseReport {
        case: case.into(),
        vertices_outside: 0,
        vertex_values: 0,
        worst_vertex: 0.0,
        max_pixel: 0,
        p999_pixel: 0,
        within_near: 1.0,
        beyond_far: 0,
        allowance: edge_pixel_allowance(&backend.adapter_info()).0,
    };
    for &frame in frames {
        let e = expected.render(&cpu, scene, frame).expect("cpu frame");
        let a = actual.render(backend, scene, frame).expect("backend frame");
        let (ev, av) = (
            expected.vertices(&cpu).unwrap(),
            actual.vertices(backend).unwrap(),
        );
        for (x, y) in ev
            .radiance
            .iter()
            .flatten()
            .zip(av.radiance.iter().flatten())
        {
            let allowed = (tolerance.relative * (x + y).abs()).max(tolerance.absolute);
            let d = (x - y).abs();
            if d > allowed || !y.is_finite() {
                report.vertices_outside += 1;
            }
            report.vertex_values += 1;
            report.worst_vertex = report.worst_vertex.max(d / allowed);
        }
        let exposure = scene.exposure as f32;
        let (ei, ai) = (tone_map(&e.image, exposure), tone_map(&a.image, exposure));
        let (pixels, diff) = channel_stats(&ei, &ai);
        report.beyond_far = report.beyond_far.max(pixels.beyond_far);
        report.max_pixel = report.max_pixel.max(pixels.max);
        report.p999_pixel = report.p999_pixel.max(pixels.p999);
        report.within_near = report.within_near.min(pixels.within_near);
        if !report.passed() {
            let dir = artifacts_dir(backend);
            let Image { width, height, .. } = e.image;
            let scaled: Vec<u8> = diff.iter().map(|d| d.saturating_mul(16)).collect();
            write_png(
                &dir.join(format!("{case}_{frame}_expected.png")),
                width,
                height,
                &ei,
            );
            write_png(
                &dir.join(format!("{case}_{frame}_actual.png")),
                width,
                height,
                &ai,
            );
            write_png(
                &dir.join(format!("{case}_{frame}_difference.png")),
                width,
                height,
                &scaled,
            );
        }
    }
    report
}
