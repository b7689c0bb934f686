//! Reading a mesh for a command: validation warnings printed, errors as input errors (exit
//! code 2), and the file's fingerprint for the outputs that record their source.

use std::path::Path;

use anyhow::Result;
use field_bake::format::fnv1a64;
use sphere_fit::Mesh;

use crate::InputError;

/// A validated mesh, its warnings (already printed), the FNV-1a 64 fingerprint of the file,
/// and for a skinned or animated glTF its per-vertex bone weights and bone count.
pub struct MeshInput {
    pub mesh: Mesh,
    pub warnings: Vec<String>,
    pub fingerprint: u64,
    pub skin: Option<Skin>,
}

/// A skinned mesh's per-vertex `(bone, weight)` lists and its bone count.
pub struct Skin {
    pub weights: Vec<Vec<(u32, f64)>>,
    pub bones: usize,
}

/// An OBJ, or a glTF / GLB file (its rest pose, z-up: see gltf-import).
pub fn read_mesh(path: &Path) -> Result<MeshInput> {
    let bytes = std::fs::read(path).map_err(|e| InputError(format!("{}: {e}", path.display())))?;
    let name = path.to_string_lossy();
    if name.ends_with(".gltf") || name.ends_with(".glb") {
        let asset = gltf_import::Asset::from_slice(&bytes, &name, path.parent())
            .map_err(|e| InputError(e.to_string()))?;
        for note in &asset.notes {
            eprintln!("prt: note: {}: {note}", path.display());
        }
        let skin = asset.animated.then(|| Skin {
            weights: asset.influences.clone(),
            bones: asset.bones.len(),
        });
        return Ok(MeshInput {
            mesh: asset.mesh,
            warnings: asset.notes,
            fingerprint: fnv1a64(&bytes),
            skin,
        });
    }
    let (mesh, report) = Mesh::load_obj(path).map_err(|e| InputError(e.to_string()))?;
    let warnings = report.warnings();
    for w in &warnings {
        eprintln!("prt: warning: {}: {w}", path.display());
    }
    Ok(MeshInput {
        mesh,
        warnings,
        fingerprint: fnv1a64(&bytes),
        skin: None,
    })
}
