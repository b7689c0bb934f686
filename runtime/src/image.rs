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

/// Linear radiance to 8-bit sRGB: `exposure` scale, Reinhard `x / (1 + x)`, sRGB transfer.
pub fn tone_map(frame: &Image, exposure: f32) -> Vec<u8> {
    let encode = |v: f32| {
        let x = v.max(0.0) * exposure;
        let mapped = x / (1.0 + x);
        let srgb = if mapped <= 0.003_130_8 {
            12.92 * mapped
        } else {
            1.055 * mapped.powf(1.0 / 2.4) - 0.055
        };
        (srgb * 255.0 + 0.5).clamp(0.0, 255.0) as u8
    };
    frame.color.iter().flat_map(|rgb| rgb.map(encode)).collect()
}
