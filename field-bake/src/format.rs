//! The file format of baked data: a versioned header and little-endian arrays.
//!
//! ```text
//! offset size  field
//! 0      8     magic "PRTBAKE\0"
//! 8      4     format version (u32, currently 1)
//! 12     4     kind (u32: 1 transfer, 2 object occlusion field, 3 source radiance field)
//! 16     4     SH order (u32, 1..=8)
//! 20     16    dimensions (4 x u32, meaning by kind; transfer: vertices, 0, 0, 0)
//! 36     8     source mesh hash (u64, FNV-1a 64 of the mesh file)
//! 44     4     section count (u32)
//! 48     8     payload length in bytes (u64)
//! 56     4     CRC-32 of everything else: header bytes 0..56 and 60..64, then the payload
//! 60     4     reserved, zero
//! 64     ..    payload: sections, each: name length (u32), name (UTF-8), element count (u64),
//!              element type (u32: 1 f32, 2 f64, 3 f16), then the elements
//! ```
//!
//! Reading validates every field and returns a [`FormatError`] naming what is wrong; writing
//! goes to a temporary file beside the target, which is then renamed into place.

use std::path::Path;

use thiserror::Error;

/// The first eight bytes of every baked file.
pub const MAGIC: &[u8; 8] = b"PRTBAKE\0";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
const HEADER_LEN: usize = 64;

/// What a file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Per-vertex PRT transfer vectors.
    Transfer = 1,
    /// An object occlusion field on shells.
    OcclusionField = 2,
    /// A source radiance field on shells.
    RadianceField = 3,
}

impl Kind {
    fn from_u32(v: u32) -> Option<Kind> {
        match v {
            1 => Some(Kind::Transfer),
            2 => Some(Kind::OcclusionField),
            3 => Some(Kind::RadianceField),
            _ => None,
        }
    }
}

/// One named array.
#[derive(Clone, Debug, PartialEq)]
pub enum Array {
    /// 32-bit floats.
    F32(Vec<f32>),
    /// 64-bit floats.
    F64(Vec<f64>),
    /// IEEE binary16 bit patterns (optional compact storage of fields).
    F16(Vec<u16>),
}

impl Array {
    /// f32 values stored as f16 (round to nearest).
    pub fn f16_from(values: &[f32]) -> Array {
        Array::F16(
            values
                .iter()
                .map(|&v| half::f16::from_f32(v).to_bits())
                .collect(),
        )
    }

    /// The values as f32, whatever the stored type.
    pub fn to_f32(&self) -> Vec<f32> {
        match self {
            Array::F32(v) => v.clone(),
            Array::F64(v) => v.iter().map(|&x| x as f32).collect(),
            Array::F16(v) => v
                .iter()
                .map(|&b| half::f16::from_bits(b).to_f32())
                .collect(),
        }
    }

    /// Values held.
    pub fn len(&self) -> usize {
        match self {
            Array::F32(v) => v.len(),
            Array::F64(v) => v.len(),
            Array::F16(v) => v.len(),
        }
    }

    /// Whether it holds no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values as f64, whatever the stored type.
    pub fn to_f64(&self) -> Vec<f64> {
        match self {
            Array::F32(v) => v.iter().map(|&x| x as f64).collect(),
            Array::F64(v) => v.clone(),
            Array::F16(v) => v
                .iter()
                .map(|&b| half::f16::from_bits(b).to_f64())
                .collect(),
        }
    }
}

/// A whole baked file in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct BakeFile {
    /// What the file holds.
    pub kind: Kind,
    /// SH order.
    pub order: u32,
    /// Dimensions of the bake (by kind: vertices, shells, face, rays).
    pub dims: [u32; 4],
    /// FNV-1a hash of the source mesh it was baked from.
    pub source_hash: u64,
    /// Named arrays.
    pub sections: Vec<(String, Array)>,
}

