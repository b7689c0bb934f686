//! Mesh validation, queries, and fitting on analytic shapes (and the bunny when present).

use glam::DVec3;
use sphere_fit::{fit, quality, FitParams, Mesh, Method, Sphere, SurfaceQuery};
use std::path::Path;

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sphere-fit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn closed_shapes_validate_cleanly_with_outward_winding() {
    for (name, mesh) in [
        ("sphere", Mesh::uv_sphere(DVec3::ZERO, 1.0, 16, 32)),
        ("box", Mesh::cuboid(DVec3::new(1.0, 0.5, 0.25))),
        ("capsule", Mesh::capsule(0.5, 2.0, 16, 32)),
        ("torus", Mesh::torus(1.0, 0.3, 24, 48)),
    ] {
        let (mesh, report) = mesh.validate().unwrap();
        assert_eq!(report.warnings(), Vec::<String>::new(), "{name}");
        assert!(mesh.signed_volume() > 0.0, "{name}: inward winding");
    }
    let (cube, _) = Mesh::cuboid(DVec3::ONE).validate().unwrap();
    assert!((cube.signed_volume() - 8.0).abs() < 1e-12);
}

#[test]
fn bad_meshes_are_reported_or_rejected() {
    // Non-finite vertex: an error naming the file.
    let nan = write("nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n");
    let err = Mesh::load_obj(&nan).unwrap_err().to_string();
    assert!(
        err.contains("nan.obj") && err.contains("not finite"),
        "{err}"
    );
    // Garbage and missing files: errors, not panics.
    assert!(Mesh::load_obj(&write("garbage.obj", "v 1 2\nf 1 2 3 4 5\n")).is_err());
    assert!(Mesh::load_obj(Path::new("/nonexistent/mesh.obj")).is_err());
    assert!(Mesh::load_obj(&write("empty.obj", "# nothing\n")).is_err());
    let huge = Mesh::load_obj(&write(
        "huge.obj",
        "v 0 0 0\nv 1e20 0 0\nv 0 1 0\nf 1 2 3\n",
    ))
    .unwrap_err();
    assert!(huge.to_string().contains("beyond"), "{huge}");
    // An open mesh with a degenerate and a flipped triangle: warnings, fitting can go on.
    let mut open = Mesh::uv_sphere(DVec3::ZERO, 1.0, 8, 16);
    open.triangles.truncate(open.triangles.len() - 16);
    open.triangles.push([0, 0, 1]);
    open.triangles[5].swap(1, 2);
    let (_, report) = open.validate().unwrap();
    assert_eq!(report.degenerate_triangles, 1);
    assert!(
        report.boundary_edges > 0 && report.inconsistent_edges > 0,
        "{report:?}"
    );
}

/// Each kind of edge problem counted exactly: a closed box, a grid's rim, a flipped
/// triangle's three edges, a fin on an edge (one edge of three uses, two open ones), and a
/// seam vertex duplicated (welded back: still closed).
#[test]
fn validation_counts_each_edge_exactly() {
    use sphere_fit::MeshReport;
    let report = |mesh: Mesh| mesh.validate().unwrap().1;
    let closed = Mesh::cuboid(DVec3::new(1.0, 2.0, 3.0));
    assert_eq!(report(closed.clone()), MeshReport::default());
    let grid = Mesh::grid_plane(1.0, 1.0, 6, 5);
    assert_eq!(report(grid).boundary_edges, 2 * (6 + 5));
    let mut flipped = closed.clone();
    flipped.triangles[4].swap(0, 1);
    let flipped = report(flipped);
    assert_eq!((flipped.inconsistent_edges, flipped.boundary_edges), (3, 0));
    let mut fin = closed.clone();
    let [a, b, _] = fin.triangles[0];
    fin.positions.push(DVec3::new(5.0, 5.0, 5.0));
    fin.triangles.push([a, b, fin.positions.len() as u32 - 1]);
    let fin = report(fin);
    assert_eq!(
        (fin.non_manifold_edges, fin.boundary_edges),
        (1, 2),
        "{fin:?}"
    );
    let mut seam = closed;
    seam.positions.push(seam.positions[0]);
    for t in seam.triangles.iter_mut().take(3) {
        for i in t.iter_mut().filter(|i| **i == 0) {
            *i = 8;
        }
    }
    assert_eq!(report(seam), MeshReport::default());
}

