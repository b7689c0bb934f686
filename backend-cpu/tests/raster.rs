//! The reference rasterizer's rules: pixel centers, the top-left fill rule, clipping, depth and perspective-correct attributes.

use backend_cpu::raster::{draw, Frame};

/// Screen pixel (i, j) center in NDC for a `w x h` frame.
fn ndc(i: usize, j: usize, w: usize, h: usize) -> (f32, f32) {
    (
        (i as f32 + 0.5) / w as f32 * 2.0 - 1.0,
        1.0 - (j as f32 + 0.5) / h as f32 * 2.0,
    )
}

/// Triangles sharing edges (a fan over a polygon whose edges pass exactly through pixel
/// centers) cover every pixel inside exactly once: the top-left rule.
#[test]
fn shared_edges_cover_each_pixel_exactly_once() {
    let (w, h) = (32, 32);
    // NDC corners at pixel centers, plus a center vertex: edges run through pixel centers.
    let p = |i: usize, j: usize| {
        let (x, y) = ndc(i, j, w, h);
        [x, y, 0.5, 1.0]
    };
    let clip = vec![p(4, 4), p(27, 4), p(27, 27), p(4, 27), p(15, 15), p(20, 4)];
    let colors = vec![[1.0; 3]; clip.len()];
    let fans: Vec<[u32; 3]> = vec![[4, 0, 5], [4, 5, 1], [4, 1, 2], [4, 2, 3], [4, 3, 0]];
    let mut coverage = vec![0u32; w * h];
    for t in &fans {
        let mut frame = Frame::new(w, h, [0.0; 3]);
        draw(&mut frame, &clip, &colors, &[*t]);
        for (c, px) in coverage.iter_mut().zip(&frame.color) {
            *c += u32::from(px[0] > 0.0);
        }
    }
    for j in 0..h {
        for i in 0..w {
            let inside_half_open = (4..27).contains(&i) && (4..27).contains(&j);
            let expected = u32::from(inside_half_open);
            assert_eq!(coverage[j * w + i], expected, "pixel ({i}, {j})");
        }
    }
}

/// An attribute linear in world space comes out exact under perspective.
#[test]
fn attributes_are_perspective_correct() {
    let (w, h) = (64, 48);
    // World points (X, Y, W) with clip = (X, Y, 0.5 W, W); attribute = world X.
    let world = [[-2.0f32, -1.5, 2.0], [3.0, -1.0, 6.0], [0.5, 2.5, 3.0]];
    let clip: Vec<[f32; 4]> = world
        .iter()
        .map(|p| [p[0], p[1], 0.5 * p[2], p[2]])
        .collect();
    let colors: Vec<[f32; 3]> = world.iter().map(|p| [p[0], p[1], p[2]]).collect();
    let mut frame = Frame::new(w, h, [f32::NAN; 3]);
    draw(&mut frame, &clip, &colors, &[[0, 1, 2]]);
    // Plane through the world points: n . P = c.
    let sub = |a: [f32; 3], b: [f32; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let (u, v) = (sub(world[1], world[0]), sub(world[2], world[0]));
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let c = n[0] * world[0][0] + n[1] * world[0][1] + n[2] * world[0][2];
    let mut checked = 0;
    for j in 0..h {
        for i in 0..w {
            let px = frame.color[j * w + i];
            if px[0].is_nan() {
                continue;
            }
            let (nx, ny) = ndc(i, j, w, h);
            let depth = c / (n[0] * nx + n[1] * ny + n[2]);
            let expected = [nx * depth, ny * depth, depth];
            for k in 0..3 {
                assert!(
                    (px[k] - expected[k]).abs() < 2e-3 * expected[k].abs().max(1.0),
                    "({i}, {j}): {px:?} vs {expected:?}"
                );
            }
            assert!((frame.depth[j * w + i] - 0.5).abs() < 1e-6);
            checked += 1;
        }
    }
    assert!(checked > 200, "{checked} pixels covered");
}

#[test]
fn nearer_triangles_win_whatever_the_order_and_the_near_plane_clips() {
    let (w, h) = (16, 16);
    let quad = |z: f32| {
        vec![
            [-1.0, -1.0, z, 1.0],
            [3.0, -1.0, z, 1.0],
            [-1.0, 3.0, z, 1.0],
        ]
    };
    let mut clip = quad(0.7);
    clip.extend(quad(0.3));
    let colors = vec![
        [1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    for triangles in [vec![[0, 1, 2], [3, 4, 5]], vec![[3, 4, 5], [0, 1, 2]]] {
        let mut frame = Frame::new(w, h, [0.0; 3]);
        draw(&mut frame, &clip, &colors, &triangles);
        assert!(
            frame.color.iter().all(|c| *c == [0.0, 1.0, 0.0]),
            "the z = 0.3 triangle covers the screen"
        );
        assert!(frame.depth.iter().all(|d| (*d - 0.3).abs() < 1e-6));
    }
    // A triangle entirely behind the near plane draws nothing; one crossing it is clipped.
    let behind = vec![
        [-1.0, -1.0, -0.5, 1.0],
        [1.0, -1.0, -0.5, 1.0],
        [0.0, 1.0, -0.5, 1.0],
    ];
    let mut frame = Frame::new(w, h, [0.0; 3]);
    draw(&mut frame, &behind, &[[1.0; 3]; 3], &[[0, 1, 2]]);
    assert!(frame.color.iter().all(|c| *c == [0.0; 3]));
    let crossing = vec![
        [-1.0, -1.0, -0.5, 1.0],
        [1.0, -1.0, 0.5, 1.0],
        [-1.0, 1.0, 0.5, 1.0],
    ];
    draw(&mut frame, &crossing, &[[1.0; 3]; 3], &[[0, 1, 2]]);
    assert!(frame.depth.iter().all(|d| (0.0..=1.0).contains(d)));
    let lit = frame.color.iter().filter(|c| c[0] > 0.0).count();
    assert!(lit > 0 && lit < w * h / 2, "{lit}");
}
