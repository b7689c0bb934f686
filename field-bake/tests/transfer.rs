//! PRT transfer baking: unshadowed transfer against its closed form, shadowed transfer, interreflection.

use field_bake::transfer::{bake_transfer, unshadowed_closed_form, TransferKind};
use glam::DVec3;
use sphere_fit::Mesh;
use std::f64::consts::PI;

fn l2(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn unshadowed_transfer_equals_the_cosine_lobe_projection() {
    let (mesh, _) = Mesh::uv_sphere(DVec3::ZERO, 1.0, 12, 24)
        .validate()
        .unwrap();
    for order in [2, 4, 6] {
        let bake = bake_transfer(&mesh, order, TransferKind::Unshadowed, 4096, 1);
        let n = order * order;
        for (v, normal) in bake.normals.iter().enumerate() {
            let exact = unshadowed_closed_form(order, *normal);
            let err = l2(&bake.transfer[v * n..(v + 1) * n], &exact);
            assert!(err < 5e-3, "order {order}, vertex {v}: {err}");
        }
        assert!(
            bake.error_estimate < 3e-3,
            "order {order}: {}",
            bake.error_estimate
        );
        assert_eq!(bake.rays, 0);
    }
}

#[test]
fn error_estimate_shrinks_with_more_directions() {
    let (mesh, _) = Mesh::uv_sphere(DVec3::ZERO, 1.0, 6, 12).validate().unwrap();
    let coarse = bake_transfer(&mesh, 4, TransferKind::Unshadowed, 256, 1).error_estimate;
    let fine = bake_transfer(&mesh, 4, TransferKind::Unshadowed, 4096, 1).error_estimate;
    assert!(fine < coarse / 4.0, "{coarse} -> {fine}");
}

/// A plane with a vertex at the origin under a sphere of radius r at height h: the shadowed
/// transfer at that vertex is the unshadowed lobe minus the cosine-weighted cap,
/// `(1/pi) 2 pi K_l integral_{cos a}^1 P_l(t) t dt` per band (exact by Gauss-Legendre).
#[test]
fn shadowed_transfer_on_a_plane_under_a_sphere_matches_the_cap() {
    let (r, h) = (0.5, 2.0);
    let mut mesh = Mesh::uv_sphere(DVec3::new(0.0, 0.0, h), r, 48, 96);
    // A square of side 20 around the origin, facing +z, with a vertex at the origin.
    let base = mesh.positions.len() as u32;
    mesh.positions.extend([
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(10.0, -10.0, 0.0),
        DVec3::new(10.0, 10.0, 0.0),
        DVec3::new(-10.0, 10.0, 0.0),
        DVec3::new(-10.0, -10.0, 0.0),
    ]);
    for k in 0..4u32 {
        mesh.triangles
            .push([base, base + 1 + k, base + 1 + (k + 1) % 4]);
    }
    let (mesh, _) = mesh.validate().unwrap();
    let order = 4;
    let bake = bake_transfer(&mesh, order, TransferKind::Shadowed, 16384, 2);
    let origin = mesh
        .positions
        .iter()
        .position(|p| *p == DVec3::ZERO)
        .unwrap();
    assert!((mesh.vertex_normals()[origin] - DVec3::Z).length() < 1e-12);
    let ours = &bake.transfer[origin * 16..origin * 16 + 16];
    let cos_a = (1.0 - (r / h) * (r / h)).sqrt();
    let (nodes, weights) = sh_core::quadrature::gauss_legendre(16);
    let mut expected = unshadowed_closed_form(order, DVec3::Z);
    for l in 0..order {
        let mut integral = 0.0;
        for (t, w) in nodes.iter().zip(&weights) {
            let z = cos_a + (1.0 - cos_a) * (t + 1.0) / 2.0;
            let mut y = vec![0.0; 16];
            sh_core::eval(order, [(1.0 - z * z).sqrt(), 0.0, z], &mut y);
            integral += w * (1.0 - cos_a) / 2.0 * y[l * (l + 1)] * z;
        }
        expected[l * (l + 1)] -= 2.0 * PI * integral / PI;
    }
    let err = l2(ours, &expected);
    assert!(err < 5e-3, "{err}: {ours:?} vs {expected:?}");
    assert!(bake.rays > 0);
}

/// A floor (facing +z, with a vertex at (1, 0, 0)) meeting a wall (facing +x) at x = 0.
fn corner() -> Mesh {
    let mut mesh = Mesh::default();
    mesh.positions.extend([
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.0, -4.0, 0.0),
        DVec3::new(4.0, -4.0, 0.0),
        DVec3::new(4.0, 4.0, 0.0),
        DVec3::new(0.0, 4.0, 0.0),
    ]);
    for k in 1..=4u32 {
        mesh.triangles.push([0, k, k % 4 + 1]);
    }
    mesh.positions.extend([
        DVec3::new(0.0, -4.0, 0.0),
        DVec3::new(0.0, 4.0, 0.0),
        DVec3::new(0.0, 4.0, 4.0),
        DVec3::new(0.0, -4.0, 4.0),
    ]);
    mesh.triangles.push([5, 6, 7]);
    mesh.triangles.push([5, 7, 8]);
    mesh.validate().unwrap().0
}

#[test]
fn interreflection_adds_bounded_energy_bounce_by_bounce() {
    let mesh = corner();
    let order = 3;
    let shadowed = bake_transfer(&mesh, order, TransferKind::Shadowed, 4096, 3);
    let none = bake_transfer(
        &mesh,
        order,
        TransferKind::Interreflected {
            bounces: 0,
            albedo: 0.8,
        },
        4096,
        3,
    );
    assert_eq!(
        shadowed.transfer, none.transfer,
        "zero bounces is the shadowed transfer"
    );
    let black = bake_transfer(
        &mesh,
        order,
        TransferKind::Interreflected {
            bounces: 3,
            albedo: 0.0,
        },
        4096,
        3,
    );
    assert_eq!(
        shadowed.transfer, black.transfer,
        "albedo 0 reflects nothing"
    );
    let unshadowed = bake_transfer(&mesh, order, TransferKind::Unshadowed, 4096, 3);
    let dc = |b: &field_bake::transfer::TransferBake| b.transfer[0];
    let mut last = dc(&shadowed);
    for bounces in 1..=3 {
        let bake = bake_transfer(
            &mesh,
            order,
            TransferKind::Interreflected {
                bounces,
                albedo: 0.8,
            },
            4096,
            3,
        );
        assert!(
            dc(&bake) > last,
            "bounce {bounces}: {} <= {last}",
            dc(&bake)
        );
        assert!(
            dc(&bake) < dc(&unshadowed),
            "bounce {bounces}: more than the unshadowed lobe"
        );
        last = dc(&bake);
    }
    // The wall blocks a quarter-ish of the floor vertex's sky: the first bounce brings back
    // some of it (the wall is lit by the same sky).
    assert!(last - dc(&shadowed) > 0.01 * dc(&unshadowed));
}