#[test]
fn winding_numbers_and_distances() {
    let (mesh, _) = Mesh::uv_sphere(DVec3::ZERO, 1.0, 24, 48)
        .validate()
        .unwrap();
    let query = SurfaceQuery::new(&mesh);
    assert!((query.winding_number_exact(DVec3::ZERO) - 1.0).abs() < 1e-9);
    assert!(query.winding_number_exact(DVec3::new(3.0, 0.0, 0.0)).abs() < 1e-9);
    let center = query.winding_number(DVec3::ZERO);
    assert!(
        (center - 1.0).abs() < 0.02,
        "fast winding number at the center: {center}"
    );
    // The fast winding number agrees with the exact sum near and far from the surface.
    let mut rng = sh_core::sampling::SplitMix64::new(5);
    for _ in 0..200 {
        let p = DVec3::new(
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
        );
        let (fast, exact) = (query.winding_number(p), query.winding_number_exact(p));
        assert!((fast - exact).abs() < 0.02, "{p:?}: {fast} vs {exact}");
        // Distance to a tessellated unit sphere: within its chord error of |1 - |p||.
        assert!(
            (query.distance(p) - (1.0 - p.length()).abs()).abs() < 0.01,
            "{p:?}"
        );
    }
    // Half a sphere (open): the center sees half the solid angle.
    let mut half = mesh.clone();
    half.triangles
        .retain(|t| t.iter().all(|&i| half.positions[i as usize].z >= -1e-9));
    let half_query = SurfaceQuery::new(&half);
    let w = half_query.winding_number_exact(DVec3::ZERO);
    assert!((w - 0.5).abs() < 0.05, "{w}");
}

#[test]
fn a_sphere_fits_to_one_sphere() {
    let (mesh, _) = Mesh::uv_sphere(DVec3::new(1.0, -2.0, 0.5), 1.5, 24, 48)
        .validate()
        .unwrap();
    // The grid cell is 3.6 * 1.2 / 80 = 0.054: medial centers sit on a sample (within about
    // two cells of the true center), the variational refinement moves to within a cell.
    for (method, tolerance) in [(Method::Medial, 0.11), (Method::Variational, 0.055)] {
        let spheres = fit(&mesh, 1, method, FitParams::default()).unwrap();
        let s = spheres[0];
        let off = (s.center - DVec3::new(1.0, -2.0, 0.5)).length();
        println!("{method:?}: center off by {off:.4}, radius {:.4}", s.radius);
        assert!(off < tolerance, "{method:?}: {s:?}");
        assert!((s.radius - 1.5).abs() < tolerance, "{method:?}: {s:?}");
    }
}

/// Outside plus uncovered volume, as fractions of the mesh volume, on analytic shapes.
#[test]
fn analytic_shapes_fit_within_stated_bounds() {
    let cases = [
        ("capsule", Mesh::capsule(0.5, 2.0, 16, 32), 8, 0.10),
        ("box", Mesh::cuboid(DVec3::new(1.0, 0.5, 0.25)), 16, 0.35),
        ("torus", Mesh::torus(1.0, 0.3, 24, 48), 16, 0.25),
    ];
    for (name, mesh, count, bound) in cases {
        let (mesh, _) = mesh.validate().unwrap();
        let query = SurfaceQuery::new(&mesh);
        let medial = fit(&mesh, count, Method::Medial, FitParams::default()).unwrap();
        let variational = fit(&mesh, count, Method::Variational, FitParams::default()).unwrap();
        assert_eq!((medial.len(), variational.len()), (count, count));
        let qm = quality(&mesh, &query, &medial, 200_000, 3);
        let qv = quality(&mesh, &query, &variational, 200_000, 3);
        println!("{name}: medial {qm:?}\n{name}: variational {qv:?}");
        assert!(qv.outside + qv.uncovered < bound, "{name}: {qv:?}");
        assert!(
            qv.outside <= qm.outside + 3.0 * qm.standard_error,
            "{name}: {qv:?} vs {qm:?}"
        );
        assert!(
            qv.uncovered <= qm.uncovered + 3.0 * qm.standard_error,
            "{name}: {qv:?} vs {qm:?}"
        );
    }
}

/// The shipped bunny at N = 32.
#[test]
fn bunny_at_32_spheres() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/meshes/bunny.obj");
    let mesh = Mesh::load_obj(&path).unwrap().0;
    let query = SurfaceQuery::new(&mesh);
    let medial = fit(&mesh, 32, Method::Medial, FitParams::default()).unwrap();
    let variational = fit(&mesh, 32, Method::Variational, FitParams::default()).unwrap();
    let qm = quality(&mesh, &query, &medial, 200_000, 4);
    let qv = quality(&mesh, &query, &variational, 200_000, 4);
    assert!(qv.outside + qv.uncovered < 0.15, "{qv:?}");
    assert!(
        qv.outside < qm.outside,
        "variational {qv:?} vs medial {qm:?}"
    );
    assert!(
        qv.uncovered <= qm.uncovered + 3.0 * qm.standard_error,
        "{qv:?} vs {qm:?}"
    );
}

