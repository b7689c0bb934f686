//! Environment projection: lat-long and cube-map images, solid angles, and bad images refused.

mod common;

use common::*;
use sh_core::env::{cube_texel_solid_angle, CubeMap, LatLongImage};
use sh_core::num_coeffs;
use std::f64::consts::PI;

fn rgb_function(order: usize, rng: &mut Rng) -> Vec<[f64; 3]> {
    (0..num_coeffs(order))
        .map(|_| {
            [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ]
        })
        .collect()
}

fn eval_rgb(order: usize, coeffs: &[[f64; 3]], d: [f64; 3]) -> [f32; 3] {
    [0, 1, 2].map(|ch| {
        let c: Vec<f64> = coeffs.iter().map(|c| c[ch]).collect();
        evaluate(order, &c, d) as f32
    })
}

fn max_rgb_diff(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |c| (x[c] - y[c]).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn latlong_projection_recovers_band_limited_coefficients() {
    let mut rng = Rng::new(40);
    let order = 4;
    let coeffs = rgb_function(order, &mut rng);
    let image = LatLongImage::from_fn(512, 256, |d| eval_rgb(order, &coeffs, d));
    let projected = image.project(order);
    // Midpoint rule in theta: O(1/H^2) error; f32 pixels: ~1e-7.
    assert!(
        max_rgb_diff(&projected, &coeffs) < 2e-4,
        "{}",
        max_rgb_diff(&projected, &coeffs)
    );
}

#[test]
fn cube_map_projection_recovers_band_limited_coefficients() {
    let mut rng = Rng::new(41);
    let order = 4;
    let coeffs = rgb_function(order, &mut rng);
    let cube = CubeMap::from_fn(128, |d| eval_rgb(order, &coeffs, d));
    let projected = cube.project(order);
    assert!(
        max_rgb_diff(&projected, &coeffs) < 2e-4,
        "{}",
        max_rgb_diff(&projected, &coeffs)
    );
    // Texel solid angles of a face sum to 4 pi / 6.
    let step = 2.0 / 16.0;
    let mut face = 0.0;
    for i in 0..16 {
        for j in 0..16 {
            let (s, t) = (-1.0 + i as f64 * step, -1.0 + j as f64 * step);
            face += cube_texel_solid_angle(s, s + step, t, t + step);
        }
    }
    assert!((face - 4.0 * PI / 6.0).abs() < 1e-13);
}

#[test]
fn latlong_convention_puts_plus_z_at_the_top_row() {
    // A lobe toward +z is brightest in row 0; toward +x at phi = 0 (column 0 and W-1).
    let image = LatLongImage::from_fn(64, 32, |d| {
        [d[2].max(0.0) as f32, d[0].max(0.0) as f32, 0.0]
    });
    assert!(image.pixels[0][0] > 0.99);
    assert!(image.pixels[16 * 64][1] > 0.99 && image.pixels[16 * 64 + 32][1] == 0.0);
}

#[test]
fn reconstruction_round_trips() {
    let mut rng = Rng::new(42);
    let order = 3;
    let coeffs = rgb_function(order, &mut rng);
    let image = LatLongImage::reconstruct(order, &coeffs, 256, 128);
    assert!(max_rgb_diff(&image.project(order), &coeffs) < 5e-4);
}

#[test]
fn file_formats_round_trip() {
    let dir = std::env::temp_dir().join(format!("sh-core-env-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let image = LatLongImage::from_fn(16, 8, |d| {
        [
            (d[0] + 1.5) as f32,
            (d[1] + 1.5) as f32,
            (d[2] + 1.5) as f32 * 10.0,
        ]
    });
    // RGBE shares one exponent per pixel: 8 mantissa bits relative to the largest channel.
    for (ext, tolerance) in [("pfm", 0.0), ("exr", 0.0), ("hdr", 1.0 / 128.0)] {
        let path = dir.join(format!("round-trip.{ext}"));
        image.save(&path).unwrap();
        let back = LatLongImage::load(&path).unwrap();
        assert_eq!((back.width, back.height), (16, 8), "{ext}");
        for (a, b) in image.pixels.iter().zip(&back.pixels) {
            let largest = a.iter().fold(0f32, |m, v| m.max(v.abs()));
            for c in 0..3 {
                assert!(
                    (a[c] - b[c]).abs() <= tolerance * largest,
                    "{ext}: {a:?} vs {b:?}"
                );
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_files_give_errors_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("sh-core-env-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases: [(&str, &[u8]); 5] = [
        ("truncated.pfm", b"PF\n4 4\n-1.0\n\0\0\0\0"),
        ("magic.pfm", b"P6\n4 4\n255\n"),
        ("header.pfm", b"PF\n4"),
        ("garbage.hdr", b"not an hdr file"),
        ("garbage.exr", b"\x76\x2f\x31\x01garbage"),
    ];
    for (name, bytes) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        let err = LatLongImage::load(&path).unwrap_err().to_string();
        assert!(err.contains(name), "{err}");
    }
    let nan = dir.join("nan.pfm");
    let mut bytes = b"PF\n1 1\n-1.0\n".to_vec();
    for v in [f32::NAN, 0.0, 0.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(&nan, bytes).unwrap();
    assert!(LatLongImage::load(&nan)
        .unwrap_err()
        .to_string()
        .contains("not finite"));
    assert!(LatLongImage::load(&dir.join("missing.hdr")).is_err());
    assert!(LatLongImage::load(&dir.join("image.png")).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

/// `sample` returns a pixel's value at its center, blends halfway between neighbours, and
/// wraps across `phi = 0`.
#[test]
fn sample_is_bilinear_between_pixel_centers_and_wraps_in_phi() {
    use sh_core::env::{latlong_direction, LatLongImage};
    let (w, h) = (8, 4);
    let image = LatLongImage {
        width: w,
        height: h,
        pixels: (0..w * h)
            .map(|k| [k as f32, (k % w) as f32, (k / w) as f32])
            .collect(),
    };
    for (i, j) in [(0, 0), (3, 1), (7, 3)] {
        let got = image.sample(latlong_direction(i, j, w, h));
        let want = image.pixels[j * w + i];
        for c in 0..3 {
            assert!(
                (got[c] - want[c]).abs() < 1e-4,
                "({i}, {j}): {got:?} vs {want:?}"
            );
        }
    }
    // phi = 0 lies halfway between column 7 and column 0 (the wrap).
    let theta = std::f64::consts::PI * 1.5 / h as f64;
    let got = image.sample([theta.sin(), 0.0, theta.cos()]);
    assert!((got[1] - 3.5).abs() < 1e-4, "{got:?}");
}
