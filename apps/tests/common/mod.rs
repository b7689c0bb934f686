//! Helpers shared by the `prt` end-to-end tests.
#![allow(dead_code)]

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

/// Runs `prt` with `args` and `stdin`: (exit code, stdout, stderr).
pub fn prt_with_stdin(args: &[&str], stdin: &str) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_prt"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    (
        out.status.code().unwrap(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

pub fn prt(args: &[&str]) -> (i32, String, String) {
    prt_with_stdin(args, "")
}

/// A fresh folder for one test (named by `tag` and the process).
pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("prt-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes `text` as `NAME.toml` in `dir` and renders its frame 0 to `NAME.png` beside it.
pub fn render_scene(dir: &std::path::Path, name: &str, text: &str) -> (i32, String, String) {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let out = dir.join(format!("{name}.png"));
    prt(&[
        "render",
        "--scene",
        path.to_str().unwrap(),
        "--frame",
        "0",
        "--out",
        out.to_str().unwrap(),
    ])
}

/// A closed tetrahedron as OBJ text, outward winding.
pub const TETRAHEDRON: &str =
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
