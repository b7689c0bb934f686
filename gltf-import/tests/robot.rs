//! The shipped robot (assets/robot/RobotExpressive.glb): what the import makes of it, and
//! byte damage to a real GLB (header, JSON chunk, binary chunk) never panics.

use std::path::Path;

use gltf_import::{Asset, Wrap};

fn robot_bytes() -> Vec<u8> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/robot/RobotExpressive.glb");
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_robot_imports_with_its_clips_and_poses_finitely() {
    let asset = Asset::from_slice(&robot_bytes(), "RobotExpressive.glb", None).unwrap();
    assert_eq!(asset.mesh.positions.len(), 7214);
    assert_eq!(asset.clips.len(), 14);
    assert!(asset.animated);
    let walking = asset.clip_index("Walking").unwrap();
    // Rigid parts sit at rest where their nodes put them: their bones are the identity at
    // rest. (A skin's joints need not be: the file's rest pose of the thumbs differs from
    // their bind pose.)
    let rest = asset.bone_matrices(None, 0.0);
    let identity = rest
        .iter()
        .filter(|m| {
            (**m - glam::DMat4::IDENTITY)
                .abs()
                .to_cols_array()
                .iter()
                .all(|x| *x < 1e-6)
        })
        .count();
    assert!(
        identity >= 15,
        "{identity} of {} bones are the identity at rest",
        rest.len()
    );
    // Walking moves vertices, by at most the robot's size, and stays finite.
    let (lo, hi) = asset.mesh.bounds().unwrap();
    let size = (hi - lo).length();
    let clip = &asset.clips[walking];
    let mut moved = 0.0f64;
    for k in 0..10 {
        let t = clip.time(k as f64 * 0.1, Wrap::Loop);
        let bones = asset.bone_matrices(Some(walking), t);
        for (p, list) in asset.mesh.positions.iter().zip(&asset.influences) {
            let q: glam::DVec3 = list
                .iter()
                .map(|&(b, w)| w * bones[b as usize].transform_point3(*p))
                .sum();
            assert!(q.is_finite());
            moved = moved.max((q - *p).length());
        }
    }
    assert!(
        moved > 0.01 * size && moved < size,
        "moved {moved} of {size}"
    );
    // Every vertex's weights sum to one over at most four bones.
    for list in &asset.influences {
        assert!(!list.is_empty() && list.len() <= 4);
        assert!((list.iter().map(|(_, w)| w).sum::<f64>() - 1.0).abs() < 1e-9);
    }
}

#[test]
fn damaged_glb_bytes_never_panic() {
    let good = robot_bytes();
    let json_length = u32::from_le_bytes(good[12..16].try_into().unwrap()) as usize;
    let mut rng = sh_core::sampling::SplitMix64::new(0x2545_F491_4F6C_DD1D);
    let mut next = move || rng.next_u64() as usize;
    let (mut accepted, mut refused) = (0, 0);
    for round in 0..240 {
        let mut bytes = good.clone();
        match round % 4 {
            // The header and chunk headers.
            0 => {
                let at = next() % 28;
                bytes[at] ^= 1 << (next() % 8);
            }
            // A digit of the JSON chunk.
            1 => {
                let digits: Vec<usize> = (20..20 + json_length)
                    .filter(|&k| bytes[k].is_ascii_digit())
                    .collect();
                let at = digits[next() % digits.len()];
                bytes[at] = b'0' + (next() % 10) as u8;
                if next() % 2 == 0 {
                    bytes[at] = b'9';
                    bytes.insert(at, b'9');
                }
            }
            // Bytes of the binary chunk (positions, indices, weights, keys).
            2 => {
                for _ in 0..64 {
                    let at = 28 + json_length + next() % (bytes.len() - 28 - json_length);
                    bytes[at] = next() as u8;
                }
            }
            _ => {
                let keep = next() % bytes.len();
                bytes.truncate(keep);
            }
        }
        match Asset::from_slice(&bytes, "robot.glb", None) {
            Ok(asset) => {
                accepted += 1;
                let clip = (!asset.clips.is_empty()).then_some(0);
                assert!(asset.bone_matrices(clip, 0.5).iter().all(|m| m.is_finite()));
                assert!(asset.mesh.positions.iter().all(|p| p.is_finite()));
            }
            Err(e) => {
                refused += 1;
                assert_eq!(e.file, "robot.glb");
            }
        }
    }
    println!("robot fuzz: {accepted} accepted, {refused} refused");
    assert!(
        accepted > 10 && refused > 50,
        "{accepted} accepted, {refused} refused"
    );
}
