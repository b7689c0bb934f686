//! Tone mapping and frame output.

use runtime::image::{tone_map, Image, ImageFile};

fn blank(width: usize, height: usize) -> Image {
    Image {
        width,
        height,
        color: vec![[0.0; 3]; width * height],
        coverage: vec![1.0; width * height],
    }
}

#[test]
fn tone_mapping_is_reinhard_then_srgb() {
    let mut frame = blank(3, 1);
    frame.color = vec![[0.0; 3], [1.0; 3], [1e6; 3]];
    let bytes = tone_map(&frame, 1.0);
    assert_eq!(&bytes[0..3], &[0, 0, 0]);
    // 1 / (1 + 1) = 0.5 -> sRGB 0.7354 -> 188.
    assert_eq!(bytes[3], 188);
    assert_eq!(bytes[6], 255);
}

#[test]
fn the_byte_table_gives_the_formulas_bytes() {
    use runtime::image::srgb_byte_formula;
    // Every 101st f32 of [0, 1] (10 M values, every byte's boundary region among them) and
    // every f32 near each boundary: the table's bytes are the formula's.
    let mut frame = blank(0, 1);
    let one = 1f32.to_bits();
    let mut values: Vec<f32> = (0..=one).step_by(101).map(f32::from_bits).collect();
    let mut previous = 0u8;
    for bits in (0..=one).step_by(101) {
        let byte = srgb_byte_formula(f32::from_bits(bits));
        assert!(
            byte >= previous,
            "the formula decreases at {}",
            f32::from_bits(bits)
        );
        if byte != previous {
            values.extend((bits.saturating_sub(101)..=bits).map(f32::from_bits));
        }
        previous = byte;
    }
    assert_eq!(previous, 255);
    // Tone mapping at exposure 1 takes x to x / (1 + x): feed x = m / (1 - m), and compare
    // with the formula at the value the tone map itself computes.
    let inputs: Vec<f32> = values
        .iter()
        .filter(|&&m| m < 1.0)
        .map(|&m| m / (1.0 - m))
        .collect();
    frame.width = inputs.len();
    frame.color = inputs.iter().map(|&x| [x; 3]).collect();
    frame.coverage = vec![1.0; inputs.len()];
    let bytes = tone_map(&frame, 1.0);
    for (i, &x) in inputs.iter().enumerate() {
        let expected = srgb_byte_formula(x / (1.0 + x));
        assert_eq!(bytes[3 * i], expected, "at x = {x:e}");
    }
}

/// Values outside the tone map's range, and exposures a scene file refuses but a library
/// caller may pass: the byte the formula gives at the tone-mapped value (0 for NaN and below
/// zero, 255 above one).
#[test]
fn the_byte_table_agrees_with_the_formula_off_its_range() {
    use runtime::image::srgb_byte_formula;
    let values = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::MAX,
        -0.0,
        -0.5,
        -1.0,
        -3.0,
        1e-30,
        0.25,
        4.0,
        1e30,
    ];
    for exposure in [1.0f32, 1e-6, 7.5, -0.5, -1.0, -2.0, f32::INFINITY, f32::NAN] {
        let mut frame = blank(values.len(), 1);
        frame.color = values.iter().map(|&v| [v; 3]).collect();
        let bytes = tone_map(&frame, exposure);
        for (k, &v) in values.iter().enumerate() {
            let x = v.max(0.0) * exposure;
            let expected = srgb_byte_formula(x / (1.0 + x));
            assert_eq!(bytes[3 * k], expected, "value {v}, exposure {exposure}");
        }
    }
}

#[test]
fn frames_write_png_and_exr() {
    let mut frame = blank(4, 2);
    frame.color[5] = [1.0, 0.25, 4.0];
    let dir = std::env::temp_dir().join(format!("runtime-image-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (png, exr) = (dir.join("frame.png"), dir.join("frame.exr"));
    frame.write_png(&png, 1.0).unwrap();
    frame.write_exr(&exr).unwrap();
    let back = image::open(&png).unwrap().to_rgb8();
    assert_eq!(back.dimensions(), (4, 2));
    assert_eq!(
        back.get_pixel(1, 1).0,
        [
            tone_map(&frame, 1.0)[15],
            tone_map(&frame, 1.0)[16],
            tone_map(&frame, 1.0)[17]
        ]
    );
    let linear = image::open(&exr).unwrap().to_rgb32f();
    assert_eq!(linear.get_pixel(1, 1).0, [1.0, 0.25, 4.0]);
    assert!(frame
        .write_png(&dir.join("no/such/dir/frame.png"), 1.0)
        .unwrap_err()
        .to_string()
        .contains("frame.png"));
    std::fs::remove_dir_all(&dir).ok();
}