#[test]
fn sphere_tree_bounds_every_child() {
    let (mesh, _) = Mesh::torus(1.0, 0.3, 24, 48).validate().unwrap();
    let spheres = fit(&mesh, 16, Method::Variational, FitParams::default()).unwrap();
    let tree = sphere_fit::SphereTree::build(&spheres);
    assert_eq!(tree.nodes.len(), 2 * 16 - 1);
    assert_eq!(tree.nodes.iter().filter(|n| n.leaf.is_some()).count(), 16);
    for node in &tree.nodes {
        if let Some([a, b]) = node.children {
            for child in [a, b] {
                let c = &tree.nodes[child].sphere;
                let reach = (c.center - node.sphere.center).length() + c.radius;
                assert!(
                    reach <= node.sphere.radius * (1.0 + 1e-12),
                    "{node:?} does not bound {c:?}"
                );
            }
        }
    }
    let root = tree.root().unwrap().sphere;
    assert!(spheres
        .iter()
        .all(|s| (s.center - root.center).length() + s.radius <= root.radius * (1.0 + 1e-12)));
}

#[test]
fn spheres_follow_their_bones() {
    // A capsule along z with two bones: the lower half on bone 0, the upper on bone 1,
    // blended in the middle.
    let (mesh, _) = Mesh::capsule(0.4, 2.0, 16, 32).validate().unwrap();
    let weights: Vec<Vec<(u32, f64)>> = mesh
        .positions
        .iter()
        .map(|p| {
            let t = ((p.z + 0.5) / 1.0).clamp(0.0, 1.0);
            vec![(0, 1.0 - t), (1, t)]
        })
        .collect();
    let spheres = fit(&mesh, 8, Method::Variational, FitParams::default()).unwrap();
    let bindings = sphere_fit::bind(&mesh, &weights, &spheres).unwrap();
    for (s, b) in spheres.iter().zip(&bindings) {
        let total: f64 = b.bones.iter().map(|(_, w)| w).sum();
        assert!((total - 1.0).abs() < 1e-12);
        let top = b
            .bones
            .iter()
            .find(|(bone, _)| *bone == 1)
            .map_or(0.0, |(_, w)| *w);
        if s.center.z > 1.0 {
            assert!(top > 0.9, "{s:?} {b:?}");
        }
        if s.center.z < -1.0 {
            assert!(top < 0.1, "{s:?} {b:?}");
        }
    }
    // Move bone 1 up by 1: top spheres follow, bottom ones stay.
    let bones = [
        glam::DMat4::IDENTITY,
        glam::DMat4::from_translation(DVec3::Z),
    ];
    let posed = sphere_fit::pose(&spheres, &bindings, &bones);
    for (rest, moved) in spheres.iter().zip(&posed) {
        let lift = moved.center.z - rest.center.z;
        if rest.center.z > 1.0 {
            assert!(lift > 0.9, "{rest:?} -> {moved:?}");
        }
        if rest.center.z < -1.0 {
            assert!(lift < 0.1, "{rest:?} -> {moved:?}");
        }
        assert!((moved.radius - rest.radius).abs() < 1e-12);
    }
    assert!(sphere_fit::bind(&mesh, &weights[1..], &spheres).is_err());
}

