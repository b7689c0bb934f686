//! The reference rasterizer's rules: pixel centers, the top-left fill rule, clipping, depth and perspective-correct attributes.

use backend_cpu::raster::{draw, Frame, Vertices};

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
        let mut frame = Frame::new(w, h, 1, [0.0; 3]);
        draw(&mut frame, Vertices::Clip(&clip), &colors, &[*t]);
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
    let mut frame = Frame::new(w, h, 1, [f32::NAN; 3]);
    draw(&mut frame, Vertices::Clip(&clip), &colors, &[[0, 1, 2]]);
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
        let mut frame = Frame::new(w, h, 1, [0.0; 3]);
        draw(&mut frame, Vertices::Clip(&clip), &colors, &triangles);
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
    let mut frame = Frame::new(w, h, 1, [0.0; 3]);
    draw(
        &mut frame,
        Vertices::Clip(&behind),
        &[[1.0; 3]; 3],
        &[[0, 1, 2]],
    );
    assert!(frame.color.iter().all(|c| *c == [0.0; 3]));
    let crossing = vec![
        [-1.0, -1.0, -0.5, 1.0],
        [1.0, -1.0, 0.5, 1.0],
        [-1.0, 1.0, 0.5, 1.0],
    ];
    draw(
        &mut frame,
        Vertices::Clip(&crossing),
        &[[1.0; 3]; 3],
        &[[0, 1, 2]],
    );
    assert!(frame.depth.iter().all(|d| (0.0..=1.0).contains(d)));
    let lit = frame.color.iter().filter(|c| c[0] > 0.0).count();
    assert!(lit > 0 && lit < w * h / 2, "{lit}");
}

/// A point in NDC at `(x, y)` pixels from the frame's top-left corner.
fn at(x: f32, y: f32, w: usize, h: usize) -> [f32; 4] {
    [x / w as f32 * 2.0 - 1.0, 1.0 - y / h as f32 * 2.0, 0.5, 1.0]
}

/// With 4x MSAA the fill rule holds sample by sample: a fan whose edges pass through pixel
/// centers (never through a sample) covers every sample inside the polygon exactly once.
#[test]
fn msaa_shared_edges_cover_each_sample_exactly_once() {
    let (w, h) = (24, 24);
    let c = |i: usize, j: usize| at(i as f32 + 0.5, j as f32 + 0.5, w, h);
    let clip = vec![c(3, 3), c(20, 3), c(20, 20), c(3, 20), c(11, 12), c(14, 3)];
    let colors = vec![[1.0; 3]; clip.len()];
    let fans: Vec<[u32; 3]> = vec![[4, 0, 5], [4, 5, 1], [4, 1, 2], [4, 2, 3], [4, 3, 0]];
    let mut count = vec![0u32; 4 * w * h];
    for t in &fans {
        let mut frame = Frame::new(w, h, 4, [0.0; 3]);
        draw(&mut frame, Vertices::Clip(&clip), &colors, &[*t]);
        for (n, covered) in count.iter_mut().zip(&frame.covered) {
            *n += u32::from(*covered);
        }
    }
    let positions = kernel_contract::STANDARD_SAMPLE_POSITIONS_4X;
    for j in 0..h {
        for i in 0..w {
            for (s, [sx, sy]) in positions.iter().enumerate() {
                let (x, y) = (i as f32 + sx, j as f32 + sy);
                let inside = x > 3.5 && x < 20.5 && y > 3.5 && y < 20.5;
                assert_eq!(
                    count[4 * (j * w + i) + s],
                    u32::from(inside),
                    "pixel ({i}, {j}) sample {s}"
                );
            }
        }
    }
}

