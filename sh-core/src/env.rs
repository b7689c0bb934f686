//! Environment lighting images: lat-long (equirectangular) and cube maps, their projection
//! onto SH with exact per-texel solid angles, reconstruction back to a lat-long image, and
//! reading/writing Radiance `.hdr`, OpenEXR `.exr` and `.pfm` files.
//!
//! **Lat-long convention** (z up, matching the basis): pixel column `i`, row `j` (row 0 at
//! the top) of a `W x H` image is the direction with `theta = pi (j + 0.5) / H` from `+z` and
//! `phi = 2 pi (i + 0.5) / W` from `+x` towards `+y`.
//!
//! **Cube map convention**: faces in the order +X, -X, +Y, -Y, +Z, -Z with the orientation
//! of OpenGL/Vulkan cube maps (`s, t` in `[-1, 1]`, texel row 0 at `t = -1`):
//! +X `(1, -t, -s)`, -X `(-1, -t, s)`, +Y `(s, 1, t)`, -Y `(s, -1, -t)`, +Z `(s, -t, 1)`,
//! -Z `(-s, -t, -1)`.

use std::f64::consts::PI;
use std::path::Path;

use crate::basis::eval;
use crate::index::num_coeffs;
use crate::ShError;

/// An RGB float image in the lat-long convention.
#[derive(Clone, Debug, PartialEq)]
pub struct LatLongImage {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major, row 0 at the top (`theta = 0`).
    pub pixels: Vec<[f32; 3]>,
}

fn image_error(path: &Path, reason: impl ToString) -> ShError {
    ShError::Image {
        path: path.display().to_string(),
        reason: reason.to_string(),
    }
}

impl LatLongImage {
    /// Samples `f(direction)` at every pixel center.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut([f64; 3]) -> [f32; 3]) -> Self {
        let mut pixels = Vec::with_capacity(width * height);
        for j in 0..height {
            for i in 0..width {
                pixels.push(f(latlong_direction(i, j, width, height)));
            }
        }
        Self {
            width,
            height,
            pixels,
        }
    }

    /// Reads a `.hdr`, `.exr` or `.pfm` file (chosen by extension, case-insensitive).
    pub fn load(path: &Path) -> Result<Self, ShError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let image = match ext.as_deref() {
            Some("pfm") => {
                let bytes = std::fs::read(path).map_err(|e| image_error(path, e))?;
                read_pfm(&bytes).map_err(|reason| image_error(path, reason))?
            }
            Some("hdr") | Some("exr") => {
                let decoded = image::open(path)
                    .map_err(|e| image_error(path, e))?
                    .to_rgb32f();
                let (width, height) = (decoded.width() as usize, decoded.height() as usize);
                let pixels = decoded.pixels().map(|p| p.0).collect();
                Self {
                    width,
                    height,
                    pixels,
                }
            }
            _ => {
                return Err(image_error(
                    path,
                    "unsupported extension (expected .hdr, .exr or .pfm)",
                ))
            }
        };
        if image.width == 0 || image.height == 0 {
            return Err(image_error(path, "image is empty"));
        }
        if let Some(bad) = image
            .pixels
            .iter()
            .position(|p| p.iter().any(|c| !c.is_finite()))
        {
            return Err(image_error(
                path,
                format!(
                    "pixel ({}, {}) is not finite",
                    bad % image.width,
                    bad / image.width
                ),
            ));
        }
        Ok(image)
    }

    /// Writes a `.hdr`, `.exr` or `.pfm` file (by extension).
    pub fn save(&self, path: &Path) -> Result<(), ShError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("pfm") => std::fs::write(path, write_pfm(self)).map_err(|e| image_error(path, e)),
            Some("hdr") | Some("exr") => {
                let raw: Vec<f32> = self.pixels.iter().flatten().copied().collect();
                let buffer =
                    image::Rgb32FImage::from_raw(self.width as u32, self.height as u32, raw)
                        .ok_or_else(|| image_error(path, "pixel count does not match size"))?;
                image::DynamicImage::ImageRgb32F(buffer)
                    .save(path)
                    .map_err(|e| image_error(path, e))
            }
            _ => Err(image_error(
                path,
                "unsupported extension (expected .hdr, .exr or .pfm)",
            )),
        }
    }

    /// The radiance toward unit `direction`, bilinear between pixel centers (wrapping in
    /// `phi`, clamped at the poles): what a camera sees of the environment.
    pub fn sample(&self, direction: [f64; 3]) -> [f32; 3] {
        let [x, y, z] = direction;
        let theta = z.clamp(-1.0, 1.0).acos();
        let phi = y.atan2(x).rem_euclid(2.0 * PI);
        let u = phi / (2.0 * PI) * self.width as f64 - 0.5;
        let v = (theta / PI * self.height as f64 - 0.5).clamp(0.0, (self.height - 1) as f64);
        let (u0, v0) = (u.floor(), v.floor());
        let (fu, fv) = ((u - u0) as f32, (v - v0) as f32);
        let column = |i: f64| (i as i64).rem_euclid(self.width as i64) as usize;
        let row = |j: f64| (j as usize).min(self.height - 1);
        let at = |i: f64, j: f64| self.pixels[row(j) * self.width + column(i)];
        let (a, b) = (at(u0, v0), at(u0 + 1.0, v0));
        let (c, d) = (at(u0, v0 + 1.0), at(u0 + 1.0, v0 + 1.0));
        [0, 1, 2].map(|k| {
            let top = a[k] + (b[k] - a[k]) * fu;
            let bottom = c[k] + (d[k] - c[k]) * fu;
            top + (bottom - top) * fv
        })
    }

    /// The exact solid angle of a pixel in row `j`: `dphi (cos theta_top - cos theta_bottom)`.
    pub fn texel_solid_angle(&self, j: usize) -> f64 {
        let top = PI * j as f64 / self.height as f64;
        let bottom = PI * (j + 1) as f64 / self.height as f64;
        2.0 * PI / self.width as f64 * (top.cos() - bottom.cos())
    }

    /// SH coefficients of each channel, weighting each pixel by its exact solid angle
    /// ([`LatLongImage::texel_solid_angle`]).
    pub fn project(&self, order: usize) -> Vec<[f64; 3]> {
        let n = num_coeffs(order);
        let mut coeffs = vec![[0.0; 3]; n];
        let mut basis = vec![0.0; n];
        for j in 0..self.height {
            let weight = self.texel_solid_angle(j);
            for i in 0..self.width {
                let p = self.pixels[j * self.width + i];
                eval(
                    order,
                    latlong_direction(i, j, self.width, self.height),
                    &mut basis,
                );
                for (c, y) in coeffs.iter_mut().zip(&basis) {
                    for ch in 0..3 {
                        c[ch] += weight * y * p[ch] as f64;
                    }
                }
            }
        }
        coeffs
    }

    /// Evaluates RGB SH coefficients at every pixel center.
    pub fn reconstruct(order: usize, coeffs: &[[f64; 3]], width: usize, height: usize) -> Self {
        let mut basis = vec![0.0; num_coeffs(order)];
        Self::from_fn(width, height, |d| {
            eval(order, d, &mut basis);
            let mut rgb = [0.0f64; 3];
            for (c, y) in coeffs.iter().zip(&basis) {
                for ch in 0..3 {
                    rgb[ch] += c[ch] * y;
                }
            }
            rgb.map(|v| v as f32)
        })
    }
}