/// Why a file cannot be read.
#[derive(Debug, Error, PartialEq)]
pub enum FormatError {
    /// The file ends early.
    #[error("truncated: {0}")]
    Truncated(String),
    /// Not a baked file.
    #[error("not a baked file (bad magic)")]
    BadMagic,
    /// A format version this build cannot read.
    #[error("format version {found}, this build reads {expected}")]
    WrongVersion {
        /// The file's version.
        found: u32,
        /// The version this build reads.
        expected: u32,
    },
    /// A kind code this build does not know.
    #[error("unknown kind {0}")]
    UnknownKind(u32),
    /// Another kind of bake than asked for.
    #[error("holds {found:?}, expected {expected:?}")]
    WrongKind {
        /// The file's kind.
        found: Kind,
        /// The kind asked for.
        expected: Kind,
    },
    /// Another order than asked for.
    #[error("SH order {found}, expected {expected}")]
    WrongOrder {
        /// The file's order.
        found: u32,
        /// The order asked for.
        expected: u32,
    },
    /// The content does not match its checksum.
    #[error("checksum {found:08x} does not match the header's {expected:08x} (corrupt)")]
    Checksum {
        /// CRC-32 of the bytes read.
        found: u32,
        /// CRC-32 the header states.
        expected: u32,
    },
    /// Sections or dimensions that contradict each other.
    #[error("malformed: {0}")]
    Malformed(String),
    /// Reading or writing failed.
    #[error("{0}")]
    Io(String),
}

/// Writes `bytes` to `PATH.tmp` beside `path`, then renames it into place, so a reader never
/// sees a half-written file. The error names the file.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), String> {
    // One temporary name per process, so concurrent writers of one cache file never share it.
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp.{}", std::process::id()));
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// The folder of prt's caches (baked fields, fitted sphere sets): `$PRT_CACHE_DIR` (`off`:
/// none), else `$XDG_CACHE_HOME/prt`, else `$HOME/.cache/prt`.
pub fn cache_dir() -> Option<std::path::PathBuf> {
    use std::path::PathBuf;
    let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
    match var("PRT_CACHE_DIR") {
        Some(v) if v == "off" => None,
        Some(v) => Some(PathBuf::from(v)),
        None => var("XDG_CACHE_HOME")
            .map(|x| PathBuf::from(x).join("prt"))
            .or_else(|| var("HOME").map(|h| PathBuf::from(h).join(".cache").join("prt"))),
    }
}

/// FNV-1a, 64 bits: the stable fingerprint of a bake's source (a mesh file, or the mesh and
/// parameters of a cached field).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// CRC-32 over a whole file except its checksum field (bytes 56..60), so header damage is
/// caught as well as payload damage.
fn checksum(bytes: &[u8]) -> u32 {
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(&bytes[..56]);
    hasher.update(&bytes[60..]);
    hasher.finalize()
}

