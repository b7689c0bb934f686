//! The ray-traced reference shading of posed scenes against closed forms and baked transfer.

use field_bake::reference::{shade_unoccluded, ImageLight, ReferenceLight, ReferenceScene};
use field_bake::transfer::{bake_transfer, TransferKind};
use glam::{DMat4, DVec3};
use sh_core::env::LatLongImage;
use sphere_fit::Mesh;

#[test]
fn an_open_sky_of_constant_radiance_shades_to_that_radiance() {
    let (plane, _) = Mesh::cuboid(DVec3::new(1.0, 1.0, 0.01)).validate().unwrap();
    let scene =
        ReferenceScene::new(&[(&plane, DMat4::from_translation(DVec3::new(0.0, 0.0, -5.0)))]);
    let mut light = vec![[0.0; 3]; 9];
    light[0] = [2.0, 1.0, 0.5].map(|v| v * (4.0 * std::f64::consts::PI).sqrt());
    let light = ReferenceLight::Projected {
        order: 3,
        coeffs: &light,
        sun: None,
    };
    let out = scene.shade(&light, &[(DVec3::ZERO, DVec3::Z)], 8192, 1);
    for c in 0..3 {
        let expected = [2.0, 1.0, 0.5][c];
        assert!(
            (out[0].rgb[c] - expected).abs() < 0.02 * expected,
            "{:?}",
            out[0]
        );
        assert!(out[0].standard_error[c] < 0.02 * expected);
    }
}

/// The reference under a sphere blocker agrees with baked shadowed transfer dotted with the
/// same light (two independent estimates of one integral) within their stated errors.
#[test]
fn reference_agrees_with_baked_transfer_under_a_blocker() {
    let order = 3;
    let (ball, _) = Mesh::uv_sphere(DVec3::ZERO, 0.5, 32, 64)
        .validate()
        .unwrap();
    let mut floor = Mesh::default();
    floor.positions.extend([
        DVec3::ZERO,
        DVec3::new(5.0, -5.0, 0.0),
        DVec3::new(5.0, 5.0, 0.0),
        DVec3::new(-5.0, 5.0, 0.0),
        DVec3::new(-5.0, -5.0, 0.0),
    ]);
    for k in 1..=4u32 {
        floor.triangles.push([0, k, k % 4 + 1]);
    }
    let placed = DMat4::from_translation(DVec3::new(0.3, 0.0, 1.5));
    // A light brighter overhead than at the horizon: constant plus a z lobe.
    let mut light = vec![[0.0; 3]; 9];
    light[0] = [1.0; 3];
    light[2] = [0.8, 0.4, 0.2];
    let reference = ReferenceScene::new(&[(&floor, DMat4::IDENTITY), (&ball, placed)]);
    let traced = ReferenceLight::Projected {
        order,
        coeffs: &light,
        sun: None,
    };
    let shading = reference.shade(&traced, &[(DVec3::ZERO, DVec3::Z)], 16384, 2)[0];
    // The same scene as one mesh for the transfer bake.
    let mut scene_mesh = floor.clone();
    let base = scene_mesh.positions.len() as u32;
    scene_mesh
        .positions
        .extend(ball.positions.iter().map(|p| placed.transform_point3(*p)));
    scene_mesh
        .triangles
        .extend(ball.triangles.iter().map(|t| t.map(|i| i + base)));
    let (scene_mesh, _) = scene_mesh.validate().unwrap();
    let bake = bake_transfer(&scene_mesh, order, TransferKind::Shadowed, 16384, 3);
    let t = &bake.transfer[0..9];
    for c in 0..3 {
        let prt: f64 = light.iter().zip(t).map(|(l, t)| l[c] * t).sum();
        let tolerance = 4.0 * shading.standard_error[c] + 2e-3;
        assert!(
            (prt - shading.rgb[c]).abs() < tolerance,
            "channel {c}: PRT {prt} vs reference {:?}",
            shading
        );
    }
}

/// A sky of constant radiance 1 with a sun: a 2 x 2 texel block of radiance 500 near the
/// zenith of a 256 x 128 image.
fn sky_with_sun() -> (LatLongImage, DVec3, f64) {
    let (w, h) = (256, 128);
    let mut image = LatLongImage::from_fn(w, h, |_| [1.0; 3]);
    let (i0, j0) = (40, 20);
    for j in j0..j0 + 2 {
        for i in i0..i0 + 2 {
            image.pixels[j * w + i] = [500.0; 3];
        }
    }
    // The block's solid angle and (solid-angle weighted) mean direction.
    let (mut omega, mut dir) = (0.0, DVec3::ZERO);
    let pi = std::f64::consts::PI;
    for j in j0..j0 + 2 {
        let top = pi * j as f64 / h as f64;
        let bottom = pi * (j + 1) as f64 / h as f64;
        let texel = 2.0 * pi / w as f64 * (top.cos() - bottom.cos());
        for i in i0..i0 + 2 {
            omega += texel;
            dir += texel * DVec3::from(sh_core::env::latlong_direction(i, j, w, h));
        }
    }
    (image, dir / omega, omega)
}