/// A sun separated from an environment image ([`LatLongImage::separate_sun`]): a directional
/// light of the power the image's brightest region held, toward that region's centroid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sun {
    /// Unit direction toward the sun (z up).
    pub direction: [f64; 3],
    /// Per channel, the separated radiance integrated over its solid angle: the irradiance
    /// the sun gives a surface facing it.
    pub irradiance: [f64; 3],
    /// The solid angle of the texels it was taken from (steradians).
    pub solid_angle: f64,
    /// The radiance-weighted mean angle of its texels from `direction` (radians): how far
    /// the delta light is from the image's sun.
    pub spread: f64,
}

impl Sun {
    /// The angular radius (radians) of the uniform disc whose mean angle from its center is
    /// the sun's `spread` (`2/3` of the radius), the disc the sun's visibility is traced for;
    /// at most [`Sun::MAX_DISC_RADIUS`].
    pub fn disc_radius(&self) -> f64 {
        (1.5 * self.spread).min(Self::MAX_DISC_RADIUS)
    }

    /// The widest disc a sun's visibility is traced for, 30 degrees: a wider bright region
    /// (a low `sun_threshold` on a hazy sky) is no directional light, and the runtime's disc
    /// coverage holds to 0.035 of the exact fraction up to here (0.12 at 40 degrees; a
    /// Monte Carlo comparison outside the project).
    pub const MAX_DISC_RADIUS: f64 = std::f64::consts::FRAC_PI_6;

    /// The irradiance it gives an unshadowed surface of unit `normal`: `E max(0, n . s)` per
    /// channel.
    pub fn irradiance_on(&self, normal: [f64; 3]) -> [f64; 3] {
        let s = self.direction;
        let cosine = (normal[0] * s[0] + normal[1] * s[1] + normal[2] * s[2]).max(0.0);
        self.irradiance.map(|e| e * cosine)
    }
}

/// Rec. 709 luminance.
fn luminance(p: [f32; 3]) -> f64 {
    0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64
}

