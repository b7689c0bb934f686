//! Baked fields for the runtime, produced on first use and cached on disk.
//!
//! A cached field is a field-bake file named by a key: the FNV-1a hash of the mesh, the bake
//! parameters, the order, the kind and field-bake's `BAKE_REVISION`. It is used only if it reads back whole (field-bake's
//! CRC over header and payload), has the expected kind and order, carries the key as its
//! source hash, and has the expected shells and face size; otherwise it is baked again and
//! rewritten atomically. The folder is `$PRT_CACHE_DIR`, else `$XDG_CACHE_HOME/prt`, else
//! `$HOME/.cache/prt`; `PRT_CACHE_DIR=off` bakes every time.

use std::path::{Path, PathBuf};

use field_bake::format::{fnv1a64, BakeFile, Kind};
use field_bake::oof::{interpolation_error, OofParams, ShellField};
use sphere_fit::Mesh;

/// Where a field came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Provenance {
    /// Read from this cache file.
    Cached(PathBuf),
    /// Read from the object's `field_file`.
    File(PathBuf),
    /// Baked now; `Some(reason)` when a cached file was there and was rejected.
    Baked {
        /// Why a cached file was rejected, if there was one.
        rejected: Option<String>,
    },
}

/// The on-disk cache (or none).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldCache {
    /// The cache directory; `None`: every field is baked.
    pub dir: Option<PathBuf>,
}

impl FieldCache {
    /// The cache `$PRT_CACHE_DIR` names (`off`: none), else `$XDG_CACHE_HOME/prt` or `~/.cache/prt`.
    pub fn from_env() -> Self {
        Self {
            dir: field_bake::format::cache_dir(),
        }
    }

    /// The key of a field of `kind` for `mesh` at `order` with `params` (and, for radiance
    /// fields, the light's radiance).
    pub fn key(
        mesh: &Mesh,
        kind: Kind,
        order: usize,
        params: &OofParams,
        radiance: [f64; 3],
    ) -> u64 {
        let mut bytes: Vec<u8> = Vec::new();
        for p in &mesh.positions {
            for c in p.to_array() {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        for t in &mesh.triangles {
            for i in t {
                bytes.extend_from_slice(&i.to_le_bytes());
            }
        }
        for v in [params.shells, params.face, params.rays, order] {
            bytes.extend_from_slice(&(v as u64).to_le_bytes());
        }
        for v in [
            params.inner,
            params.outer,
            radiance[0],
            radiance[1],
            radiance[2],
        ] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        bytes.push(kind as u8);
        bytes.extend_from_slice(&field_bake::oof::BAKE_REVISION.to_le_bytes());
        fnv1a64(&bytes)
    }

    fn path(&self, kind: Kind, key: u64) -> Option<PathBuf> {
        let prefix = match kind {
            Kind::RadianceField => "srf",
            _ => "oof",
        };
        self.dir
            .as_ref()
            .map(|d| d.join(format!("{prefix}-{key:016x}.bake")))
    }

    /// The occlusion field (or, with `radiance`, the source radiance field) of `mesh`.
    pub fn field(
        &self,
        mesh: &Mesh,
        order: usize,
        params: OofParams,
        radiance: Option<[f64; 3]>,
    ) -> (ShellField, Provenance) {
        let kind = if radiance.is_some() {
            Kind::RadianceField
        } else {
            Kind::OcclusionField
        };
        let key = Self::key(mesh, kind, order, &params, radiance.unwrap_or([0.0; 3]));
        let path = self.path(kind, key);
        let mut rejected = None;
        if let Some(path) = path.as_deref().filter(|p| p.exists()) {
            match read_cached(path, kind, order, key, &params) {
                Ok(field) => return (field, Provenance::Cached(path.to_path_buf())),
                Err(reason) => rejected = Some(reason),
            }
        }
        let (field, _) = match radiance {
            None => ShellField::bake(mesh, order, params),
            Some(rgb) => ShellField::bake_radiance(mesh, order, params, rgb),
        };
        if let Some(path) = path {
            // The cache is an optimisation: a folder that cannot be written only costs a bake.
            let error = interpolation_error(&field, mesh, 64, params.rays, 1);
            let written = std::fs::create_dir_all(path.parent().unwrap_or(Path::new(".")))
                .map_err(|e| e.to_string())
                .and_then(|_| {
                    field
                        .to_file(key, error, false)
                        .write(&path)
                        .map_err(|e| e.to_string())
                });
            if let Err(e) = written {
                eprintln!("prt: warning: field cache {}: {e}", path.display());
            }
        }
        (field, Provenance::Baked { rejected })
    }
}

fn read_cached(
    path: &Path,
    kind: Kind,
    order: usize,
    key: u64,
    params: &OofParams,
) -> Result<ShellField, String> {
    let file = BakeFile::read(path, kind, Some(order as u32)).map_err(|e| e.to_string())?;
    if file.source_hash != key {
        return Err(format!(
            "source hash {:016x}, expected {key:016x}",
            file.source_hash
        ));
    }
    let field = ShellField::from_file(&file).map_err(|e| e.to_string())?;
    if field.shell_radii.len() != params.shells || field.face != params.face {
        return Err("shells or face size differ from the parameters".into());
    }
    Ok(field)
}
