//! glTF characters end to end: the shipped robot scene renders, `prt export` writes the
//! posed mesh as glTF (read back here with the importer: the pose and the axes survive the
//! round trip), and `--dump-vertices` carries the materials' albedo; broken glTF scenes are
//! exit code 2 with the element named.

mod common;

use std::path::{Path, PathBuf};

use common::{prt, render_scene, temp_dir};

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
        let (code, _, err) = render_scene(&dir, name, &text);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(wanted) && !err.contains("panicked"),
            "{name}: {err}"
        );
    }
}

/// `prt fit` on the robot fits bone by bone and binds with the file's weights; a scene
/// reads the file back with `spheres_file`; a file fitted to another mesh is refused.
#[test]
fn prt_fit_spheres_load_into_a_scene_by_spheres_file() {
    let dir = temp_dir("gltf-fit");
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let robot = assets.join("robot/RobotExpressive.glb");
    let spheres = dir.join("robot.spheres.json");
    let (code, out, err) = prt(&[
        "fit",
        robot.to_str().unwrap(),
        "--spheres",
        "40",
        "--method",
        "medial",
        "--resolution",
        "32",
        "--out",
        spheres.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("40 spheres"), "{out}");
    let file = scene::sphere_file::SphereFile::read(&spheres).unwrap();
    let bindings = file.bindings().expect("a skinned glTF's spheres are bound");
    let bones: std::collections::BTreeSet<u32> = bindings
        .iter()
        .flat_map(|b| b.bones.iter().map(|(bone, _)| *bone))
        .collect();
    assert!(bones.len() >= 10, "spheres follow many bones: {bones:?}");
    let bunny = dir.join("bunny.spheres.json");
    let (code, _, err) = prt(&[
        "fit",
        assets.join("meshes/bunny.obj").to_str().unwrap(),
        "--spheres",
        "8",
        "--resolution",
        "24",
        "--out",
        bunny.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    std::fs::copy(&robot, dir.join("robot.glb")).unwrap();
    let scene_text = |file: &str| {
        format!(
            "frames = 2\n[camera]\neye = [3, -3, 2]\ntarget = [0, 0, 1]\nfov_deg = 40\nwidth = 64\nheight = 36\n\
             [light]\nsky = \"default\"\n[[object]]\nname = \"ground\"\nmesh = \"plane\"\n\
             [[object]]\nname = \"robot\"\nmesh = \"robot.glb\"\nmesh_scale = 0.4\nclip = \"Walking\"\n\
             blocker = \"spheres\"\nspheres_file = \"{file}\"\n"
        )
    };
    let good = dir.join("good.toml");
    std::fs::write(&good, scene_text("robot.spheres.json")).unwrap();
    let (code, out, err) = prt(&[
        "render",
        "--scene",
        good.to_str().unwrap(),
        "--frame",
        "1",
        "--out",
        dir.join("good.png").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("40 spheres"), "{out}");
    let loaded = scene::load(&good).unwrap();
    let robot_object = loaded.objects.iter().find(|o| o.name == "robot").unwrap();
    let blocker = robot_object.blocker.as_ref().unwrap();
    // The file's spheres, scaled with the mesh.
    assert!((blocker.spheres[0].radius - 0.4 * file.spheres[0][3]).abs() < 1e-12);
    let (code, _, err) = render_scene(&dir, "bad", &scene_text("bunny.spheres.json"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("spheres_file") && err.contains("not to this mesh"),
        "{err}"
    );
}

/// A rigid glTF (no skin, no clip) is a plain object: it can block by its occlusion field
/// (PSF) like an OBJ mesh.
#[test]
fn a_rigid_gltf_blocks_by_its_occlusion_field() {
    let dir = temp_dir("gltf-rigid");
    let cube = sphere_fit::Mesh::cuboid(glam::DVec3::splat(0.25));
    let normals = cube.vertex_normals();
    let text = gltf_import::export::to_gltf(
        &[gltf_import::export::MeshOut {
            name: "cube",
            positions: &cube.positions,
            normals: &normals,
            albedo: vec![[0.5, 0.4, 0.3]; cube.positions.len()],
            triangles: &cube.triangles,
        }],
        "cli_gltf test",
    );
    std::fs::write(dir.join("cube.gltf"), text).unwrap();
    let (code, out, err) = render_scene(
        &dir,
        "rigid",
        "frames = 1\n[camera]\neye = [2, -2, 1.5]\ntarget = [0, 0, 0.3]\nfov_deg = 40\nwidth = 64\nheight = 36\n\
         [light]\nsky = \"default\"\n[[object]]\nname = \"ground\"\nmesh = \"plane\"\n\
         [[object]]\nname = \"cube\"\nmesh = \"cube.gltf\"\nblocker = \"field\"\nfield_face = 4\n\
         field_shells = 4\nfield_rays = 32\nspheres = 2\nfit_resolution = 16\n\
         [[object.key]]\ntime = 0.0\ntranslate = [0, 0, 0.4]\n",
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("cube field (psf)") && out.contains("psf on (1 fields"),
        "{out}"
    );
    let loaded = scene::load(&dir.join("rigid.toml")).unwrap();
    let cube_object = loaded.objects.iter().find(|o| o.name == "cube").unwrap();
    assert!(cube_object.rig.is_none());
    // The file's colour (COLOR_0) is the albedo; z-up survives the round trip.
    assert_eq!(
        cube_object.albedo.at(0),
        [0.5f32 as f64, 0.4f32 as f64, 0.3f32 as f64]
    );
    let (lo, hi) = cube_object.mesh.bounds().unwrap();
    assert!((lo.z + 0.25).abs() < 1e-6 && (hi.z - 0.25).abs() < 1e-6);
}
