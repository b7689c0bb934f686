//! `prt bake` files in scenes: `transfer_file` and `field_file` replace the set-up bakes of
//! a rigid self-shadowing blocker, and are refused (exit code 2, the key named) when their
//! kind, order or source mesh does not match.

mod common;

use std::path::Path;

use common::{prt, render_scene, temp_dir};

#[test]
fn baked_files_load_into_scenes_and_mismatches_are_refused() {
    let dir = temp_dir("baked-files");
    let meshes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/meshes");
    std::fs::copy(meshes.join("bunny.obj"), dir.join("bunny.obj")).unwrap();
    std::fs::copy(meshes.join("lamp.obj"), dir.join("lamp.obj")).unwrap();
    let bake = |args: &[&str]| {
        let (code, _, err) = prt(args);
        assert_eq!(code, 0, "{args:?}: {err}");
    };
    let at = |name: &str| dir.join(name).to_str().unwrap().to_string();
    bake(&[
        "bake",
        "transfer",
        &at("bunny.obj"),
        "--order",
        "4",
        "--samples",
        "128",
        "-o",
        &at("bunny.prtbake"),
    ]);
    bake(&[
        "bake",
        "transfer",
        &at("bunny.obj"),
        "--order",
        "3",
        "--samples",
        "128",
        "-o",
        &at("bunny3.prtbake"),
    ]);
    for mesh in ["bunny", "lamp"] {
        bake(&[
            "bake",
            "oof",
            &at(&format!("{mesh}.obj")),
            "--order",
            "4",
            "--face",
            "6",
            "--shells",
            "6",
            "--rays",
            "64",
            "-o",
            &at(&format!("{mesh}.oof")),
        ]);
    }
    let scene = |transfer: &str, field: &str| {
        format!(
            "frames = 1\n[camera]\neye = [0.6, -0.6, 0.4]\ntarget = [0, 0, 0.1]\nfov_deg = 40\nwidth = 64\nheight = 36\n\
             [light]\nsky = \"default\"\n[[object]]\nname = \"ground\"\nmesh = \"plane\"\n\
             [[object]]\nname = \"bunny\"\nmesh = \"bunny.obj\"\nblocker = \"field\"\nself_shadow = true\n\
             spheres = 4\nfit_resolution = 16\ntransfer_file = \"{transfer}\"\nfield_file = \"{field}\"\n"
        )
    };
    let render = |name: &str, text: String| render_scene(&dir, name, &text);
    let (code, out, err) = render("good", scene("bunny.prtbake", "bunny.oof"));
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("field of 'bunny': field_file"), "{out}");
    for (name, transfer, field, wanted) in [
        ("order", "bunny3.prtbake", "bunny.oof", "transfer_file"),
        ("kind", "bunny.oof", "bunny.oof", "transfer_file"),
        (
            "mesh",
            "bunny.prtbake",
            "lamp.oof",
            "baked from another mesh",
        ),
        ("missing", "nothing.prtbake", "bunny.oof", "no such file"),
    ] {
        let (code, _, err) = render(name, scene(transfer, field));
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(wanted), "{name}: wanted '{wanted}' in {err}");
    }
}
