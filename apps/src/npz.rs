//! NumPy `.npz` output: a zip of `.npy` arrays (format version 1.0, little-endian f32).

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use runtime::VertexData;

/// One `.npy` file of an `rows x 3` f32 array.
fn npy(rows: &[[f32; 3]]) -> Vec<u8> {
    let header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, 3), }}",
        rows.len()
    );
    // Magic (6) + version (2) + length (2) + header + '\n', padded to 64 bytes.
    let unpadded = 10 + header.len() + 1;
    let padding = (64 - unpadded % 64) % 64;
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&((header.len() + padding + 1) as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend(std::iter::repeat_n(b' ', padding));
    out.push(b'\n');
    for row in rows {
        for v in row {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Writes `positions`, `normals`, `albedo` and `radiance` of the receiver vertices.
pub fn write_vertices(path: &Path, vertices: &VertexData, receivers: &[bool]) -> Result<()> {
    let pick = |rows: &[[f32; 3]]| -> Vec<[f32; 3]> {
        rows.iter()
            .zip(receivers)
            .filter(|(_, r)| **r)
            .map(|(v, _)| *v)
            .collect()
    };
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, rows) in [
        ("positions", &vertices.positions),
        ("normals", &vertices.normals),
        ("albedo", &vertices.albedo),
        ("radiance", &vertices.radiance),
    ] {
        zip.start_file(format!("{name}.npy"), options)
            .with_context(|| format!("writing {}", path.display()))?;
        zip.write_all(&npy(&pick(rows)))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    zip.finish()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
