//! Bytes behind a document: buffers (the GLB binary chunk, base64 data URIs, files beside
//! the asset), images, and the accessor checks that make the `gltf` crate's readers safe.
//!
//! The readers of the `gltf` crate slice buffers with offsets and strides taken from the
//! file and assert element sizes, so a damaged file can make them panic or read garbage.
//! Every accessor is checked here against its buffer view and buffer before a reader
//! touches it: type, component type, count, stride and range.

use std::path::Path;

use base64::Engine as _;
use gltf::accessor::{DataType, Dimensions};

use crate::GltfError;

/// The loaded bytes of every buffer, by index.
pub(crate) struct Buffers(pub(crate) Vec<Vec<u8>>);

/// Reads `uri` (a base64 data URI or a path relative to `folder`) for `element`.
pub(crate) fn read_uri(
    file: &str,
    element: &str,
    uri: &str,
    folder: Option<&Path>,
) -> Result<Vec<u8>, GltfError> {
    let fail = |reason: String| GltfError::new(file, element, reason);
    if let Some(rest) = uri.strip_prefix("data:") {
        let (header, payload) = rest
            .split_once(',')
            .ok_or_else(|| fail("a data URI without ','".into()))?;
        if !header.ends_with(";base64") {
            return Err(fail(format!("data URI '{header}' is not base64")));
        }
        return base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| fail(format!("bad base64: {e}")));
    }
    if uri.contains("://") {
        return Err(fail(format!(
            "'{uri}': only data URIs and relative files are read"
        )));
    }
    let Some(folder) = folder else {
        return Err(fail(format!(
            "'{uri}' is an external file, and the asset has no folder"
        )));
    };
    let decoded = percent_decode(uri);
    let path = folder.join(&decoded);
    std::fs::read(&path).map_err(|e| fail(format!("{}: {e}", path.display())))
}

/// `%XX` escapes of a URI path undone (glTF URIs are percent-encoded).
fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut k = 0;
    while k < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[k] == b'%' && k + 2 < bytes.len() {
            if let (Some(h), Some(l)) = (hex(bytes[k + 1]), hex(bytes[k + 2])) {
                out.push((h * 16 + l) as u8);
                k += 3;
                continue;
            }
        }
        out.push(bytes[k]);
        k += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

impl Buffers {
    /// Loads every buffer and checks it holds at least its declared `byteLength`.
    pub(crate) fn load(
        file: &str,
        document: &gltf::Document,
        mut blob: Option<Vec<u8>>,
        folder: Option<&Path>,
    ) -> Result<Self, GltfError> {
        let mut data = Vec::new();
        for buffer in document.buffers() {
            let element = format!("buffers[{}]", buffer.index());
            let bytes = match buffer.source() {
                gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                    GltfError::new(
                        file,
                        &element,
                        "refers to a GLB binary chunk there is not".into(),
                    )
                })?,
                gltf::buffer::Source::Uri(uri) => read_uri(file, &element, uri, folder)?,
            };
            if bytes.len() < buffer.length() {
                return Err(GltfError::new(
                    file,
                    &element,
                    format!("{} bytes, byteLength says {}", bytes.len(), buffer.length()),
                ));
            }
            data.push(bytes);
        }
        Ok(Self(data))
    }

    /// The data of a buffer, for the `gltf` readers (only ever called on checked accessors).
    pub(crate) fn get(&self, buffer: gltf::Buffer<'_>) -> Option<&[u8]> {
        self.0.get(buffer.index()).map(Vec::as_slice)
    }

    /// The bytes of a buffer view, checked against its buffer.
    pub(crate) fn view(
        &self,
        file: &str,
        view: &gltf::buffer::View<'_>,
    ) -> Result<&[u8], GltfError> {
        let data = &self.0[view.buffer().index()];
        let (start, length) = (view.offset(), view.length());
        start
            .checked_add(length)
            .and_then(|end| data.get(start..end))
            .ok_or_else(|| {
                GltfError::new(
                    file,
                    &format!("bufferViews[{}]", view.index()),
                    format!(
                        "bytes {start}..{} lie beyond buffers[{}] ({} bytes)",
                        start.saturating_add(length),
                        view.buffer().index(),
                        data.len()
                    ),
                )
            })
    }

    /// Checks that `accessor` has one of the `types` (dimensions, component types), is
    /// dense, and lies within its buffer view and buffer, so the `gltf` reader cannot panic.
    /// `use_` names the use in errors; with `fractions` (colours, weights, texture
    /// coordinates, rotations) integer components must be `normalized`.
    pub(crate) fn check(
        &self,
        file: &str,
        accessor: &gltf::Accessor<'_>,
        use_: &str,
        fractions: bool,
        types: &[(Dimensions, DataType)],
    ) -> Result<(), GltfError> {
        let element = format!("accessors[{}]", accessor.index());
        let fail = |reason: String| GltfError::new(file, &element, format!("{use_}: {reason}"));
        let found = (accessor.dimensions(), accessor.data_type());
        if !types.contains(&found) {
            return Err(fail(format!(
                "{:?} of {:?}, expected one of {types:?}",
                found.0, found.1
            )));
        }
        if fractions && found.1 != DataType::F32 && !accessor.normalized() {
            return Err(fail("integer components must be normalized here".into()));
        }
        if accessor.sparse().is_some() {
            return Err(fail("sparse accessors are not supported".into()));
        }
        if accessor.count() == 0 {
            return Err(fail("count is 0".into()));
        }
        let Some(view) = accessor.view() else {
            return Err(fail(
                "no bufferView (an all-zero accessor) is not supported".into(),
            ));
        };
        let bytes = self.view(file, &view)?;
        let element_size = accessor.size();
        let stride = view.stride().unwrap_or(element_size);
        if stride < element_size {
            return Err(fail(format!(
                "bufferViews[{}] byteStride {stride} is below the element size {element_size}",
                view.index()
            )));
        }
        let end = (accessor.count() - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(accessor.offset()))
            .and_then(|x| x.checked_add(element_size));
        match end {
            Some(end) if end <= bytes.len() => Ok(()),
            _ => Err(fail(format!(
                "{} elements of {element_size} bytes (stride {stride}) from byte {} run past \
                 bufferViews[{}] ({} bytes)",
                accessor.count(),
                accessor.offset(),
                view.index(),
                bytes.len()
            ))),
        }
    }
}