/// The image light finds a small sun: unoccluded shading of an upward point is the sky's
/// 1 plus `499 * solid angle * cos / pi` of the sun, within the stated standard error. Behind
/// a ball the full light loses the sun, while the sun projected to order 4 leaks around it.
#[test]
fn the_image_light_finds_a_small_sun() {
    let (image, sun, omega) = sky_with_sun();
    let expected = 1.0 + 499.0 * omega * sun.z / std::f64::consts::PI;
    let full = ImageLight::new(&image);
    let up = [(DVec3::ZERO, DVec3::Z)];
    let got = shade_unoccluded(&ReferenceLight::Image(&full), &up, 4096, 3)[0];
    let error = (got.rgb[0] - expected).abs();
    assert!(
        error < 4.0 * got.standard_error[0] && got.standard_error[0] < 0.03 * expected,
        "image light: {got:?} vs {expected}"
    );
    // Facing down, away from the sun: the lower half of a sky of radiance 1 gives 1.
    let down = shade_unoccluded(
        &ReferenceLight::Image(&full),
        &[(DVec3::ZERO, -DVec3::Z)],
        4096,
        4,
    )[0];
    assert!(
        (down.rgb[0] - 1.0).abs() < 4.0 * down.standard_error[0] + 1e-9,
        "{down:?}"
    );
    // A ball hides the sun: the full light loses the sun's share; the sun projected to
    // order 4 is a lobe wider than the ball, so part of it leaks around (the error only a
    // full-light reference measures).
    let (ball, _) = Mesh::uv_sphere(DVec3::ZERO, 0.3, 24, 48)
        .validate()
        .unwrap();
    let scene = ReferenceScene::new(&[(&ball, DMat4::from_translation(2.0 * sun))]);
    let hidden = scene.shade(&ReferenceLight::Image(&full), &up, 8192, 6)[0];
    let sun_share = expected - 1.0;
    assert!(
        hidden.rgb[0] < got.rgb[0] - 0.9 * sun_share,
        "sun not hidden: {hidden:?} vs open {got:?}"
    );
    let coeffs = image.project(4);
    let projected = ReferenceLight::Projected {
        order: 4,
        coeffs: &coeffs,
        sun: None,
    };
    let leaked = scene.shade(&projected, &up, 8192, 7)[0];
    let gap = leaked.rgb[0] - hidden.rgb[0];
    assert!(
        gap > 4.0 * (hidden.standard_error[0] + leaked.standard_error[0]),
        "projected {leaked:?} vs full {hidden:?}"
    );
}

/// The stated standard error is honest: over 40 independent seeds, the spread of the
/// estimates matches the mean stated error within a factor 1.6, for the stratified
/// (projected) and the importance-sampled (image) estimators, under a blocker.
#[test]
fn the_standard_error_matches_the_spread_over_seeds() {
    let (ball, _) = Mesh::uv_sphere(DVec3::ZERO, 0.5, 24, 48)
        .validate()
        .unwrap();
    let scene = ReferenceScene::new(&[(&ball, DMat4::from_translation(DVec3::new(0.4, 0.0, 1.2)))]);
    let (image, _, _) = sky_with_sun();
    let coeffs = image.project(4);
    let full = ImageLight::new(&image);
    let lights = [
        ReferenceLight::Projected {
            order: 4,
            coeffs: &coeffs,
            sun: None,
        },
        ReferenceLight::Image(&full),
    ];
    for light in &lights {
        let runs: Vec<_> = (0..40)
            .map(|seed| scene.shade(light, &[(DVec3::ZERO, DVec3::Z)], 1024, seed)[0])
            .collect();
        let mean = runs.iter().map(|r| r.rgb[0]).sum::<f64>() / runs.len() as f64;
        let spread = (runs.iter().map(|r| (r.rgb[0] - mean).powi(2)).sum::<f64>()
            / (runs.len() - 1) as f64)
            .sqrt();
        let stated = runs.iter().map(|r| r.standard_error[0]).sum::<f64>() / runs.len() as f64;
        let ratio = stated / spread;
        assert!(
            (1.0 / 1.6..=1.6).contains(&ratio),
            "stated {stated:.3e} vs spread {spread:.3e} (ratio {ratio:.2})"
        );
    }
}

/// A separated sun beside the SH light, traced as its image (a small bright disc):
/// `E max(0, n.s) / pi` where it is seen, nothing under a blocker.
#[test]
fn a_separated_sun_is_traced_beside_the_sh_light() {
    let (ball, _) = Mesh::uv_sphere(DVec3::new(0.0, 0.0, 2.0), 0.5, 16, 32)
        .validate()
        .unwrap();
    let scene = ReferenceScene::new(&[(&ball, DMat4::IDENTITY)]);
    let s = DVec3::new(0.0, 0.6, 0.8);
    // A disc of 3 degrees' radius and radiance 1000 (red; 0.5 and 0.25 of it in green, blue).
    let image = LatLongImage::from_fn(512, 256, |d| {
        if DVec3::from(d).dot(s) > 3f64.to_radians().cos() {
            [1000.0, 500.0, 250.0]
        } else {
            [0.0; 3]
        }
    });
    let irradiance: f64 = (0..image.pixels.len())
        .map(|k| image.pixels[k][0] as f64 * image.texel_solid_angle(k / image.width))
        .sum();
    let sun = ImageLight::new(&image);
    let dark = vec![[0.0; 3]; 4];
    let light = ReferenceLight::Projected {
        order: 2,
        coeffs: &dark,
        sun: Some(&sun),
    };
    // The first point sees the sun; the second has the ball between it and the sun.
    let shadowed = DVec3::new(0.0, 0.0, 2.0) - 2.5 * s;
    let out = scene.shade(
        &light,
        &[(DVec3::ZERO, DVec3::Z), (shadowed, DVec3::Z)],
        1024,
        3,
    );
    let lit = irradiance * 0.8 / std::f64::consts::PI;
    assert!(
        (out[0].rgb[0] - lit).abs() < 0.01 * lit,
        "{:?} against {lit}",
        out[0]
    );
    assert!(
        (out[0].rgb[1] - 0.5 * lit).abs() < 0.01 * lit,
        "{:?}",
        out[0]
    );
    assert_eq!(out[1].rgb, [0.0; 3], "{:?}", out[1]);
}