/// Property: OBJ text assembled from random fragments loads or fails with an error, never a
/// panic, and whatever loads has only finite positions and valid indices.
#[test]
fn random_obj_text_never_panics() {
    let fragments = [
        "v 0 0 0\n",
        "v 1 0 0\n",
        "v 0 1 0\n",
        "v 1e308 1e308 0\n",
        "v nan 0 0\n",
        "v inf 1 2\n",
        "v 1 2\n",
        "f 1 2 3\n",
        "f 1 2 3 4\n",
        "f 3 2 1\n",
        "f 1 1 1\n",
        "f -1 -2 -3\n",
        "f 0 1 2\n",
        "f 99 1 2\n",
        "f 1/1/1 2/2/2 3/3/3\n",
        "vt 0 0\n",
        "vn 0 0 1\n",
        "o thing\n",
        "g\n",
        "# c\n",
        "mtllib none.mtl\n",
        "usemtl x\n",
        "garbage\n",
        "f\n",
        "v\n",
        "\n",
    ];
    let dir = std::env::temp_dir().join(format!("sphere-fit-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut rng = sh_core::sampling::SplitMix64::new(17);
    for case in 0..300 {
        let text: String = (0..(rng.next_u64() % 12))
            .map(|_| fragments[(rng.next_u64() % fragments.len() as u64) as usize])
            .collect();
        let path = dir.join(format!("case{case}.obj"));
        std::fs::write(&path, &text).unwrap();
        let loaded = std::panic::catch_unwind(|| Mesh::load_obj(&path));
        let result = loaded.unwrap_or_else(|_| panic!("load_obj panicked on:\n{text}"));
        if let Ok((mesh, _)) = result {
            assert!(
                mesh.positions.iter().all(|p| p.abs().max_element() <= 1e15),
                "{text}"
            );
            let n = mesh.positions.len() as u32;
            assert!(mesh.triangles.iter().flatten().all(|&i| i < n), "{text}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn flat_and_convex_meshes_cannot_shadow_themselves() {
    assert!(Mesh::grid_plane(2.0, 1.0, 4, 3).cannot_shadow_itself());
    assert!(Mesh::cuboid(DVec3::new(0.5, 0.2, 0.1)).cannot_shadow_itself());
    assert!(Mesh::uv_sphere(DVec3::ZERO, 1.0, 8, 12).cannot_shadow_itself());
    assert!(!Mesh::torus(1.0, 0.25, 16, 8).cannot_shadow_itself());
    let mut inward = Mesh::cuboid(DVec3::ONE);
    inward.flip();
    assert!(!inward.cannot_shadow_itself());
}

/// Surface coverage sees what volumes cannot: a sphere on its own mesh covers the whole
/// surface; one of half the radius leaves all of it beyond 5% of the diagonal (the gap is
/// half the radius, 14% of the diagonal), and the two-sided Hausdorff distance says so.
#[test]
fn surface_coverage_measures_the_gap_to_the_surface() {
    let (mesh, _) = Mesh::uv_sphere(DVec3::ZERO, 1.0, 32, 64)
        .validate()
        .unwrap();
    let query = SurfaceQuery::new(&mesh);
    let whole = [Sphere {
        center: DVec3::ZERO,
        radius: 1.0,
    }];
    let q = quality(&mesh, &query, &whole, 20_000, 1);
    assert_eq!(q.surface_within, [1.0; 3], "{q:?}");
    assert!(q.hausdorff_two_sided < 0.01, "{q:?}");
    let half = [Sphere {
        center: DVec3::ZERO,
        radius: 0.5,
    }];
    let q = quality(&mesh, &query, &half, 20_000, 1);
    assert_eq!(q.surface_within, [0.0; 3], "{q:?}");
    let gap = 0.5 / (2.0 * 3f64.sqrt());
    assert!((q.hausdorff_two_sided - gap).abs() < 0.01, "{q:?} vs {gap}");
}

/// The coverage method gives thin parts spheres of their own: on the bunny (ears) at N = 32
/// and a (2, 3) torus knot tube at N = 64, at least 95% of the surface lies within 2% of the
/// diagonal from the spheres (measured 0.968 and 0.999), where the variational fit leaves
/// 0.861 and 0.964; with the relocation of spheres after its descent it puts about as much
/// volume outside the bunny as the variational fit (measured 0.0072 against 0.0071 here, 0.011
/// before the relocation), and leaves 0.101 uncovered inside (0.098; the refinement's allowance
/// is 0.10).
#[test]
fn the_coverage_method_covers_thin_parts() {
    let bunny =
        Mesh::load_obj(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/meshes/bunny.obj"))
            .unwrap()
            .0;
    let knot = Mesh::trefoil(0.25, 16, 256).validate().unwrap().0;
    for (name, mesh, count) in [("bunny", bunny, 32), ("torus knot", knot, 64)] {
        let query = SurfaceQuery::new(&mesh);
        let covering = fit(&mesh, count, Method::Coverage, FitParams::default()).unwrap();
        let variational = fit(&mesh, count, Method::Variational, FitParams::default()).unwrap();
        assert_eq!(covering.len(), count);
        let qc = quality(&mesh, &query, &covering, 100_000, 5);
        let qv = quality(&mesh, &query, &variational, 100_000, 5);
        println!("{name}: coverage {qc:?}\n{name}: variational {qv:?}");
        assert!(qc.surface_within[1] >= 0.95, "{name}: {qc:?}");
        assert!(
            qc.surface_within[1] > qv.surface_within[1],
            "{name}: {qc:?} vs {qv:?}"
        );
        assert!(qc.hausdorff_two_sided < qv.hausdorff_two_sided, "{name}");
        if name == "bunny" {
            // Finer sampling (standard error about 0.001): 0.011 before the relocation.
            let fine = quality(&mesh, &query, &covering, 400_000, 6);
            assert!(fine.outside < 0.009, "{name}: {fine:?}");
        }
    }
}

/// The coverage method's relocation tries spheres in parallel batches; the spheres it keeps
/// are the same on one thread as on three.
#[test]
fn the_coverage_fit_does_not_depend_on_the_threads() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/meshes/bunny.obj");
    let mesh = Mesh::load_obj(&path).unwrap().0;
    let params = FitParams {
        resolution: 40,
        ..FitParams::default()
    };
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| fit(&mesh, 12, Method::Coverage, params).unwrap())
    };
    assert_eq!(on(1), on(3));
}