/// The samples sit at the standard positions: a vertical edge through the pixel centers of a
/// column covers its two left samples (0.375 and 0.125 across), so the resolve is half the
/// colour there and the coverage one half; a sliver around one sample covers that one only.
#[test]
fn msaa_samples_sit_at_the_standard_positions() {
    let (w, h) = (16, 8);
    // Everything left of x = 8.5 pixels.
    let clip = vec![
        at(-10.0, -10.0, w, h),
        at(8.5, -10.0, w, h),
        at(8.5, 40.0, w, h),
    ];
    let mut frame = Frame::new(w, h, 4, [0.0; 3]);
    draw(
        &mut frame,
        Vertices::Clip(&clip),
        &[[0.8; 3]; 3],
        &[[0, 1, 2]],
    );
    let (color, coverage) = frame.resolve();
    for j in 1..h - 1 {
        let row = j * w;
        assert_eq!(coverage[row + 7], 1.0);
        assert_eq!(coverage[row + 8], 0.5, "row {j}");
        assert!(
            (color[row + 8][0] - 0.4).abs() < 1e-6,
            "{:?}",
            color[row + 8]
        );
        assert_eq!(coverage[row + 9], 0.0);
    }
    for (s, [sx, sy]) in kernel_contract::STANDARD_SAMPLE_POSITIONS_4X
        .iter()
        .enumerate()
    {
        let (x, y) = (2.0 + sx, 3.0 + sy);
        let sliver = vec![
            at(x - 0.05, y - 0.05, w, h),
            at(x + 0.05, y - 0.05, w, h),
            at(x, y + 0.05, w, h),
        ];
        let mut frame = Frame::new(w, h, 4, [0.0; 3]);
        draw(
            &mut frame,
            Vertices::Clip(&sliver),
            &[[1.0; 3]; 3],
            &[[0, 1, 2]],
        );
        let covered: Vec<usize> = (0..4 * w * h).filter(|k| frame.covered[*k]).collect();
        assert_eq!(covered, vec![4 * (3 * w + 2) + s], "sample {s}");
    }
}

/// A multisampled pixel is shaded once at its center, extrapolated when the center lies
/// outside the triangle (as GPUs do without centroid interpolation), and that colour goes to
/// every sample it covers.
#[test]
fn msaa_shades_once_at_the_pixel_center() {
    let (w, h) = (16, 16);
    // Colour = x in pixels; the triangle's right edge at x = 8.2 cuts column 8 left of its
    // center (8.5): samples at 8.125 are covered, the colour is taken at 8.5.
    let points = [(-4.0f32, -4.0f32), (8.2, -4.0), (8.2, 30.0)];
    let clip: Vec<[f32; 4]> = points.iter().map(|(x, y)| at(*x, *y, w, h)).collect();
    let colors: Vec<[f32; 3]> = points.iter().map(|(x, _)| [*x, 0.0, 0.0]).collect();
    let mut frame = Frame::new(w, h, 4, [0.0; 3]);
    draw(&mut frame, Vertices::Clip(&clip), &colors, &[[0, 1, 2]]);
    let pixel = 4 * (8 * w + 8);
    let covered: Vec<bool> = frame.covered[pixel..pixel + 4].to_vec();
    // Only sample 2 (x offset 0.125) lies left of 8.2.
    assert_eq!(covered, vec![false, false, true, false]);
    assert!(
        (frame.color[pixel + 2][0] - 8.5).abs() < 1e-3,
        "{:?}",
        frame.color[pixel + 2]
    );
    // One sample at one pixel width: the resolve is a quarter of it.
    let (color, coverage) = frame.resolve();
    assert_eq!(coverage[8 * w + 8], 0.25);
    assert!((color[8 * w + 8][0] - 8.5 / 4.0).abs() < 1e-3);
}

/// A whole pass (`render`: each band cleared, drawn and resolved in turn) gives what a fresh
/// frame drawn and then resolved gives, bit for bit, also when it reuses a frame left at
/// another size, sample count and clear colour.
#[test]
fn a_whole_pass_is_a_fresh_frame_drawn_and_resolved() {
    let (w, h) = (53, 37);
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let clip: Vec<[f32; 4]> = (0..300)
        .map(|_| {
            let w_clip = 0.5 + uniform();
            let p = [
                uniform() * 2.4 - 1.2,
                uniform() * 2.4 - 1.2,
                uniform() * 1.2 - 0.1,
            ];
            [p[0] * w_clip, p[1] * w_clip, p[2] * w_clip, w_clip]
        })
        .collect();
    let colors: Vec<[f32; 3]> = (0..300)
        .map(|_| [uniform(), uniform(), uniform()])
        .collect();
    let triangles: Vec<[u32; 3]> = (0..100).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
    let mut reused = Frame::new(7, 90, 1, [5.0; 3]);
    for samples in [4, 1, 4] {
        let clear = [0.1, 0.2, 0.3 * samples as f32];
        let mut fresh = Frame::new(w, h, samples, clear);
        draw(&mut fresh, Vertices::Clip(&clip), &colors, &triangles);
        let expected = fresh.resolve();
        let got = backend_cpu::raster::render(
            &mut reused,
            (w, h, samples),
            clear,
            Vertices::Clip(&clip),
            &colors,
            &triangles,
        );
        let bits = |(color, coverage): &(Vec<[f32; 3]>, Vec<f32>)| -> (Vec<[u32; 3]>, Vec<u32>) {
            (
                color.iter().map(|c| c.map(f32::to_bits)).collect(),
                coverage.iter().map(|c| c.to_bits()).collect(),
            )
        };
        assert_eq!(bits(&got), bits(&expected), "{samples} samples");
        assert!(expected.1.iter().any(|c| *c > 0.0) && expected.1.contains(&0.0));
        assert_eq!(reused.depth, fresh.depth, "{samples} samples: depths");
    }
}

