//! Tiny glTF files written here, each pinning one feature of the import against values
//! computed by hand: the y-up to z-up turn, nested node transforms, a two-bone skin under
//! LINEAR, STEP and CUBICSPLINE clips, unnormalised and integer weights, a base colour
//! texture, and errors that name their element.

use base64::Engine as _;
use glam::{DMat4, DQuat, DVec3};
use gltf_import::{Asset, Wrap};
use serde_json::{json, Value};

/// A glTF document under construction: one buffer of little-endian data, embedded as a
/// base64 data URI when finished.
#[derive(Default)]
struct Doc {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Doc {
    /// Appends `bytes` as a buffer view and an accessor over it; returns the accessor index.
    fn accessor(
        &mut self,
        bytes: Vec<u8>,
        component: u32,
        kind: &str,
        count: usize,
        normalized: bool,
    ) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.views
            .push(json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()}));
        self.bin.extend(bytes);
        let mut a = json!({
            "bufferView": self.views.len() - 1, "componentType": component, "count": count, "type": kind,
        });
        if normalized {
            a["normalized"] = json!(true);
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    /// Float elements of `width` components; VEC3s get the `min` and `max` that POSITION
    /// accessors must have.
    fn floats(&mut self, values: &[f32], kind: &str, width: usize) -> usize {
        let bytes = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let k = self.accessor(bytes, 5126, kind, values.len() / width, false);
        if kind == "VEC3" {
            let bound = |pick: fn(f32, f32) -> f32| {
                (0..3)
                    .map(|c| {
                        values
                            .iter()
                            .skip(c)
                            .step_by(3)
                            .copied()
                            .reduce(pick)
                            .unwrap()
                    })
                    .collect::<Vec<f32>>()
            };
            self.accessors[k]["min"] = json!(bound(f32::min));
            self.accessors[k]["max"] = json!(bound(f32::max));
        }
        k
    }

    fn indices(&mut self, values: &[u16]) -> usize {
        let bytes = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.accessor(bytes, 5123, "SCALAR", values.len(), false)
    }

    /// The finished document with `rest` (nodes, meshes, ...) merged in.
    fn finish(self, rest: Value) -> Value {
        let uri = format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&self.bin)
        );
        let mut doc = json!({
            "asset": {"version": "2.0"},
            "buffers": [{"byteLength": self.bin.len(), "uri": uri}],
            "bufferViews": self.views,
            "accessors": self.accessors,
        });
        for (k, v) in rest.as_object().unwrap() {
            doc[k] = v.clone();
        }
        doc
    }
}

fn load(doc: &Value) -> Result<Asset, gltf_import::GltfError> {
    Asset::from_slice(doc.to_string().as_bytes(), "test.gltf", None)
}

/// glTF (x, y, z) in the scene's z-up frame.
fn z_up(v: DVec3) -> DVec3 {
    DVec3::new(v.x, -v.z, v.y)
}

/// One triangle at the given glTF positions.
fn triangle(doc: &mut Doc, corners: [[f32; 3]; 3]) -> (usize, usize) {
    let positions = doc.floats(&corners.concat(), "VEC3", 3);
    let indices = doc.indices(&[0, 1, 2]);
    (positions, indices)
}

