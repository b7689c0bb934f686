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

/// A sky with a bright lobe toward `sun` (a lobe of `peak exp(k (cos - 1))` on a gradient).
fn sky_with_sun(sun: [f64; 3], peak: f64, k: f64) -> LatLongImage {
    LatLongImage::from_fn(256, 128, |d| {
        let cosine = d[0] * sun[0] + d[1] * sun[1] + d[2] * sun[2];
        let lobe = peak * (k * (cosine - 1.0)).exp();
        let base = 0.3 + 0.2 * d[2].max(0.0);
        [
            (base + lobe) as f32,
            (base + 0.9 * lobe) as f32,
            (base + 0.8 * lobe) as f32,
        ]
    })
}

#[test]
fn separating_the_sun_keeps_every_coefficients_light() {
    let s = 1.0 / 3.0f64.sqrt();
    let sun_direction = [s, -s, s];
    let image = sky_with_sun(sun_direction, 40.0, 200.0);
    let (sun, rest) = image.separate_sun(4.0).expect("a bright sun to separate");
    // The sun's direction is the lobe's (texel centres, a symmetric lobe).
    let cosine: f64 = (0..3).map(|c| sun.direction[c] * sun_direction[c]).sum();
    assert!(cosine > 0.9999, "direction off by {} rad", cosine.acos());
    // The lobe holds 40 * 2 pi / 200 = 1.2566 (red); the limit (4 x the mean luminance,
    // about 2) keeps 2 pi (2 ln 20 + 2) / 200 = 0.25 of it in the image.
    assert!(
        (0.95..1.10).contains(&sun.irradiance[0]),
        "{:?}",
        sun.irradiance
    );
    // The excess has its texels' colour: mostly the lobe's, a little of the grey sky.
    assert!((sun.irradiance[1] / sun.irradiance[0] - 0.9).abs() < 0.01);
    assert!(
        sun.spread > 0.0 && sun.spread < 0.2,
        "spread {}",
        sun.spread
    );
    // Image = rest + delta sun, exactly, in every SH coefficient.
    let order = 6;
    let (whole, kept) = (image.project(order), rest.project(order));
    let mut basis = vec![0.0; num_coeffs(order)];
    sh_core::eval(order, sun.direction, &mut basis);
    let delta: Vec<[f64; 3]> = basis
        .iter()
        .map(|y| sun.irradiance.map(|e| e * y))
        .collect();
    // Not exact: the delta sits at the centroid, the texels spread around it (band l loses
    // about l (l + 1) spread^2 / 4 of its weight).
    let restored: Vec<[f64; 3]> = kept
        .iter()
        .zip(&delta)
        .map(|(k, d)| [0, 1, 2].map(|c| k[c] + d[c]))
        .collect();
    assert!(
        max_rgb_diff(&whole[..1], &restored[..1]) < 1e-5,
        "DC is exact"
    );
    assert!(max_rgb_diff(&whole[..4], &restored[..4]) < 0.005);
    assert!(
        max_rgb_diff(&whole, &restored) < 0.05,
        "{}",
        max_rgb_diff(&whole, &restored)
    );
    // The rest is capped at the threshold and has no texel brighter than the limit.
    let brightest = rest
        .pixels
        .iter()
        .map(|p| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2])
        .fold(0.0f32, f32::max);
    let dc = whole[0];
    let mean = (0.2126 * dc[0] + 0.7152 * dc[1] + 0.0722 * dc[2]) / (4.0 * PI).sqrt();
    assert!(
        (brightest as f64) < 4.0 * mean * (1.0 + 1e-5),
        "{brightest} against {}",
        4.0 * mean
    );
}

#[test]
fn a_sky_without_a_bright_region_has_no_sun() {
    let image = sky_with_sun([0.0, 0.0, 1.0], 0.2, 4.0);
    assert!(image.separate_sun(4.0).is_none());
    let flat = LatLongImage::from_fn(64, 32, |_| [0.0; 3]);
    assert!(flat.separate_sun(4.0).is_none());
}

#[test]
fn a_sun_over_the_pole_is_one_region() {
    // Straight up: the region crosses the first row's pole, every column of it.
    let image = sky_with_sun([0.0, 0.0, 1.0], 40.0, 200.0);
    let (sun, _) = image.separate_sun(4.0).unwrap();
    assert!(sun.direction[2] > 0.99999, "{:?}", sun.direction);
    assert!(sun.irradiance[0] > 0.95, "{:?}", sun.irradiance);
}
