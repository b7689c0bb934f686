//! Built-in content that needs no files: a humanoid character (skeleton, capsule mesh, walk
//! clip), the default sky, and the shapes the scene format names.

use std::f64::consts::{PI, TAU};

use glam::{DMat4, DQuat, DVec3};
use sh_core::env::LatLongImage;
use sphere_fit::Mesh;

use crate::animation::{Bone, BoneKey, Clip, Skeleton};

/// Bone name, parent, head, tail, capsule radius (meters, z up, facing +y).
type BoneRow = (&'static str, Option<usize>, [f64; 3], [f64; 3], f64);
const HUMANOID: [BoneRow; 11] = [
    ("pelvis", None, [0.0, 0.0, 0.92], [0.0, 0.0, 1.04], 0.14),
    ("spine", Some(0), [0.0, 0.0, 1.06], [0.0, 0.0, 1.40], 0.15),
    ("head", Some(1), [0.0, 0.0, 1.56], [0.0, 0.0, 1.70], 0.11),
    (
        "arm.l",
        Some(1),
        [0.23, 0.0, 1.40],
        [0.25, 0.0, 1.13],
        0.055,
    ),
    (
        "forearm.l",
        Some(3),
        [0.25, 0.0, 1.13],
        [0.26, 0.0, 0.86],
        0.045,
    ),
    (
        "arm.r",
        Some(1),
        [-0.23, 0.0, 1.40],
        [-0.25, 0.0, 1.13],
        0.055,
    ),
    (
        "forearm.r",
        Some(5),
        [-0.25, 0.0, 1.13],
        [-0.26, 0.0, 0.86],
        0.045,
    ),
    ("thigh.l", Some(0), [0.1, 0.0, 0.92], [0.1, 0.0, 0.5], 0.075),
    ("shin.l", Some(7), [0.1, 0.0, 0.5], [0.1, 0.0, 0.09], 0.06),
    (
        "thigh.r",
        Some(0),
        [-0.1, 0.0, 0.92],
        [-0.1, 0.0, 0.5],
        0.075,
    ),
    ("shin.r", Some(9), [-0.1, 0.0, 0.5], [-0.1, 0.0, 0.09], 0.06),
];

/// The humanoid's skeleton (11 bones, 1.8 m tall, standing on `z = 0`, facing `+y`).
pub fn humanoid_skeleton() -> Skeleton {
    Skeleton {
        bones: HUMANOID
            .iter()
            .map(|&(name, parent, head, tail, _)| Bone {
                name: name.into(),
                parent,
                head: DVec3::from(head),
                tail: DVec3::from(tail),
            })
            .collect(),
    }
}

/// The humanoid's rest mesh: one closed capsule per bone (overlapping at the joints).
pub fn humanoid_mesh() -> Mesh {
    let mut mesh = Mesh::default();
    for &(_, _, head, tail, radius) in &HUMANOID {
        let (head, tail) = (DVec3::from(head), DVec3::from(tail));
        let axis = tail - head;
        let part = Mesh::capsule(radius, axis.length(), 10, 14);
        let place = DMat4::from_rotation_translation(
            DQuat::from_rotation_arc(DVec3::Z, axis.normalize()),
            (head + tail) / 2.0,
        );
        let base = mesh.positions.len() as u32;
        mesh.positions
            .extend(part.positions.iter().map(|p| place.transform_point3(*p)));
        mesh.triangles
            .extend(part.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    mesh
}

/// A walk cycle of `period` seconds for [`humanoid_skeleton`]: legs and arms swing in
/// opposition, knees bend on the back swing, the pelvis bobs and the spine twists.
pub fn walk_clip(period: f64) -> Clip {
    let skeleton = humanoid_skeleton();
    let mut tracks = vec![Vec::new(); skeleton.bones.len()];
    const KEYS: usize = 16;
    for k in 0..=KEYS {
        let time = period * k as f64 / KEYS as f64;
        let phase = TAU * k as f64 / KEYS as f64;
        let swing = phase.sin();
        let about_x = |degrees: f64| DQuat::from_rotation_x(degrees.to_radians());
        let mut key = |bone: &str, rotate: DQuat, translate: DVec3| {
            let b = skeleton.index_of(bone).expect("a humanoid bone");
            tracks[b].push(BoneKey {
                time,
                rotate,
                translate,
            });
        };
        let bob = DVec3::new(0.0, 0.0, 0.025 * (2.0 * phase).cos());
        key("pelvis", DQuat::IDENTITY, bob);
        key(
            "spine",
            DQuat::from_rotation_z((8.0 * swing).to_radians()),
            DVec3::ZERO,
        );
        key("thigh.l", about_x(28.0 * swing), DVec3::ZERO);
        key("thigh.r", about_x(-28.0 * swing), DVec3::ZERO);
        // Knees bend while their leg swings back.
        key(
            "shin.l",
            about_x(-40.0 * (0.5 - 0.5 * swing).powi(2)),
            DVec3::ZERO,
        );
        key(
            "shin.r",
            about_x(-40.0 * (0.5 + 0.5 * swing).powi(2)),
            DVec3::ZERO,
        );
        key("arm.l", about_x(-24.0 * swing), DVec3::ZERO);
        key("arm.r", about_x(24.0 * swing), DVec3::ZERO);
        key("forearm.l", about_x(25.0 - 10.0 * swing), DVec3::ZERO);
        key("forearm.r", about_x(25.0 + 10.0 * swing), DVec3::ZERO);
    }
    Clip { period, tracks }
}

/// The default sky as radiance per direction (z up): a blue gradient above the horizon, a
/// dim warm ground below, and a bright sun lobe `250 exp(300 (cos - 1))` toward
/// `normalize(-0.7, 0.35, 0.62)` (38 degrees up; 3.3 degrees in standard deviation, 4 in
/// mean spread once separated). The sun stands behind the default camera's left, so shadows
/// fall toward the camera and to its right, where it sees them, and it gives seven eighths
/// of a horizontal surface's light, so they are plain at exposure 1 (the first sky, a
/// weaker sun behind the camera, hid its shadows behind their casters; the next, a lobe
/// `20 exp(24 (cos - 1))` of the same power, 11.6 degrees in mean spread, washed the ring's
/// and the walker's shadows out in its penumbra, in the ray-traced reference too).
pub fn sky(direction: [f64; 3]) -> [f32; 3] {
    let sun = DVec3::new(-0.7, 0.35, 0.62).normalize();
    let d = DVec3::from(direction);
    let lobe = 250.0 * (300.0 * (d.dot(sun) - 1.0)).exp();
    let base = if d.z >= 0.0 {
        let t = d.z.sqrt();
        DVec3::new(0.45, 0.5, 0.58).lerp(DVec3::new(0.15, 0.25, 0.5), t) * 0.7
    } else {
        DVec3::new(0.12, 0.11, 0.1) * 0.7
    };
    let c = base + DVec3::new(1.0, 0.92, 0.8) * lobe;
    [c.x as f32, c.y as f32, c.z as f32]
}

/// The first default sky, kept as `sky = "high-sun"`: the same gradient and ground at full
/// strength and a weaker sun lobe `10 exp(16 (cos - 1))` toward `normalize(0.5, -0.35, 0.8)`
/// (53 degrees up). The conformance fixtures are lit by it: their geometry and tolerances
/// were chosen under it, and a test's light must not change with the default's looks.
pub fn high_sun_sky(direction: [f64; 3]) -> [f32; 3] {
    let sun = DVec3::new(0.5, -0.35, 0.8).normalize();
    let d = DVec3::from(direction);
    let lobe = 10.0 * (16.0 * (d.dot(sun) - 1.0)).exp();
    let base = if d.z >= 0.0 {
        let t = d.z.sqrt();
        DVec3::new(0.45, 0.5, 0.58).lerp(DVec3::new(0.15, 0.25, 0.5), t)
    } else {
        DVec3::new(0.12, 0.11, 0.1)
    };
    let c = base + DVec3::new(1.0, 0.92, 0.8) * lobe;
    [c.x as f32, c.y as f32, c.z as f32]
}

/// [`sky`] as a lat-long image (the size the default scene projects from).
pub fn sky_image() -> LatLongImage {
    LatLongImage::from_fn(512, 256, sky)
}

/// [`high_sun_sky`] as a lat-long image.
pub fn high_sun_sky_image() -> LatLongImage {
    LatLongImage::from_fn(512, 256, high_sun_sky)
}

/// A rotation of `degrees` about `axis`; `None` for a zero or non-finite axis.
pub(crate) fn degrees_to_quat(axis: DVec3, degrees: f64) -> Option<DQuat> {
    let axis = axis.try_normalize()?;
    Some(DQuat::from_axis_angle(axis, degrees * PI / 180.0))
}