#[test]
fn y_up_becomes_z_up_and_nested_transforms_compose() {
    let mut doc = Doc::default();
    let (positions, indices) = triangle(
        &mut doc,
        [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]],
    );
    // Parent: translate (1, 2, 3) and turn 90 degrees about y; child: a matrix scaling by 2.
    let turn = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
    let child = DMat4::from_scale(DVec3::splat(2.0));
    let doc = doc.finish(json!({
        "scenes": [{"nodes": [0]}], "scene": 0,
        "nodes": [
            {"translation": [1.0, 2.0, 3.0], "rotation": [turn.x, turn.y, turn.z, turn.w], "children": [1]},
            {"matrix": child.to_cols_array(), "mesh": 0},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": positions}, "indices": indices}]}],
    }));
    let asset = load(&doc).unwrap();
    let parent = DMat4::from_rotation_translation(turn, DVec3::new(1.0, 2.0, 3.0));
    for (k, p) in [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
        .iter()
        .enumerate()
    {
        let expected = z_up((parent * child).transform_point3(DVec3::from(*p)));
        assert!((asset.mesh.positions[k] - expected).length() < 1e-12, "{k}");
    }
    // The y-up frame's up (glTF +y) is the scene's +z, glTF +z (a character's front) is -y.
    assert_eq!(z_up(DVec3::Y), DVec3::Z);
    let at = gltf_import::Y_UP_TO_Z_UP;
    assert_eq!(at.transform_vector3(DVec3::Y), DVec3::Z);
    assert_eq!(at.transform_vector3(DVec3::Z), -DVec3::Y);
    assert_eq!(at.transform_vector3(DVec3::X), DVec3::X);
    // No normals in the file: generated, facing the triangle's winding.
    let n = asset.normals[0];
    let [a, b, c] = [0, 1, 2].map(|k| asset.mesh.positions[k]);
    assert!((n - (b - a).cross(c - a).normalize()).length() < 1e-12);
    assert!(!asset.animated);
    assert_eq!(asset.bones.len(), 1);
}

/// Two joints along glTF +y (root at the origin, elbow at y = 1); a vertex at y = 1.5 bound
/// 25% to the root and 75% to the elbow (given as 1 and 3: renormalised). The elbow turns
/// by 90 degrees about z over one second.
fn two_bone(interpolation: &str, rotations: &[[f32; 4]], times: &[f32]) -> Value {
    let mut doc = Doc::default();
    let positions = doc.floats(&[0.0, 1.5, 0.0, 0.1, 0.5, 0.0, -0.1, 0.5, 0.0], "VEC3", 3);
    let indices = doc.indices(&[0, 1, 2]);
    let joints = doc.accessor(
        [0u8, 1, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0].to_vec(),
        5121,
        "VEC4",
        3,
        false,
    );
    let weights = doc.floats(
        &[1.0, 3.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0],
        "VEC4",
        4,
    );
    // Inverse bind matrices: the inverses of the joints' rest globals.
    let ibm: Vec<f32> = [
        DMat4::IDENTITY,
        DMat4::from_translation(DVec3::new(0.0, -1.0, 0.0)),
    ]
    .iter()
    .flat_map(|m| m.to_cols_array().map(|x| x as f32))
    .collect();
    let ibm = doc.floats(&ibm, "MAT4", 16);
    let input = doc.floats(times, "SCALAR", 1);
    let output = doc.floats(&rotations.concat(), "VEC4", 4);
    doc.finish(json!({
        "scenes": [{"nodes": [0, 2]}],
        "nodes": [
            {"name": "root", "children": [1]},
            {"name": "elbow", "translation": [0.0, 1.0, 0.0]},
            {"mesh": 0, "skin": 0},
        ],
        "skins": [{"joints": [0, 1], "inverseBindMatrices": ibm}],
        "meshes": [{"primitives": [{
            "attributes": {"POSITION": positions, "JOINTS_0": joints, "WEIGHTS_0": weights},
            "indices": indices,
        }]}],
        "animations": [{"name": "bend",
            "samplers": [{"input": input, "output": output, "interpolation": interpolation}],
            "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}}]}],
    }))
}

fn quarter_z() -> [f32; 4] {
    let q = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
    [q.x, q.y, q.z, q.w].map(|x| x as f32)
}

/// Linear-blend skinning by hand: the elbow's global at angle `a` about z, the root fixed.
fn skinned_by_hand(p: DVec3, elbow_weight: f64, a: f64) -> DVec3 {
    let elbow_global = DMat4::from_translation(DVec3::Y) * DMat4::from_rotation_z(a);
    let elbow_skin = elbow_global * DMat4::from_translation(-DVec3::Y);
    z_up((1.0 - elbow_weight) * p + elbow_weight * elbow_skin.transform_point3(p))
}

fn posed(asset: &Asset, t: f64) -> Vec<DVec3> {
    let bones = asset.bone_matrices(Some(0), asset.clips[0].time(t, Wrap::Clamp));
    asset
        .mesh
        .positions
        .iter()
        .zip(&asset.influences)
        .map(|(p, list)| {
            list.iter()
                .map(|&(b, w)| w * bones[b as usize].transform_point3(*p))
                .sum()
        })
        .collect()
}

#[test]
fn a_two_bone_skin_poses_as_linear_blend_skinning_by_hand() {
    let doc = two_bone("LINEAR", &[[0.0, 0.0, 0.0, 1.0], quarter_z()], &[0.0, 1.0]);
    let asset = load(&doc).unwrap();
    assert!(asset.animated);
    assert_eq!(asset.bones.len(), 2);
    assert_eq!(asset.clip_index("bend"), Some(0));
    assert_eq!(asset.clip_index("0"), Some(0));
    // Unnormalised weights (1, 3) became (0.25, 0.75).
    let elbow = asset.bones.iter().position(|b| b.name == "elbow").unwrap() as u32;
    let w: f64 = asset.influences[0]
        .iter()
        .filter(|(b, _)| *b == elbow)
        .map(|(_, w)| w)
        .sum();
    assert!((w - 0.75).abs() < 1e-12, "{:?}", asset.influences[0]);
    // At rest, the bind pose (the inverse bind matrices are the rest globals' inverses).
    assert!((asset.mesh.positions[0] - z_up(DVec3::new(0.0, 1.5, 0.0))).length() < 1e-12);
    for t in [0.0, 0.25, 0.5, 1.0] {
        // LINEAR rotations slerp: the angle grows linearly.
        let a = std::f64::consts::FRAC_PI_2 * t;
        let got = posed(&asset, t);
        let want = skinned_by_hand(DVec3::new(0.0, 1.5, 0.0), 0.75, a);
        assert!(
            (got[0] - want).length() < 1e-5,
            "t {t}: {} vs {want}",
            got[0]
        );
        let want = skinned_by_hand(DVec3::new(-0.1, 0.5, 0.0), 0.5, a);
        assert!(
            (got[2] - want).length() < 1e-5,
            "t {t}: {} vs {want}",
            got[2]
        );
    }
}

#[test]
fn step_holds_the_previous_key() {
    let doc = two_bone("STEP", &[[0.0, 0.0, 0.0, 1.0], quarter_z()], &[0.0, 1.0]);
    let asset = load(&doc).unwrap();
    let rest = skinned_by_hand(DVec3::new(0.0, 1.5, 0.0), 0.75, 0.0);
    let bent = skinned_by_hand(DVec3::new(0.0, 1.5, 0.0), 0.75, std::f64::consts::FRAC_PI_2);
    assert!((posed(&asset, 0.999)[0] - rest).length() < 1e-6);
    assert!((posed(&asset, 1.0)[0] - bent).length() < 1e-6);
}

#[test]
fn cubic_spline_uses_its_tangents() {
    // Zero tangents: the rotation's components follow the Hermite basis h00, h01 between
    // the keys (a smoothstep), then normalised. With tangents, the out-tangent of key 0
    // adds h10 * span * tangent.
    let zero = [0.0f32; 4];
    let tangent = [0.0f32, 0.0, 0.5, 0.0];
    let q1 = quarter_z();
    let keys = [zero, [0.0, 0.0, 0.0, 1.0], tangent, zero, q1, zero];
    let doc = two_bone("CUBICSPLINE", &keys, &[0.0, 2.0]);
    let asset = load(&doc).unwrap();
    let channel = &asset.clips[0].channels[0];
    for t in [0.5, 1.0, 1.5] {
        let s = t / 2.0;
        let (h00, h10, h01) = (
            2.0 * s * s * s - 3.0 * s * s + 1.0,
            s * s * s - 2.0 * s * s + s,
            -2.0 * s * s * s + 3.0 * s * s,
        );
        let raw = [0, 1, 2, 3].map(|c| {
            h00 * [0.0, 0.0, 0.0, 1.0][c]
                + h10 * 2.0 * f64::from(tangent[c])
                + h01 * f64::from(q1[c])
        });
        let norm = raw.iter().map(|x| x * x).sum::<f64>().sqrt();
        let got = channel.sample(t);
        for c in 0..4 {
            assert!(
                (got[c] - raw[c] / norm).abs() < 1e-6,
                "t {t} component {c}: {got:?} vs {raw:?}"
            );
        }
    }
    // Outside the keys the end values hold.
    assert!((channel.sample(5.0)[2] - f64::from(q1[2])).abs() < 1e-7);
}

#[test]
fn integer_weights_and_a_texture_give_the_albedo() {
    let mut doc = Doc::default();
    let positions = doc.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0], "VEC3", 3);
    let indices = doc.indices(&[0, 1, 2]);
    // Texture coordinates at the centres of texels (0, 0), (1, 0) and (0, 1) of a 2 x 2 image.
    let uvs = doc.floats(&[0.25, 0.25, 0.75, 0.25, 0.25, 0.75], "VEC2", 2);
    let texels: [[u8; 3]; 4] = [[255, 0, 0], [0, 128, 0], [0, 0, 64], [255, 255, 255]];
    let mut png = Vec::new();
    image::RgbImage::from_raw(2, 2, texels.concat())
        .unwrap()
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let image_view = {
        while doc.bin.len() % 4 != 0 {
            doc.bin.push(0);
        }
        doc.views
            .push(json!({"buffer": 0, "byteOffset": doc.bin.len(), "byteLength": png.len()}));
        doc.bin.extend(&png);
        doc.views.len() - 1
    };
    let doc = doc.finish(json!({
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{
            "attributes": {"POSITION": positions, "TEXCOORD_0": uvs}, "indices": indices, "material": 0,
        }]}],
        "materials": [{"pbrMetallicRoughness": {
            "baseColorFactor": [0.5, 1.0, 1.0, 1.0], "baseColorTexture": {"index": 0},
        }}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"wrapS": 33071, "wrapT": 33071}],
        "images": [{"bufferView": image_view, "mimeType": "image/png"}],
    }));
    let asset = load(&doc).unwrap();
    let srgb = |v: u8| {
        let v = f64::from(v) / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    };
    for (k, texel) in [texels[0], texels[1], texels[2]].iter().enumerate() {
        let want = [0.5 * srgb(texel[0]), srgb(texel[1]), srgb(texel[2])];
        for c in 0..3 {
            assert!(
                (asset.albedo[k][c] - want[c]).abs() < 1e-5,
                "vertex {k}: {:?} vs {want:?}",
                asset.albedo[k]
            );
        }
    }
}