impl LatLongImage {
    /// Splits the image into a [`Sun`] and the rest. The sun is the connected region of
    /// texels around the brightest one whose luminance exceeds `threshold` times the image's
    /// mean luminance (over the sphere, by solid angle); each of its texels keeps radiance
    /// up to the threshold's luminance (in its own colour) and gives the excess to the sun,
    /// so the image plus the sun holds the image's light exactly and the rest has no edge.
    /// `None` when no texel exceeds the threshold (nothing to separate).
    pub fn separate_sun(&self, threshold: f64) -> Option<(Sun, LatLongImage)> {
        let (w, h) = (self.width, self.height);
        let mut total = 0.0;
        for j in 0..h {
            let weight = self.texel_solid_angle(j);
            total += weight
                * self.pixels[j * w..][..w]
                    .iter()
                    .map(|p| luminance(*p))
                    .sum::<f64>();
        }
        let limit = threshold * total / (4.0 * PI);
        let brightest = (0..w * h)
            .max_by(|&a, &b| luminance(self.pixels[a]).total_cmp(&luminance(self.pixels[b])))?;
        let peak = luminance(self.pixels[brightest]);
        if peak.is_nan() || limit.is_nan() || peak <= limit {
            return None;
        }
        // The region: a flood fill over texels above the limit, wrapping in phi and across
        // the poles (a polar row's neighbour over the pole is half a turn away).
        let mut inside = vec![false; w * h];
        let mut stack = vec![brightest];
        inside[brightest] = true;
        while let Some(k) = stack.pop() {
            let (i, j) = (k % w, k / w);
            let mut neighbours = vec![j * w + (i + 1) % w, j * w + (i + w - 1) % w];
            if j > 0 {
                neighbours.push((j - 1) * w + i);
            } else {
                neighbours.push((i + w / 2) % w);
            }
            if j + 1 < h {
                neighbours.push((j + 1) * w + i);
            } else {
                neighbours.push(j * w + (i + w / 2) % w);
            }
            for m in neighbours {
                if !inside[m] && luminance(self.pixels[m]) > limit {
                    inside[m] = true;
                    stack.push(m);
                }
            }
        }
        let mut rest = self.clone();
        let (mut irradiance, mut centroid, mut solid_angle) = ([0.0; 3], [0.0; 3], 0.0);
        let mut taken = Vec::new();
        for k in (0..w * h).filter(|&k| inside[k]) {
            let (i, j) = (k % w, k / w);
            let weight = self.texel_solid_angle(j);
            let p = self.pixels[k];
            let keep = limit / luminance(p);
            let excess = 1.0 - keep;
            let d = latlong_direction(i, j, w, h);
            for c in 0..3 {
                irradiance[c] += weight * excess * p[c] as f64;
                centroid[c] += weight * excess * luminance(p) * d[c];
            }
            solid_angle += weight;
            rest.pixels[k] = p.map(|v| (v as f64 * keep) as f32);
            taken.push((weight * excess * luminance(p), d));
        }
        let length = (centroid[0].powi(2) + centroid[1].powi(2) + centroid[2].powi(2)).sqrt();
        let direction = centroid.map(|c| c / length);
        let (mut spread, mut weights) = (0.0, 0.0);
        for (weight, d) in taken {
            let cosine = d[0] * direction[0] + d[1] * direction[1] + d[2] * direction[2];
            spread += weight * cosine.clamp(-1.0, 1.0).acos();
            weights += weight;
        }
        Some((
            Sun {
                direction,
                irradiance,
                solid_angle,
                spread: spread / weights,
            },
            rest,
        ))
    }
}

/// Direction of the center of lat-long pixel `(i, j)`.
pub fn latlong_direction(i: usize, j: usize, width: usize, height: usize) -> [f64; 3] {
    let theta = PI * (j as f64 + 0.5) / height as f64;
    let phi = 2.0 * PI * (i as f64 + 0.5) / width as f64;
    [
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    ]
}