/// Every instruction set with lanes draws what the portable path draws, bit for bit: colour,
/// depth and coverage of every sample, at 1 and 4 samples, for small triangles (the lanes
/// path), triangles hundreds of pixels across (their edge values leave `i32`: the portable
/// path on every set), ones cut by the near and far planes, and corners on the 1/16-pixel
/// grid of the sample positions (samples exactly on edges: the fill rule).
#[test]
fn every_instruction_set_draws_the_portable_path_s_bits() {
    use sh_core::lanes::Isa;
    let (w, h) = (301, 203);
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut clip: Vec<[f32; 4]> = Vec::new();
    for t in 0..3000 {
        // Most triangles a few pixels across, one in a hundred up to half the frame.
        let size = if t % 100 == 0 { 1.0 } else { 0.08 * uniform() };
        let center = [uniform() * 2.4 - 1.2, uniform() * 2.4 - 1.2];
        for _ in 0..3 {
            let mut ndc = [
                center[0] + size * (uniform() - 0.5),
                center[1] + size * (uniform() - 0.5),
            ];
            if t % 2 == 0 {
                // On the sample positions' grid: 1/16 pixel.
                ndc[0] = ((ndc[0] + 1.0) * 0.5 * w as f32 * 16.0).round() / (16.0 * w as f32 * 0.5)
                    - 1.0;
                ndc[1] = ((ndc[1] + 1.0) * 0.5 * h as f32 * 16.0).round() / (16.0 * h as f32 * 0.5)
                    - 1.0;
            }
            let z = uniform() * 1.2 - 0.1;
            let w_clip = 0.5 + uniform();
            clip.push([ndc[0] * w_clip, ndc[1] * w_clip, z * w_clip, w_clip]);
        }
    }
    let colors: Vec<[f32; 3]> = (0..clip.len())
        .map(|_| [uniform(), uniform(), uniform()])
        .collect();
    let triangles: Vec<[u32; 3]> = (0..clip.len() as u32 / 3)
        .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
        .collect();
    let bits = |frame: &Frame| -> (Vec<[u32; 3]>, Vec<u32>, Vec<bool>) {
        (
            frame.color.iter().map(|c| c.map(f32::to_bits)).collect(),
            frame.depth.iter().map(|d| d.to_bits()).collect(),
            frame.covered.clone(),
        )
    };
    for samples in [1, 4] {
        let clear = [0.1, 0.2, 0.3];
        let mut portable = Frame::new(w, h, samples, clear).on(Isa::Scalar);
        draw(&mut portable, Vertices::Clip(&clip), &colors, &triangles);
        let expected = bits(&portable);
        let covered = expected.2.iter().filter(|c| **c).count();
        assert!(
            covered > w * h * samples / 4 && covered < w * h * samples,
            "{samples} samples: {covered} covered"
        );
        for isa in Isa::lanes_to_test() {
            let mut frame = Frame::new(w, h, samples, clear).on(isa);
            draw(&mut frame, Vertices::Clip(&clip), &colors, &triangles);
            let got = bits(&frame);
            for (what, same) in [
                ("colours", got.0 == expected.0),
                ("depths", got.1 == expected.1),
                ("coverage", got.2 == expected.2),
            ] {
                assert!(same, "{}, {samples} samples: {what} differ", isa.name());
            }
        }
    }
}