#[test]
fn normalised_u8_weights_and_more_than_four_influences() {
    let mut doc = Doc::default();
    let positions = doc.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0], "VEC3", 3);
    let indices = doc.indices(&[0, 1, 2]);
    let joints0 = doc.accessor([0u8, 1, 2, 3].repeat(3), 5121, "VEC4", 3, false);
    let weights0 = doc.accessor([100u8, 50, 40, 30].repeat(3), 5121, "VEC4", 3, true);
    let joints1 = doc.accessor([4u8, 0, 0, 0].repeat(3), 5121, "VEC4", 3, false);
    let weights1 = doc.accessor([35u8, 0, 0, 0].repeat(3), 5121, "VEC4", 3, true);
    let doc = doc.finish(json!({
        "scenes": [{"nodes": [0, 1, 2, 3, 4, 5]}],
        "nodes": [{}, {}, {}, {}, {}, {"mesh": 0, "skin": 0}],
        "skins": [{"joints": [0, 1, 2, 3, 4]}],
        "meshes": [{"primitives": [{
            "attributes": {"POSITION": positions, "JOINTS_0": joints0, "WEIGHTS_0": weights0,
                           "JOINTS_1": joints1, "WEIGHTS_1": weights1},
            "indices": indices,
        }]}],
    }));
    let asset = load(&doc).unwrap();
    // Five influences (100, 50, 40, 35, 30): the smallest dropped, the rest renormalised.
    let list = &asset.influences[0];
    assert_eq!(list.len(), 4);
    let total = 100.0 + 50.0 + 40.0 + 35.0;
    let mut weights: Vec<f64> = list.iter().map(|(_, w)| *w).collect();
    weights.sort_by(|a, b| b.total_cmp(a));
    for (got, want) in weights.iter().zip([100.0, 50.0, 40.0, 35.0]) {
        assert!((got - want / total).abs() < 1e-6, "{weights:?}");
    }
    assert!(
        asset
            .notes
            .iter()
            .any(|n| n.contains("more than 4 influences")),
        "{:?}",
        asset.notes
    );
}

