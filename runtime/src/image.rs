//! Frames as the backends return them (linear RGB, row 0 at the top) and their output:
//! tone-mapped 8-bit sRGB PNG and linear 32-bit float OpenEXR.

pub use kernel_contract::Image;

/// Why a frame could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct WriteError {
    /// The file.
    pub path: String,
    /// What failed.
    pub reason: String,
}

/// Writing a frame to a file. [`Image`] is the backends' type (kernel-contract, which knows
/// no file formats), so its output is this trait's.
pub trait ImageFile {
    /// Writes the tone-mapped frame (see [`tone_map`]) as an 8-bit sRGB PNG.
    fn write_png(&self, path: &std::path::Path, exposure: f32) -> Result<(), WriteError>;
    /// Writes the linear radiance as a 32-bit float OpenEXR file.
    fn write_exr(&self, path: &std::path::Path) -> Result<(), WriteError>;
}

impl ImageFile for Image {
    fn write_png(&self, path: &std::path::Path, exposure: f32) -> Result<(), WriteError> {
        let error = |e: image::ImageError| WriteError {
            path: path.display().to_string(),
            reason: e.to_string(),
        };
        image::save_buffer(
            path,
            &tone_map(self, exposure),
            self.width as u32,
            self.height as u32,
            image::ColorType::Rgb8,
        )
        .map_err(error)
    }

    fn write_exr(&self, path: &std::path::Path) -> Result<(), WriteError> {
        let error = |reason: String| WriteError {
            path: path.display().to_string(),
            reason,
        };
        let raw: Vec<f32> = self.color.iter().flatten().copied().collect();
        let buffer = image::Rgb32FImage::from_raw(self.width as u32, self.height as u32, raw)
            .ok_or_else(|| error("pixel count does not match the size".into()))?;
        image::DynamicImage::ImageRgb32F(buffer)
            .save(path)
            .map_err(|e| error(e.to_string()))
    }
}

/// Linear radiance to 8-bit sRGB: `exposure` scale, Reinhard `x / (1 + x)`, sRGB transfer,
/// `floor(255 srgb + 0.5)`. The transfer is not evaluated per channel: a table of the 255
/// smallest tone-mapped values that reach each byte (found once, by bisection on the formula
/// itself, [`srgb_byte_formula`]) gives the same bytes without a `powf` per channel. The
/// table is entered by the value's top 16 bits (a second table holds the byte at the start
/// of each such bucket, which is narrower than a byte's step), so a channel costs a lookup
/// and a comparison where a search over the 255 entries was 8 dependent ones. Rows are
/// encoded in parallel.
pub fn tone_map(frame: &Image, exposure: f32) -> Vec<u8> {
    use rayon::prelude::*;
    let (thresholds, buckets) = (byte_thresholds(), bucket_bytes());
    let encode = |v: f32| {
        let x = v.max(0.0) * exposure;
        let mapped = x / (1.0 + x);
        // Byte 0 up to the first threshold (above 0), for NaN and a negative exposure too,
        // as the search over the thresholds gave.
        if mapped.is_nan() || mapped <= 0.0 {
            return 0;
        }
        // Bits of (0, 1] order as the values; the top 16 pick the bucket.
        let bucket = (mapped.to_bits() >> BUCKET_SHIFT).min(LAST_BUCKET);
        let mut byte = buckets[bucket as usize];
        while byte < 255 && thresholds[byte as usize] <= mapped {
            byte += 1;
        }
        byte
    };
    let mut out = vec![0u8; 3 * frame.color.len()];
    const PIXELS_PER_TASK: usize = 4096;
    out.par_chunks_mut(3 * PIXELS_PER_TASK)
        .zip(frame.color.par_chunks(PIXELS_PER_TASK))
        .for_each(|(bytes, pixels)| {
            for (b, rgb) in bytes.chunks_exact_mut(3).zip(pixels) {
                b.copy_from_slice(&rgb.map(encode));
            }
        });
    out
}

/// The bits below a bucket's: an f32 with its top 16 bits fixed spans at most 2^-7 of its
/// value, less than the sRGB transfer's byte step anywhere in [0, 1].
const BUCKET_SHIFT: u32 = 16;
/// The bucket of 1.0, the last a tone-mapped value reaches.
const LAST_BUCKET: u32 = 0x3f80_0000 >> BUCKET_SHIFT;

/// Per bucket (top 16 bits of a value in `[0, 1]`), the byte of the bucket's smallest value:
/// the count of [`byte_thresholds`] entries at most it.
fn bucket_bytes() -> &'static [u8; LAST_BUCKET as usize + 1] {
    static TABLE: std::sync::OnceLock<[u8; LAST_BUCKET as usize + 1]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let thresholds = byte_thresholds();
        std::array::from_fn(|b| {
            let start = f32::from_bits((b as u32) << BUCKET_SHIFT);
            thresholds.partition_point(|&t| t <= start) as u8
        })
    })
}

/// The byte of a tone-mapped value `mapped` in `[0, 1]` by the sRGB transfer as written:
/// the definition [`tone_map`]'s table reproduces (its tests compare the two).
pub fn srgb_byte_formula(mapped: f32) -> u8 {
    let srgb = if mapped <= 0.003_130_8 {
        12.92 * mapped
    } else {
        1.055 * mapped.powf(1.0 / 2.4) - 0.055
    };
    (srgb * 255.0 + 0.5).clamp(0.0, 255.0) as u8
}

/// Entry `k - 1` is the smallest `f32` in `[0, 1]` whose [`srgb_byte_formula`] is at least
/// `k` (the formula does not decrease), so a value's byte is the count of entries `<=` it.
fn byte_thresholds() -> &'static [f32; 255] {
    static TABLE: std::sync::OnceLock<[f32; 255]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|i| {
            let k = i as u8 + 1;
            // Non-negative f32s order as their bits: bisect on the bits of [0, 1].
            let (mut lo, mut hi) = (0u32, 1f32.to_bits());
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if srgb_byte_formula(f32::from_bits(mid)) >= k {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            f32::from_bits(lo)
        })
    })
}
