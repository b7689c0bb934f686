//! `prt view` in a real window: under Xvfb (an X server in memory) on lavapipe, the window
//! shows a fixed frame from the scene's camera for a few frames, writes a screenshot of its
//! surface and closes; the screenshot must equal the headless `prt render` of the same frame
//! within the conformance suite's pixel tolerance. Built with `--features view`
//! (`scripts/test-all.sh` runs it, and installs Xvfb). Without an `Xvfb` binary the tests
//! fail, unless `PRT_ALLOW_NO_DISPLAY=1` says loudly that they did not run.
#![cfg(feature = "view")]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::temp_dir;

/// An X server for one test, stopped when dropped.
struct Xvfb {
    child: Child,
    display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts Xvfb on a free display; `None` (after saying so) when there is no Xvfb and the run
/// allows it.
fn xvfb() -> Option<Xvfb> {
    let found = Command::new("Xvfb")
        .arg("-help")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok();
    if !found {
        if std::env::var("PRT_ALLOW_NO_DISPLAY").as_deref() == Ok("1") {
            eprintln!(
                "\n*** cli_view: NOT RUN: no Xvfb on this machine and PRT_ALLOW_NO_DISPLAY=1 ***\n"
            );
            return None;
        }
        panic!(
            "no Xvfb: install Debian's xvfb (scripts/test-all.sh does), or set \
             PRT_ALLOW_NO_DISPLAY=1 to skip the window tests loudly"
        );
    }
    // A display number no other test process uses, and none already taken.
    let base = 200 + (std::process::id() % 500) as usize;
    for number in (base..base + 50).filter(|n| !socket(*n).exists()) {
        let child = Command::new("Xvfb")
            .arg(format!(":{number}"))
            .args(["-screen", "0", "1280x800x24", "-nolisten", "tcp"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb starts");
        let mut server = Xvfb {
            child,
            display: format!(":{number}"),
        };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if socket(number).exists() {
                return Some(server);
            }
            if let Ok(Some(_)) = server.child.try_wait() {
                break; // taken meanwhile: try the next number
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = server.child.kill();
    }
    panic!(
        "Xvfb did not start on any of displays {base}..{}",
        base + 50
    );
}

fn socket(number: usize) -> PathBuf {
    PathBuf::from(format!("/tmp/.X11-unix/X{number}"))
}

/// Runs `prt` with `args` on `display`: (exit code, stdout, stderr).
fn prt_on(display: Option<&str>, args: &[&str]) -> (i32, String, String) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_prt"));
    command.args(args).env_remove("WAYLAND_DISPLAY");
    match display {
        Some(d) => command.env("DISPLAY", d),
        None => command.env_remove("DISPLAY"),
    };
    let out = command.output().expect("prt runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn rgb(path: &Path) -> (u32, u32, Vec<u8>) {
    let image = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    (image.width(), image.height(), image.into_raw())
}

/// The window's frame `frame` on `backend` against `prt render`'s.
fn screenshot_matches_render(backend: &str, frame: &str) {
    let Some(server) = xvfb() else { return };
    let dir = temp_dir(&format!("view-{backend}"));
    let shot = dir.join("window.png");
    let rendered = dir.join("render.png");
    let (code, out, err) = prt_on(
        Some(&server.display),
        &[
            "view",
            "--backend",
            backend,
            "--frame",
            frame,
            "--frames",
            "3",
            "--screenshot",
            shot.to_str().unwrap(),
            "--no-overlay",
        ],
    );
    assert_eq!(code, 0, "prt view: {out}\n{err}");
    assert!(out.contains("3 frames of 640x360"), "{out}");
    let (code, out_render, err) = prt_on(
        None,
        &[
            "render",
            "--backend",
            backend,
            "--frame",
            frame,
            "--out",
            rendered.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "prt render: {out_render}\n{err}");
    let (w, h, window) = rgb(&shot);
    let (rw, rh, headless) = rgb(&rendered);
    assert_eq!((w, h), (rw, rh), "the window's size is the camera's");
    let pixels = conformance::compare::compare_pixels(&headless, &window);
    let adapter = out
        .lines()
        .find_map(|l| l.strip_prefix("adapter: "))
        .unwrap_or("")
        .to_string();
    let info = runtime::AdapterInfo {
        backend: "wgpu",
        device: adapter.clone(),
        driver: String::new(),
    };
    let (allowance, why) = conformance::compare::edge_pixel_allowance(&info);
    println!(
        "{backend} frame {frame} on {adapter}: window vs prt render: max {} steps, p99.9 {}, \
         {:.5} of channels within {}, {} pixels beyond {} (allowed {allowance}: {why})",
        pixels.max,
        pixels.p999,
        pixels.within_near,
        conformance::compare::NEAR,
        pixels.beyond_far,
        conformance::compare::FAR,
    );
    assert!(pixels.passed(allowance), "{pixels:?}");
    // The screenshot is a real frame: the scene, not a cleared surface.
    let distinct: std::collections::HashSet<&[u8]> = window.chunks_exact(3).collect();
    assert!(distinct.len() > 1000, "{} colours", distinct.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_wgpu_window_shows_the_headless_frame() {
    screenshot_matches_render("wgpu", "10");
}

#[test]
fn the_cpu_backend_feeds_the_same_window() {
    screenshot_matches_render("cpu", "40");
}

/// A played run with the overlay: the frame advances, the overlay's text is drawn over the
/// frame (the top-left box differs from the headless frame, the rest not).
#[test]
fn a_played_run_with_the_overlay_prints_its_frame_rate() {
    let Some(server) = xvfb() else { return };
    let dir = temp_dir("view-overlay");
    let shot = dir.join("window.png");
    let (code, out, err) = prt_on(
        Some(&server.display),
        &[
            "view",
            "--frame",
            "5",
            "--frames",
            "6",
            "--play",
            "--no-vsync",
            "--screenshot",
            shot.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(
        out.contains("after the first frame:") && out.contains("frames per second"),
        "{out}"
    );
    // Frames 5..=10 were drawn: the screenshot is frame 10 with the overlay.
    let rendered = dir.join("render.png");
    let (code, _, err) = prt_on(
        None,
        &[
            "render",
            "--backend",
            "wgpu",
            "--frame",
            "10",
            "--out",
            rendered.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{err}");
    let (w, _, window) = rgb(&shot);
    let (_, _, headless) = rgb(&rendered);
    let row = 3 * w as usize;
    let differs = |rows: std::ops::Range<usize>, columns: std::ops::Range<usize>| {
        let mut n = 0;
        let mut all = 0;
        for r in rows {
            for c in columns.clone() {
                let i = r * row + 3 * c;
                all += 1;
                if window[i..i + 3]
                    .iter()
                    .zip(&headless[i..i + 3])
                    .any(|(a, b)| a.abs_diff(*b) > 2)
                {
                    n += 1;
                }
            }
        }
        n as f64 / all as f64
    };
    let panel = differs(10..40, 10..200);
    let below = differs(300..360, 0..640);
    assert!(panel > 0.5, "the overlay covers its box: {panel}");
    assert!(
        below < 0.001,
        "the frame below the overlay is frame 10: {below}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Keys pressed by the run: method, order, exp, the sphere blockers, the visibility window
/// (on by default under the default scene's separated sun, so W turns it off) and the sun's
/// shadows switched while running (the pipeline set up again each time), then the frame
/// traced against the reference.
#[test]
fn scripted_keys_switch_settings_and_trace_the_reference() {
    let Some(server) = xvfb() else { return };
    let (code, out, err) = prt_on(
        Some(&server.display),
        &[
            "view",
            "--frame",
            "10",
            "--frames",
            "8",
            "--keys",
            "M ] E 1 W U R",
            "--reference-rays",
            "128",
        ],
    );
    assert_eq!(code, 0, "{out}\n{err}");
    for expected in [
        "blockers: PSF (rigid), SHEXP (deforming); exp ps; order 5; spheres off, fields on; \
         vis window none; sun shadows sh",
        "frame 10 against the reference (128 rays per vertex",
    ] {
        assert!(out.contains(expected), "'{expected}' in\n{out}");
    }
    // With the sphere blockers off, no vertex-sphere pair is left to accumulate.
    assert!(out.contains("last frame: 0 pairs accumulated"), "{out}");
    let rmse: f64 = out
        .split("RMSE ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .expect("an RMSE");
    assert!(rmse.is_finite() && rmse > 0.0 && rmse < 0.2, "{rmse}");
}

#[test]
fn without_a_display_view_says_so() {
    let (code, out, err) = prt_on(None, &["view", "--frames", "1"]);
    assert_eq!(code, 1, "{out}\n{err}");
    assert!(err.contains("cannot open a window"), "{err}");
    assert!(err.contains("xvfb-run"), "{err}");
}

#[test]
fn bad_view_arguments_are_input_errors() {
    for (args, expected) in [
        (&["view", "--frame", "999"][..], "--frame 999"),
        (&["view", "--frames", "0"][..], "--frames"),
        (
            &["view", "--frames", "2", "--screenshot", "x.jpg"][..],
            "a .png file",
        ),
        (&["view", "--screenshot", "x.png"][..], "--frames"),
        (&["view", "--keys", "M Q"][..], "'Q' is no key"),
    ] {
        let (code, out, err) = prt_on(None, args);
        assert_eq!(code, 2, "{args:?}: {out}\n{err}");
        assert!(err.contains(expected), "{args:?}: {err}");
    }
}
