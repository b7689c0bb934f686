//! `prt bake transfer` and `prt bake info` end to end.

mod common;

use common::{prt, temp_dir, TETRAHEDRON};

#[test]
fn bakes_transfer_and_reports_what_is_inside() {
    let dir = temp_dir("bake");
    let mesh = dir.join("tetra.obj");
    std::fs::write(&mesh, TETRAHEDRON).unwrap();
    let out = dir.join("tetra.prtbake");
    let (code, stdout, stderr) = prt(&[
        "bake",
        "transfer",
        mesh.to_str().unwrap(),
        "--order",
        "3",
        "--samples",
        "256",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("million rays/s"), "{stdout}");
    let (code, info, _) = prt(&["bake", "info", out.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(
        info.contains("Transfer, SH order 3, dimensions [4, 0, 0, 0]"),
        "{info}"
    );
    assert!(
        info.contains("transfer") && info.contains("36 x f32"),
        "{info}"
    );
    // A damaged file: non-zero exit with the reason.
    let mut bytes = std::fs::read(&out).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    let bad = dir.join("bad.prtbake");
    std::fs::write(&bad, &bytes).unwrap();
    let (code, _, stderr) = prt(&["bake", "info", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("checksum") && stderr.contains("bad.prtbake"),
        "{stderr}"
    );
    let (code, _, stderr) = prt(&[
        "bake",
        "transfer",
        mesh.to_str().unwrap(),
        "--order",
        "9",
        "-o",
        "x",
    ]);
    assert_eq!(code, 2, "{stderr}");
}

#[test]
fn bakes_an_occlusion_field_and_dumps_npy() {
    let dir = temp_dir("oof");
    let mesh = dir.join("tetra.obj");
    std::fs::write(&mesh, TETRAHEDRON).unwrap();
    let out = dir.join("tetra.oof");
    let (code, stdout, stderr) = prt(&[
        "bake",
        "oof",
        mesh.to_str().unwrap(),
        "--order",
        "2",
        "--shells",
        "3",
        "--face",
        "2",
        "--rays",
        "64",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("MiB") && stdout.contains("interpolation error"),
        "{stdout}"
    );
    let npy = dir.join("npy");
    let (code, _, stderr) = prt(&[
        "bake",
        "dump",
        out.to_str().unwrap(),
        "--out",
        npy.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let bytes = std::fs::read(npy.join("ocv.npy")).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert_eq!((10 + header_len) % 64, 0);
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(
        header.contains("'descr': '<f4'") && header.contains("'shape': (3, 6, 2, 2, 4)"),
        "{header}"
    );
    assert_eq!(bytes.len(), 10 + header_len + 3 * 6 * 2 * 2 * 4 * 4);
}