fn read_pfm(bytes: &[u8]) -> Result<LatLongImage, String> {
    // Header: "PF" (RGB) or "Pf" (grey), width height, scale (negative: little-endian),
    // each token separated by whitespace, then a single whitespace byte before the data.
    let mut tokens = Vec::new();
    let mut pos = 0;
    while tokens.len() < 4 {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if start == pos {
            return Err("truncated PFM header".into());
        }
        tokens
            .push(std::str::from_utf8(&bytes[start..pos]).map_err(|_| "PFM header is not ASCII")?);
    }
    pos += 1;
    let channels = match tokens[0] {
        "PF" => 3,
        "Pf" => 1,
        other => return Err(format!("not a PFM file (magic '{other}')")),
    };
    let width: usize = tokens[1]
        .parse()
        .map_err(|_| format!("bad PFM width '{}'", tokens[1]))?;
    let height: usize = tokens[2]
        .parse()
        .map_err(|_| format!("bad PFM height '{}'", tokens[2]))?;
    let scale: f32 = tokens[3]
        .parse()
        .map_err(|_| format!("bad PFM scale '{}'", tokens[3]))?;
    let count = width
        .checked_mul(height)
        .and_then(|p| p.checked_mul(channels))
        .ok_or("PFM size overflows")?;
    let data = bytes.get(pos..).unwrap_or(&[]);
    if data.len() < count * 4 {
        return Err(format!(
            "PFM data truncated: {} bytes, {} needed",
            data.len(),
            count * 4
        ));
    }
    let little = scale < 0.0;
    let value = |k: usize| {
        let b = [
            data[4 * k],
            data[4 * k + 1],
            data[4 * k + 2],
            data[4 * k + 3],
        ];
        if little {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        }
    };
    let mut pixels = vec![[0.0; 3]; width * height];
    // PFM rows run bottom to top.
    for row in 0..height {
        for i in 0..width {
            let k = (row * width + i) * channels;
            let px = if channels == 3 {
                [value(k), value(k + 1), value(k + 2)]
            } else {
                [value(k); 3]
            };
            pixels[(height - 1 - row) * width + i] = px;
        }
    }
    Ok(LatLongImage {
        width,
        height,
        pixels,
    })
}

fn write_pfm(image: &LatLongImage) -> Vec<u8> {
    let mut out = format!("PF\n{} {}\n-1.0\n", image.width, image.height).into_bytes();
    for row in (0..image.height).rev() {
        for p in &image.pixels[row * image.width..(row + 1) * image.width] {
            for c in p {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    out
}

/// A cube map of six square RGB faces (see the module docs for the convention).
#[derive(Clone, Debug, PartialEq)]
pub struct CubeMap {
    /// Texels along a face's side.
    pub size: usize,
    /// Faces +X, -X, +Y, -Y, +Z, -Z, each row-major `size x size`.
    pub faces: [Vec<[f32; 3]>; 6],
}

/// Direction (not normalised) of face coordinates `s, t` in `[-1, 1]`.
pub fn cube_direction(face: usize, s: f64, t: f64) -> [f64; 3] {
    match face {
        0 => [1.0, -t, -s],
        1 => [-1.0, -t, s],
        2 => [s, 1.0, t],
        3 => [s, -1.0, -t],
        4 => [s, -t, 1.0],
        _ => [-s, -t, -1.0],
    }
}

/// Exact solid angle of the face region `[s0, s1] x [t0, t1]` (at unit distance).
pub fn cube_texel_solid_angle(s0: f64, s1: f64, t0: f64, t1: f64) -> f64 {
    let area = |x: f64, y: f64| (x * y).atan2((x * x + y * y + 1.0).sqrt());
    area(s0, t0) - area(s0, t1) - area(s1, t0) + area(s1, t1)
}

fn normalize(d: [f64; 3]) -> [f64; 3] {
    let inv = 1.0 / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    d.map(|c| c * inv)
}

impl CubeMap {
    /// Samples `f(direction)` at every texel center.
    pub fn from_fn(size: usize, mut f: impl FnMut([f64; 3]) -> [f32; 3]) -> Self {
        let faces = std::array::from_fn(|face| {
            let mut texels = Vec::with_capacity(size * size);
            for j in 0..size {
                for i in 0..size {
                    let (s, t) = texel_center(i, j, size);
                    texels.push(f(normalize(cube_direction(face, s, t))));
                }
            }
            texels
        });
        Self { size, faces }
    }

    /// SH coefficients of each channel with exact texel solid angles.
    pub fn project(&self, order: usize) -> Vec<[f64; 3]> {
        let n = num_coeffs(order);
        let mut coeffs = vec![[0.0; 3]; n];
        let mut basis = vec![0.0; n];
        let step = 2.0 / self.size as f64;
        for (face, texels) in self.faces.iter().enumerate() {
            for j in 0..self.size {
                for i in 0..self.size {
                    let (s, t) = texel_center(i, j, self.size);
                    let weight = cube_texel_solid_angle(
                        s - step / 2.0,
                        s + step / 2.0,
                        t - step / 2.0,
                        t + step / 2.0,
                    );
                    eval(order, normalize(cube_direction(face, s, t)), &mut basis);
                    let p = texels[j * self.size + i];
                    for (c, y) in coeffs.iter_mut().zip(&basis) {
                        for ch in 0..3 {
                            c[ch] += weight * y * p[ch] as f64;
                        }
                    }
                }
            }
        }
        coeffs
    }
}

fn texel_center(i: usize, j: usize, size: usize) -> (f64, f64) {
    let step = 2.0 / size as f64;
    (
        -1.0 + (i as f64 + 0.5) * step,
        -1.0 + (j as f64 + 0.5) * step,
    )
}
