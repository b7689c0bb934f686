//! glTF out: posed meshes written as one self-contained `.gltf` (buffer embedded as a base64
//! data URI), so outside tools can check a pose. Scene z-up positions go back to glTF y-up
//! (the inverse of [`crate::Y_UP_TO_Z_UP`]); each mesh is a node with POSITION, NORMAL,
//! COLOR_0 (its linear albedo) and 32-bit indices.

use base64::Engine as _;
use glam::DVec3;
use serde_json::{json, Value};

/// One mesh to write, in the scene's z-up frame.
pub struct MeshOut<'a> {
    /// Node and mesh name.
    pub name: &'a str,
    /// Positions.
    pub positions: &'a [DVec3],
    /// Unit normals, one per position.
    pub normals: &'a [DVec3],
    /// Linear albedo, one per position (written as COLOR_0).
    pub albedo: Vec<[f64; 3]>,
    /// Triangles.
    pub triangles: &'a [[u32; 3]],
}

/// The glTF JSON text of `meshes`; `generator` goes into `asset.generator`.
pub fn to_gltf(meshes: &[MeshOut<'_>], generator: &str) -> String {
    let to_y_up = crate::Y_UP_TO_Z_UP.inverse();
    let mut bin: Vec<u8> = Vec::new();
    let (mut views, mut accessors, mut gltf_meshes, mut nodes) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut push = |bin: &mut Vec<u8>, bytes: Vec<u8>, accessor: Value| -> usize {
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()}));
        bin.extend(bytes);
        let mut accessor = accessor;
        accessor["bufferView"] = json!(views.len() - 1);
        accessors.push(accessor);
        accessors.len() - 1
    };
    for mesh in meshes {
        let count = mesh.positions.len();
        let floats = |values: Vec<[f32; 3]>| -> Vec<u8> {
            values
                .iter()
                .flatten()
                .flat_map(|x| x.to_le_bytes())
                .collect()
        };
        let positions: Vec<[f32; 3]> = mesh
            .positions
            .iter()
            .map(|p| to_y_up.transform_point3(*p).as_vec3().to_array())
            .collect();
        let (lo, hi) = positions.iter().fold(
            ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]),
            |(lo, hi), p| {
                (
                    [0, 1, 2].map(|c| lo[c].min(p[c])),
                    [0, 1, 2].map(|c| hi[c].max(p[c])),
                )
            },
        );
        let normals: Vec<[f32; 3]> = mesh
            .normals
            .iter()
            .map(|n| to_y_up.transform_vector3(*n).as_vec3().to_array())
            .collect();
        let colors: Vec<[f32; 3]> = mesh.albedo.iter().map(|a| a.map(|x| x as f32)).collect();
        let indices: Vec<u8> = mesh
            .triangles
            .iter()
            .flatten()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let position = push(
            &mut bin,
            floats(positions),
            json!({"componentType": 5126, "count": count, "type": "VEC3", "min": lo, "max": hi}),
        );
        let normal = push(
            &mut bin,
            floats(normals),
            json!({"componentType": 5126, "count": count, "type": "VEC3"}),
        );
        let color = push(
            &mut bin,
            floats(colors),
            json!({"componentType": 5126, "count": count, "type": "VEC3"}),
        );
        let index = push(
            &mut bin,
            indices,
            json!({"componentType": 5125, "count": 3 * mesh.triangles.len(), "type": "SCALAR"}),
        );
        gltf_meshes.push(json!({"name": mesh.name, "primitives": [{
            "attributes": {"POSITION": position, "NORMAL": normal, "COLOR_0": color},
            "indices": index,
        }]}));
        nodes.push(json!({"name": mesh.name, "mesh": gltf_meshes.len() - 1}));
    }
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    );
    let document = json!({
        "asset": {"version": "2.0", "generator": generator},
        "scene": 0,
        "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": gltf_meshes,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len(), "uri": uri}],
    });
    serde_json::to_string(&document).expect("JSON values serialise")
}
