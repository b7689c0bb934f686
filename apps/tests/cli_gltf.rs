//! glTF characters end to end: the shipped robot scene renders, `prt export` writes the
//! posed mesh as glTF (read back here with the importer: the pose and the axes survive the
//! round trip), and `--dump-vertices` carries the materials' albedo; broken glTF scenes are
//! exit code 2 with the element named.

mod common;

use std::path::{Path, PathBuf};

use common::{prt, temp_dir};

fn robot_scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/robot.toml")
}

fn npy_f32(archive: &mut zip::ZipArchive<std::fs::File>, name: &str) -> Vec<f32> {
    let mut entry = archive.by_name(&format!("{name}.npy")).unwrap();
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(&mut entry, &mut bytes).unwrap();
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    bytes[10 + header_len..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

#[test]
fn the_robot_exports_its_pose_as_gltf_and_dumps_its_materials() {
    let dir = temp_dir("gltf-robot");
    let scene_path = robot_scene();
    let scene_arg = scene_path.to_str().unwrap();
    let (code, _, err) = prt(&[
        "export",
        "--scene",
        scene_arg,
        "--frame",
        "12",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("morph target"),
        "the import's notes are printed: {err}"
    );
    let exported = gltf_import::Asset::load(&dir.join("scene.gltf")).unwrap();
    let scene = scene::load(&scene_path).unwrap();
    let t = scene.time(12);
    let mut expected = Vec::new();
    for object in &scene.objects {
        expected.extend(object.posed(t).0);
    }
    assert_eq!(exported.mesh.positions.len(), expected.len());
    let worst = exported
        .mesh
        .positions
        .iter()
        .zip(&expected)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f64, f64::max);
    assert!(worst < 1e-5, "posed positions differ by up to {worst}");
    // The robot is posed, not at rest: its walk moved it off its rest vertices.
    let robot = scene.objects.iter().find(|o| o.name == "robot").unwrap();
    let rest_moved = robot
        .mesh
        .positions
        .iter()
        .zip(robot.posed(t).0)
        .map(|(a, b)| (*a - b).length())
        .fold(0.0f64, f64::max);
    assert!(rest_moved > 0.1, "{rest_moved}");

    let npz = dir.join("vertices.npz");
    let png = dir.join("robot.png");
    let (code, out, err) = prt(&[
        "render",
        "--scene",
        scene_arg,
        "--frame",
        "12",
        "--out",
        png.to_str().unwrap(),
        "--dump-vertices",
        npz.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("robot spheres (hyb)"), "{out}");
    let mut archive = zip::ZipArchive::new(std::fs::File::open(&npz).unwrap()).unwrap();
    let albedo = npy_f32(&mut archive, "albedo");
    // The robot's three materials (Grey, Main, Black), as their base colour factors.
    for colour in [
        [0.373758f32, 0.371300, 0.334965],
        [0.590328, 0.291314, 0.038338],
        [0.046244, 0.046244, 0.046244],
    ] {
        assert!(
            albedo
                .chunks_exact(3)
                .any(|a| (0..3).all(|c| (a[c] - colour[c]).abs() < 1e-4)),
            "no vertex with albedo {colour:?}"
        );
    }
}

#[test]
fn broken_gltf_scenes_are_exit_code_2_naming_the_element() {
    let dir = temp_dir("gltf-bad");
    let robot = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/robot/RobotExpressive.glb"),
    )
    .unwrap();
    // A GLB whose binary chunk is cut short.
    std::fs::write(dir.join("short.glb"), &robot[..robot.len() / 2]).unwrap();
    let scene = |mesh: &str, extra: &str| {
        format!(
            "[camera]\neye = [3, -3, 2]\ntarget = [0, 0, 1]\nfov_deg = 40\nwidth = 64\nheight = 36\n\
             [light]\nsky = \"default\"\n[[object]]\nname = \"robot\"\nmesh = \"{mesh}\"\n{extra}"
        )
    };
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/robot/RobotExpressive.glb"),
        dir.join("robot.glb"),
    )
    .unwrap();
    for (name, text, wanted) in [
        ("short", scene("short.glb", ""), "short.glb"),
        (
            "clip",
            scene("robot.glb", "clip = \"Moonwalk\"\n"),
            "no clip 'Moonwalk'",
        ),
        (
            "rig",
            scene("robot.glb", "rig = \"humanoid\"\n"),
            "brings its own skeleton",
        ),
        ("missing", scene("nowhere.glb", ""), "nowhere.glb"),
    ] {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        let (code, _, err) = prt(&[
            "render",
            "--scene",
            path.to_str().unwrap(),
            "--frame",
            "0",
            "--out",
            dir.join("x.png").to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(wanted) && !err.contains("panicked"),
            "{name}: {err}"
        );
    }
}