/// A decoded base-colour image: linear RGB texels (sRGB decoded), row 0 at the top.
pub(crate) struct Texture {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) texels: Vec<[f32; 3]>,
    pub(crate) wrap: [gltf::texture::WrappingMode; 2],
}

/// The sRGB transfer function undone.
pub(crate) fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

impl Texture {
    /// Decodes `texture`'s image (PNG or JPEG, from a buffer view or a URI).
    pub(crate) fn load(
        file: &str,
        texture: &gltf::Texture<'_>,
        buffers: &Buffers,
        folder: Option<&Path>,
    ) -> Result<Self, GltfError> {
        let image = texture.source();
        let element = format!("images[{}]", image.index());
        let bytes = match image.source() {
            gltf::image::Source::View { view, .. } => buffers.view(file, &view)?.to_vec(),
            gltf::image::Source::Uri { uri, .. } => read_uri(file, &element, uri, folder)?,
        };
        let decoded = image::load_from_memory(&bytes)
            .map_err(|e| GltfError::new(file, &element, format!("cannot decode: {e}")))?
            .to_rgb32f();
        let (width, height) = (decoded.width() as usize, decoded.height() as usize);
        // `to_rgb32f` maps 8-bit values to [0, 1] without decoding sRGB.
        let texels = decoded.pixels().map(|p| p.0.map(srgb_to_linear)).collect();
        let sampler = texture.sampler();
        Ok(Self {
            width,
            height,
            texels,
            wrap: [sampler.wrap_s(), sampler.wrap_t()],
        })
    }

    /// Bilinear sample at texture coordinates `uv` (glTF: `v` down from the top row).
    pub(crate) fn sample(&self, uv: [f32; 2]) -> [f32; 3] {
        use gltf::texture::WrappingMode;
        let wrap = |x: i64, n: usize, mode: WrappingMode| -> usize {
            let n = n as i64;
            (match mode {
                WrappingMode::ClampToEdge => x.clamp(0, n - 1),
                WrappingMode::Repeat => x.rem_euclid(n),
                WrappingMode::MirroredRepeat => {
                    let m = x.rem_euclid(2 * n);
                    if m < n {
                        m
                    } else {
                        2 * n - 1 - m
                    }
                }
            }) as usize
        };
        let x = uv[0] as f64 * self.width as f64 - 0.5;
        let y = uv[1] as f64 * self.height as f64 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let texel = |dx: i64, dy: i64| {
            let i = wrap(x0 as i64 + dx, self.width, self.wrap[0]);
            let j = wrap(y0 as i64 + dy, self.height, self.wrap[1]);
            self.texels[j * self.width + i]
        };
        let (a, b, c, d) = (texel(0, 0), texel(1, 0), texel(0, 1), texel(1, 1));
        [0, 1, 2].map(|k| {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bottom = c[k] + (d[k] - c[k]) * fx;
            top + (bottom - top) * fy
        })
    }
}