#[test]
fn damaged_files_name_the_element() {
    let good = two_bone("LINEAR", &[[0.0, 0.0, 0.0, 1.0], quarter_z()], &[0.0, 1.0]);
    type Damage = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(&str, Damage)> = vec![
        (
            "accessors[0]",
            Box::new(|d| d["accessors"][0]["count"] = json!(1000)),
        ),
        (
            "accessors[1]",
            Box::new(|d| d["accessors"][1]["count"] = json!(0)),
        ),
        (
            "accessors[1]",
            Box::new(|d| d["accessors"][1]["byteOffset"] = json!(4)),
        ),
        (
            "skins[0].inverseBindMatrices",
            Box::new(|d| d["accessors"][4]["count"] = json!(1)),
        ),
        (
            "accessors[2]",
            Box::new(|d| d["accessors"][2]["componentType"] = json!(5126)),
        ),
        (
            "accessors[1]",
            Box::new(|d| d["accessors"][1]["componentType"] = json!(5126)),
        ),
        (
            "meshes[0].primitives[0]",
            Box::new(|d| d["meshes"][0]["primitives"][0]["mode"] = json!(1)),
        ),
        (
            "extensionsRequired",
            Box::new(|d| {
                d["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
                d["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
            }),
        ),
        (
            "buffers[0]",
            Box::new(|d| d["buffers"][0]["byteLength"] = json!(100_000)),
        ),
        (
            "nodes[0]",
            Box::new(|d| d["nodes"][1]["children"] = json!([0])),
        ),
        (
            "accessors[0]",
            Box::new(|d| d["accessors"][0]["type"] = json!("VEC2")),
        ),
    ];
    for (element, damage) in cases {
        let mut doc = good.clone();
        damage(&mut doc);
        match load(&doc) {
            Ok(_) => panic!("{element}: accepted"),
            Err(e) => assert!(
                e.element.starts_with(element) || e.to_string().contains(element),
                "expected {element}, got: {e}"
            ),
        }
    }
    // Indices out of range and NaN positions, written into the buffer itself.
    let mut doc = Doc::default();
    let positions = doc.floats(
        &[0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0, 1.0, 0.0],
        "VEC3",
        3,
    );
    let indices = doc.indices(&[0, 1, 7]);
    let bad = doc.finish(json!({
        "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": positions}, "indices": indices}]}],
    }));
    let e = load(&bad).unwrap_err();
    assert_eq!(e.element, "accessors[0]", "{e}");
    assert!(e.reason.contains("not finite"), "{e}");
}

