//! Reading a mesh for a command: validation warnings printed, errors as input errors (exit
//! code 2), and the file's fingerprint for the outputs that record their source.

use std::path::Path;

use anyhow::Result;
use field_bake::format::fnv1a64;
use sphere_fit::Mesh;

use crate::InputError;

/// A validated mesh, its warnings (already printed) and the FNV-1a 64 fingerprint of the file.
pub struct MeshInput {
    pub mesh: Mesh,
    pub warnings: Vec<String>,
    pub fingerprint: u64,
}

pub fn read_mesh(path: &Path) -> Result<MeshInput> {
    let bytes = std::fs::read(path).map_err(|e| InputError(format!("{}: {e}", path.display())))?;
    let (mesh, report) = Mesh::load_obj(path).map_err(|e| InputError(e.to_string()))?;
    let warnings = report.warnings();
    for w in &warnings {
        eprintln!("prt: warning: {}: {w}", path.display());
    }
    Ok(MeshInput {
        mesh,
        warnings,
        fingerprint: fnv1a64(&bytes),
    })
}
