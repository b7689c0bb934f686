//! Object occlusion and source radiance fields on shells: against direct ray-traced projections, interpolation error, file round trips.

use field_bake::oof::{direct_ocv, interpolation_error, OofParams, ShellField};
use field_bake::rays::{fibonacci_sphere, RayScene};
use field_bake::BakeFile;
use glam::DVec3;
use sphere_fit::Mesh;

fn boxy() -> Mesh {
    Mesh::cuboid(DVec3::new(1.0, 0.6, 0.3))
        .validate()
        .unwrap()
        .0
}

#[test]
fn lookup_at_grid_points_returns_the_samples_and_far_away_is_unblocked() {
    let mesh = boxy();
    let params = OofParams {
        shells: 4,
        face: 4,
        rays: 256,
        ..OofParams::default()
    };
    let (field, stats) = ShellField::bake(&mesh, 3, params);
    assert_eq!(stats.rays, 4 * 6 * 16 * 256);
    assert_eq!(field.memory(), 4 * 6 * 16 * 9 * 4);
    // A texel center of the +Z face (i = j = 1 of 4) on the second shell.
    let s = -1.0 + 1.5 * 2.0 / 4.0;
    let dir = DVec3::new(s, -s, 1.0).normalize();
    let p = field.center + field.shell_radii[1] * dir;
    let texel = ((6 + 4) * 4 + 1) * 4 + 1;
    let stored: Vec<f64> = field.ocv[texel * 9..texel * 9 + 9]
        .iter()
        .map(|&v| v as f64)
        .collect();
    let looked = field.lookup(p);
    assert!(
        looked
            .iter()
            .zip(&stored)
            .all(|(a, b)| (a - b).abs() < 1e-9),
        "{looked:?} vs {stored:?}"
    );
    // Beyond the outermost shell the box covers a tiny cap: close to the constant 1.
    let far = field.lookup(field.center + DVec3::new(0.0, 0.0, 100.0));
    assert!(
        (far[0] - (4.0 * std::f64::consts::PI).sqrt()).abs() < 0.02,
        "{far:?}"
    );
}

#[test]
fn interpolation_matches_direct_ray_casts_and_improves_when_refined() {
    let mesh = boxy();
    let coarse = OofParams {
        shells: 6,
        face: 4,
        rays: 512,
        ..OofParams::default()
    };
    let fine = OofParams {
        shells: 12,
        face: 8,
        rays: 512,
        ..OofParams::default()
    };
    let (coarse_field, _) = ShellField::bake(&mesh, 4, coarse);
    let (fine_field, _) = ShellField::bake(&mesh, 4, fine);
    let coarse_error = interpolation_error(&coarse_field, &mesh, 200, 512, 7);
    let fine_error = interpolation_error(&fine_field, &mesh, 200, 512, 7);
    println!("RMS L2 interpolation error: coarse {coarse_error:.4}, fine {fine_error:.4}");
    assert!(fine_error < 0.1, "{fine_error}");
    assert!(
        fine_error < 0.6 * coarse_error,
        "{coarse_error} -> {fine_error}"
    );
}

#[test]
fn fields_round_trip_through_files_and_bad_dimensions_are_rejected() {
    let mesh = boxy();
    let (field, _) = ShellField::bake(
        &mesh,
        2,
        OofParams {
            shells: 3,
            face: 2,
            rays: 64,
            ..OofParams::default()
        },
    );
    let file = field.to_file(42, 0.1, false);
    let back = ShellField::from_file(&BakeFile::from_bytes(&file.to_bytes()).unwrap()).unwrap();
    assert_eq!(back.ocv, field.ocv);
    assert_eq!(back.shell_radii, field.shell_radii);
    // f16 storage: half the bytes, values to about 1e-3 relative.
    let compact = field.to_file(42, 0.1, true);
    assert!(compact.to_bytes().len() < file.to_bytes().len() * 6 / 10);
    let small = ShellField::from_file(&BakeFile::from_bytes(&compact.to_bytes()).unwrap()).unwrap();
    for (a, b) in small.ocv.iter().zip(&field.ocv) {
        assert!((a - b).abs() <= 2e-3 * b.abs().max(1.0), "{a} vs {b}");
    }
    let mut wrong = file.clone();
    wrong.dims[1] = 3;
    assert!(ShellField::from_file(&wrong).is_err());
    // And the direct OCV of an empty view is the constant 1.
    let scene = RayScene::new(&mesh);
    let free = direct_ocv(&scene, 2, DVec3::new(0.0, 0.0, 1e6), &fibonacci_sphere(128));
    assert!((free[0] - (4.0 * std::f64::consts::PI).sqrt()).abs() < 1e-9);
}

/// A spherical light of radius 0.5 seen from off-grid points: the stored per-unit field is the
/// closed-form cap toward the light (tessellation and interpolation bound the difference).
#[test]
fn radiance_field_of_a_sphere_light_matches_the_cap() {
    let (light, _) = Mesh::uv_sphere(DVec3::ZERO, 0.5, 24, 48)
        .validate()
        .unwrap();
    let params = OofParams {
        shells: 16,
        face: 12,
        rays: 2048,
        ..OofParams::default()
    };
    let (field, _) = ShellField::bake_radiance(&light, 3, params, [2.0, 1.0, 0.5]);
    assert_eq!(field.kind, field_bake::Kind::RadianceField);
    let mut rng = sh_core::sampling::SplitMix64::new(3);
    for _ in 0..20 {
        let d = DVec3::from_array(rng.direction());
        let distance = rng.range(0.8, 3.5);
        let p = d * distance;
        let ours = field.lookup(p);
        let zonal = sh_core::zonal::cap_indicator(3, (0.5f64 / distance).asin());
        let mut exact = vec![0.0; 9];
        sh_core::zonal::rotate_zonal_to(3, &zonal, (-d).to_array(), &mut exact);
        let err = ours
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        assert!(
            err < 0.05,
            "distance {distance}: {err}: {ours:?} vs {exact:?}"
        );
    }
    let file = field.to_file(1, 0.0, false);
    let back = ShellField::from_file(&BakeFile::from_bytes(&file.to_bytes()).unwrap()).unwrap();
    assert_eq!(back.radiance, [2.0, 1.0, 0.5]);
    assert_eq!(back.kind, field_bake::Kind::RadianceField);
}