/// Seeded damage of every kind to the JSON and to the bytes: every result is a value or an
/// error, never a panic, and errors name the file.
#[test]
fn fuzzed_damage_never_panics() {
    let good = two_bone(
        "CUBICSPLINE",
        &[
            [0.0; 4],
            [0.0, 0.0, 0.0, 1.0],
            [0.0; 4],
            [0.0; 4],
            quarter_z(),
            [0.0; 4],
        ],
        &[0.0, 1.0],
    );
    let text = good.to_string();
    let mut rng = sh_core::sampling::SplitMix64::new(0x9E37_79B9_7F4A_7C15);
    let mut next = move || rng.next_u64();
    let numbers = [
        "-1",
        "0",
        "1",
        "3",
        "7",
        "255",
        "65536",
        "4294967296",
        "1e300",
        "-0.5",
        "null",
        "\"x\"",
        "[]",
    ];
    let (mut accepted, mut refused) = (0, 0);
    for _ in 0..3000 {
        let mut bytes = text.clone().into_bytes();
        match next() % 3 {
            // Replace a number in the JSON by another value.
            0 => {
                let digits: Vec<usize> = (0..bytes.len())
                    .filter(|&k| bytes[k].is_ascii_digit())
                    .collect();
                let at = digits[(next() as usize) % digits.len()];
                let mut end = at;
                while end < bytes.len() && (bytes[end].is_ascii_digit() || bytes[end] == b'.') {
                    end += 1;
                }
                let with = numbers[(next() as usize) % numbers.len()];
                bytes.splice(at..end, with.bytes());
            }
            // Flip a byte of the base64 payload (damages the binary data itself).
            1 => {
                let start = text.find("base64,").unwrap() + 7;
                let end = start + text[start..].find('"').unwrap();
                let at = start + (next() as usize) % (end - start);
                let alphabet = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
                bytes[at] = alphabet[(next() as usize) % alphabet.len()];
            }
            // Truncate.
            _ => {
                let keep = (next() as usize) % bytes.len();
                bytes.truncate(keep);
            }
        }
        match Asset::from_slice(&bytes, "fuzz.gltf", None) {
            Ok(asset) => {
                accepted += 1;
                // What is accepted must be usable: finite poses at any time.
                for t in [0.0, 0.3, 2.0] {
                    let clip = (!asset.clips.is_empty()).then_some(0);
                    assert!(asset.bone_matrices(clip, t).iter().all(|m| m.is_finite()));
                }
            }
            Err(e) => {
                refused += 1;
                assert_eq!(e.file, "fuzz.gltf");
            }
        }
    }
    println!("fuzz: {accepted} accepted, {refused} refused");
    assert!(
        refused > 1000 && accepted > 100,
        "{accepted} accepted, {refused} refused"
    );
}