impl BakeFile {
    /// The section called `name`.
    pub fn section(&self, name: &str) -> Option<&Array> {
        self.sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, a)| a)
    }

    /// The file's bytes: header, sections, CRC-32 over both.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut payload = Vec::new();
        for (name, array) in &self.sections {
            payload.extend_from_slice(&(name.len() as u32).to_le_bytes());
            payload.extend_from_slice(name.as_bytes());
            payload.extend_from_slice(&(array.len() as u64).to_le_bytes());
            match array {
                Array::F32(v) => {
                    payload.extend_from_slice(&1u32.to_le_bytes());
                    v.iter()
                        .for_each(|x| payload.extend_from_slice(&x.to_le_bytes()));
                }
                Array::F64(v) => {
                    payload.extend_from_slice(&2u32.to_le_bytes());
                    v.iter()
                        .for_each(|x| payload.extend_from_slice(&x.to_le_bytes()));
                }
                Array::F16(v) => {
                    payload.extend_from_slice(&3u32.to_le_bytes());
                    v.iter()
                        .for_each(|x| payload.extend_from_slice(&x.to_le_bytes()));
                }
            }
        }
        let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
        out.extend_from_slice(MAGIC);
        for v in [FORMAT_VERSION, self.kind as u32, self.order] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        self.dims
            .iter()
            .for_each(|d| out.extend_from_slice(&d.to_le_bytes()));
        out.extend_from_slice(&self.source_hash.to_le_bytes());
        out.extend_from_slice(&(self.sections.len() as u32).to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        out.extend_from_slice(&payload);
        let crc = checksum(&out);
        out[56..60].copy_from_slice(&crc.to_le_bytes());
        out
    }

    /// Parses and validates `bytes`.
    pub fn from_bytes(bytes: &[u8]) -> Result<BakeFile, FormatError> {
        if bytes.len() < HEADER_LEN {
            return Err(FormatError::Truncated(format!(
                "{} bytes, the header alone is {HEADER_LEN}",
                bytes.len()
            )));
        }
        if &bytes[..8] != MAGIC {
            return Err(FormatError::BadMagic);
        }
        let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
        let u64_at = |o: usize| u64::from_le_bytes(bytes[o..o + 8].try_into().unwrap());
        let version = u32_at(8);
        if version != FORMAT_VERSION {
            return Err(FormatError::WrongVersion {
                found: version,
                expected: FORMAT_VERSION,
            });
        }
        let kind = Kind::from_u32(u32_at(12)).ok_or(FormatError::UnknownKind(u32_at(12)))?;
        let order = u32_at(16);
        if !(1..=sh_core::MAX_ORDER as u32).contains(&order) {
            return Err(FormatError::Malformed(format!(
                "SH order {order} outside 1..=8"
            )));
        }
        let dims = [u32_at(20), u32_at(24), u32_at(28), u32_at(32)];
        let source_hash = u64_at(36);
        let section_count = u32_at(44) as usize;
        let payload_len = u64_at(48);
        let checksum = u32_at(56);
        let available = (bytes.len() - HEADER_LEN) as u64;
        if payload_len > available {
            return Err(FormatError::Truncated(format!(
                "payload of {payload_len} bytes, {available} present"
            )));
        }
        if payload_len < available {
            return Err(FormatError::Malformed(format!(
                "{} bytes after the payload",
                available - payload_len
            )));
        }
        let payload = &bytes[HEADER_LEN..];
        let found = self::checksum(bytes);
        if found != checksum {
            return Err(FormatError::Checksum {
                found,
                expected: checksum,
            });
        }
        let mut sections = Vec::with_capacity(section_count.min(64));
        let mut at = 0usize;
        let take = |at: &mut usize, n: usize, what: &str| -> Result<&[u8], FormatError> {
            let end = at
                .checked_add(n)
                .filter(|&e| e <= payload.len())
                .ok_or_else(|| FormatError::Malformed(format!("{what} runs past the payload")))?;
            let slice = &payload[*at..end];
            *at = end;
            Ok(slice)
        };
        for s in 0..section_count {
            let name_len =
                u32::from_le_bytes(take(&mut at, 4, "section name length")?.try_into().unwrap())
                    as usize;
            let name = std::str::from_utf8(take(&mut at, name_len, "section name")?)
                .map_err(|_| FormatError::Malformed(format!("section {s} name is not UTF-8")))?
                .to_string();
            let count =
                u64::from_le_bytes(take(&mut at, 8, "element count")?.try_into().unwrap()) as usize;
            let element = u32::from_le_bytes(take(&mut at, 4, "element type")?.try_into().unwrap());
            let width = match element {
                1 => 4,
                2 => 8,
                3 => 2,
                other => {
                    return Err(FormatError::Malformed(format!(
                        "section '{name}': element type {other}"
                    )))
                }
            };
            let data = take(
                &mut at,
                count.saturating_mul(width),
                &format!("section '{name}'"),
            )?;
            let array = if width == 2 {
                Array::F16(
                    data.chunks_exact(2)
                        .map(|c| u16::from_le_bytes([c[0], c[1]]))
                        .collect(),
                )
            } else if width == 4 {
                Array::F32(
                    data.chunks_exact(4)
                        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                        .collect(),
                )
            } else {
                Array::F64(
                    data.chunks_exact(8)
                        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                        .collect(),
                )
            };
            sections.push((name, array));
        }
        if at != payload.len() {
            return Err(FormatError::Malformed(format!(
                "{} payload bytes after the last section",
                payload.len() - at
            )));
        }
        Ok(BakeFile {
            kind,
            order,
            dims,
            source_hash,
            sections,
        })
    }

    /// Reads `path`, checking its kind (and order, when given).
    pub fn read(path: &Path, kind: Kind, order: Option<u32>) -> Result<BakeFile, FormatError> {
        let bytes = std::fs::read(path).map_err(|e| FormatError::Io(e.to_string()))?;
        let file = BakeFile::from_bytes(&bytes)?;
        if file.kind != kind {
            return Err(FormatError::WrongKind {
                found: file.kind,
                expected: kind,
            });
        }
        if let Some(order) = order {
            if file.order != order {
                return Err(FormatError::WrongOrder {
                    found: file.order,
                    expected: order,
                });
            }
        }
        Ok(file)
    }

    /// Writes atomically: a temporary file beside `path`, then a rename.
    pub fn write(&self, path: &Path) -> Result<(), FormatError> {
        write_atomically(path, &self.to_bytes()).map_err(FormatError::Io)
    }
}
