//! The ray-traced reference shading of posed scenes against closed forms and baked transfer.

use field_bake::reference::ReferenceScene;
use field_bake::transfer::{bake_transfer, TransferKind};
use glam::{DMat4, DVec3};
use sphere_fit::Mesh;

#[test]
fn an_open_sky_of_constant_radiance_shades_to_that_radiance() {
    let (plane, _) = Mesh::cuboid(DVec3::new(1.0, 1.0, 0.01)).validate().unwrap();
    let scene =
        ReferenceScene::new(&[(&plane, DMat4::from_translation(DVec3::new(0.0, 0.0, -5.0)))]);
    let mut light = vec![[0.0; 3]; 9];
    light[0] = [2.0, 1.0, 0.5].map(|v| v * (4.0 * std::f64::consts::PI).sqrt());
    let out = scene.shade(3, &light, &[(DVec3::ZERO, DVec3::Z)], 8192, 1);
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
    let shading = reference.shade(order, &light, &[(DVec3::ZERO, DVec3::Z)], 16384, 2)[0];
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
