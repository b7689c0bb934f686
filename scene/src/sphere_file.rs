//! Sphere-set files: what `prt fit` writes and scenes read (`spheres_file`), and the cache
//! of the fits scenes make at load. The schema is written once here.
//!
//! `{"format": "prt-spheres", "version": 1, "source": {"path", "fnv1a64"}, "method",
//!   "resolution", "seed", "spheres": [[cx, cy, cz, r], ...], "tree": ... | null,
//!   "bindings": [[[bone, weight], ...] per sphere] | null, "metrics": {...} | null,
//!   "warnings": [...]}`: lengths in the mesh's frame and units (a glTF's after the z-up
//! import); `source.fnv1a64` is the FNV-1a 64 of the mesh file's bytes (of the fit's
//! inputs, for cached fits), 16 hex digits.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sphere_fit::{Binding, Sphere};

/// The format name.
pub const FORMAT: &str = "prt-spheres";
/// The schema version.
pub const VERSION: u32 = 1;

/// Where the spheres came from.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Source {
    /// The mesh file as given.
    pub path: String,
    /// FNV-1a 64 of its bytes, 16 hex digits.
    pub fnv1a64: String,
}

/// A sphere-set file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// The mesh.
    pub source: Source,
    /// The fitting method.
    pub method: String,
    /// The fit's sample grid resolution.
    pub resolution: usize,
    /// The fit's seed.
    pub seed: u64,
    /// `[cx, cy, cz, r]` per sphere.
    pub spheres: Vec<[f64; 4]>,
    /// The sphere tree (`prt fit` writes it; scenes rebuild their own).
    #[serde(default)]
    pub tree: serde_json::Value,
    /// Per sphere, `(bone, weight)` pairs.
    pub bindings: Option<Vec<Vec<(u32, f64)>>>,
    /// Quality figures, when measured.
    #[serde(default)]
    pub metrics: Option<serde_json::Value>,
    /// The mesh's validation warnings.
    #[serde(default)]
    pub warnings: Vec<String>,
}

impl SphereFile {
    /// A file of `spheres` (and `bindings`) fitted to `source`.
    pub fn new(
        source: Source,
        method: &str,
        resolution: usize,
        seed: u64,
        spheres: &[Sphere],
        bindings: Option<&[Binding]>,
    ) -> Self {
        Self {
            format: FORMAT.into(),
            version: VERSION,
            source,
            method: method.into(),
            resolution,
            seed,
            spheres: spheres
                .iter()
                .map(|s| [s.center.x, s.center.y, s.center.z, s.radius])
                .collect(),
            tree: serde_json::Value::Null,
            bindings: bindings.map(|b| b.iter().map(|b| b.bones.clone()).collect()),
            metrics: None,
            warnings: Vec::new(),
        }
    }

    /// Reads and checks a file: format, version, finite spheres with positive radii, one
    /// binding list per sphere with finite non-negative weights. Errors name the file.
    pub fn read(path: &Path) -> Result<Self, String> {
        let fail = |reason: String| format!("{}: {reason}", path.display());
        let text = std::fs::read_to_string(path).map_err(|e| fail(e.to_string()))?;
        let file: SphereFile = serde_json::from_str(&text).map_err(|e| fail(e.to_string()))?;
        if file.format != FORMAT || file.version != VERSION {
            return Err(fail(format!(
                "format '{}' version {}, expected '{FORMAT}' version {VERSION}",
                file.format, file.version
            )));
        }
        if file.spheres.is_empty() {
            return Err(fail("spheres: none".into()));
        }
        if let Some(k) = file
            .spheres
            .iter()
            .position(|s| !s.iter().all(|v| v.is_finite()) || s[3] <= 0.0)
        {
            return Err(fail(format!(
                "spheres[{k}]: {:?} is not finite with a positive radius",
                file.spheres[k]
            )));
        }
        if let Some(bindings) = &file.bindings {
            if bindings.len() != file.spheres.len() {
                return Err(fail(format!(
                    "bindings: {} lists for {} spheres",
                    bindings.len(),
                    file.spheres.len()
                )));
            }
            if let Some(k) = bindings
                .iter()
                .position(|b| b.is_empty() || b.iter().any(|(_, w)| !w.is_finite() || *w < 0.0))
            {
                return Err(fail(format!(
                    "bindings[{k}]: empty, negative or not finite"
                )));
            }
        }
        Ok(file)
    }

    /// Writes the file atomically (a temporary file beside it, then a rename).
    pub fn write(&self, path: &Path) -> Result<(), String> {
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        field_bake::format::write_atomically(path, text.as_bytes())
    }

    /// The spheres.
    pub fn spheres(&self) -> Vec<Sphere> {
        self.spheres
            .iter()
            .map(|s| Sphere {
                center: glam::DVec3::new(s[0], s[1], s[2]),
                radius: s[3],
            })
            .collect()
    }

    /// The bindings, if the file has them.
    pub fn bindings(&self) -> Option<Vec<Binding>> {
        self.bindings.as_ref().map(|b| {
            b.iter()
                .map(|bones| Binding {
                    bones: bones.clone(),
                })
                .collect()
        })
    }
}

/// A fingerprint as `source.fnv1a64` writes it: 16 hex digits.
pub fn hex(fnv1a64: u64) -> String {
    format!("{fnv1a64:016x}")
}

/// The cache file of a scene's fit with fingerprint `key` (none without a cache folder).
pub fn cache_path(key: &str) -> Option<PathBuf> {
    field_bake::format::cache_dir().map(|d| d.join(format!("spheres-{key}.json")))
}
