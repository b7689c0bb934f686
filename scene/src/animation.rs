//! Keyframed rigid motion and skeletal animation (linear-blend skinning).
//!
//! Tracks hold keys at increasing times; between keys translations and scales interpolate
//! linearly and rotations by slerp; before the first key and after the last the end keys
//! hold. Bones are posed in their parent's frame, rotating about their rest head.

use glam::{DMat4, DQuat, DVec3};

/// One key of a rigid transform: `T(translate) R(rotate) S(scale)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransformKey {
    /// Seconds.
    pub time: f64,
    /// Translation.
    pub translate: DVec3,
    /// Rotation.
    pub rotate: DQuat,
    /// Uniform scale.
    pub scale: f64,
}

impl TransformKey {
    /// The identity transform at `time`.
    pub fn identity(time: f64) -> Self {
        Self {
            time,
            translate: DVec3::ZERO,
            rotate: DQuat::IDENTITY,
            scale: 1.0,
        }
    }

    fn matrix(&self) -> DMat4 {
        DMat4::from_scale_rotation_translation(
            DVec3::splat(self.scale),
            self.rotate,
            self.translate,
        )
    }
}

/// The keys of a rigid object's object-to-world transform (at least one).
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Keys in time order.
    pub keys: Vec<TransformKey>,
}

/// Finds the keys around `t` and the blend factor between them.
fn bracket<K>(keys: &[K], time: impl Fn(&K) -> f64, t: f64) -> (usize, usize, f64) {
    let last = keys.len() - 1;
    if t <= time(&keys[0]) {
        return (0, 0, 0.0);
    }
    if t >= time(&keys[last]) {
        return (last, last, 0.0);
    }
    let next = keys.partition_point(|k| time(k) <= t);
    let (a, b) = (next - 1, next);
    let span = time(&keys[b]) - time(&keys[a]);
    (a, b, (t - time(&keys[a])) / span)
}

impl Track {
    /// A track that holds the identity.
    pub fn fixed() -> Self {
        Self {
            keys: vec![TransformKey::identity(0.0)],
        }
    }

    /// The interpolated key at time `t`.
    pub fn key_at(&self, t: f64) -> TransformKey {
        let (a, b, s) = bracket(&self.keys, |k| k.time, t);
        let (ka, kb) = (&self.keys[a], &self.keys[b]);
        TransformKey {
            time: t,
            translate: ka.translate.lerp(kb.translate, s),
            rotate: ka.rotate.slerp(kb.rotate, s),
            scale: ka.scale + (kb.scale - ka.scale) * s,
        }
    }

    /// The object-to-world matrix at `t` (linear between keys, slerp for rotation, held past the ends).
    pub fn at(&self, t: f64) -> DMat4 {
        self.key_at(t).matrix()
    }
}

/// A bone: rest head and tail in object space, its parent before it in the skeleton.
#[derive(Clone, Debug, PartialEq)]
pub struct Bone {
    /// The bone's name.
    pub name: String,
    /// Its parent's index (parents come first).
    pub parent: Option<usize>,
    /// Rest head, object space.
    pub head: DVec3,
    /// Rest tail, object space.
    pub tail: DVec3,
}

/// Bones ordered parents first.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    /// The bones.
    pub bones: Vec<Bone>,
}

/// One key of a bone's local motion: a rotation about its head, then a translation (in the
/// parent's frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoneKey {
    /// Seconds into the clip.
    pub time: f64,
    /// Rotation about the bone's head.
    pub rotate: DQuat,
    /// Translation in the parent's frame.
    pub translate: DVec3,
}

/// Per-bone key lists (empty: the bone keeps its rest pose), evaluated modulo `period`.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    /// Seconds per loop.
    pub period: f64,
    /// Keys per bone, in time order.
    pub tracks: Vec<Vec<BoneKey>>,
}

impl Skeleton {
    /// The index of the bone called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.bones.iter().position(|b| b.name == name)
    }

    /// Per bone, the rest-to-posed transform in object space at time `t`.
    pub fn pose(&self, clip: &Clip, t: f64) -> Vec<DMat4> {
        let t = if clip.period > 0.0 {
            t.rem_euclid(clip.period)
        } else {
            t
        };
        let mut posed: Vec<DMat4> = Vec::with_capacity(self.bones.len());
        for (b, bone) in self.bones.iter().enumerate() {
            let keys = &clip.tracks[b];
            let local = if keys.is_empty() {
                DMat4::IDENTITY
            } else {
                let (ka, kb, s) = bracket(keys, |k| k.time, t);
                let rotate = keys[ka].rotate.slerp(keys[kb].rotate, s);
                let translate = keys[ka].translate.lerp(keys[kb].translate, s);
                DMat4::from_translation(translate + bone.head)
                    * DMat4::from_quat(rotate)
                    * DMat4::from_translation(-bone.head)
            };
            let parent = bone.parent.map_or(DMat4::IDENTITY, |p| posed[p]);
            posed.push(parent * local);
        }
        posed
    }

    /// Automatic skin weights for `positions` (rest pose, object space): each vertex takes the
    /// bones whose segments lie within `blend` of its nearest one, weighted by
    /// `1 - (d - d_min) / blend`, at most [`sphere_fit::skin::MAX_INFLUENCES`], normalised.
    pub fn automatic_weights(&self, positions: &[DVec3], blend: f64) -> Vec<Vec<(u32, f64)>> {
        positions
            .iter()
            .map(|p| {
                let distances: Vec<f64> = self
                    .bones
                    .iter()
                    .map(|b| segment_distance(*p, b.head, b.tail))
                    .collect();
                let nearest = distances.iter().copied().fold(f64::INFINITY, f64::min);
                let mut weights: Vec<(u32, f64)> = distances
                    .iter()
                    .enumerate()
                    .filter(|(_, d)| **d - nearest < blend)
                    .map(|(b, d)| (b as u32, 1.0 - (d - nearest) / blend))
                    .collect();
                weights.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
                weights.truncate(sphere_fit::skin::MAX_INFLUENCES);
                let sum: f64 = weights.iter().map(|(_, w)| w).sum();
                weights.iter_mut().for_each(|(_, w)| *w /= sum);
                weights
            })
            .collect()
    }
}

fn segment_distance(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
    (p - (a + t * ab)).length()
}

/// Linear-blend skinning of one point (and optionally a normal) by `(bone, weight)` pairs.
pub fn skin_point(bones: &[DMat4], influences: &[(u32, f64)], p: DVec3) -> DVec3 {
    influences
        .iter()
        .map(|&(b, w)| w * bones[b as usize].transform_point3(p))
        .sum()
}

/// The skinned normal: blended matrices' linear part applied, then normalised (the runtime's
/// skinning has no non-uniform scale, so no inverse transpose is needed).
pub fn skin_normal(bones: &[DMat4], influences: &[(u32, f64)], n: DVec3) -> DVec3 {
    let blended: DVec3 = influences
        .iter()
        .map(|&(b, w)| w * bones[b as usize].transform_vector3(n))
        .sum();
    blended.try_normalize().unwrap_or(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn track_interpolates_and_holds_its_ends() {
        let track = Track {
            keys: vec![
                TransformKey::identity(0.0),
                TransformKey {
                    time: 2.0,
                    translate: DVec3::new(2.0, 0.0, 0.0),
                    rotate: DQuat::from_rotation_z(1.0),
                    scale: 3.0,
                },
            ],
        };
        let mid = track.key_at(1.0);
        assert!((mid.translate - DVec3::new(1.0, 0.0, 0.0)).length() < 1e-12);
        assert!((mid.scale - 2.0).abs() < 1e-12);
        assert!(mid.rotate.angle_between(DQuat::from_rotation_z(0.5)) < 1e-12);
        assert_eq!(track.key_at(-1.0).translate, DVec3::ZERO);
        assert_eq!(track.key_at(5.0).scale, 3.0);
    }

    #[test]
    fn child_bones_follow_their_parents_about_the_heads() {
        let skeleton = Skeleton {
            bones: vec![
                Bone {
                    name: "upper".into(),
                    parent: None,
                    head: DVec3::new(0.0, 0.0, 1.0),
                    tail: DVec3::ZERO,
                },
                Bone {
                    name: "lower".into(),
                    parent: Some(0),
                    head: DVec3::ZERO,
                    tail: DVec3::new(0.0, 0.0, -1.0),
                },
            ],
        };
        let quarter = DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
        let key = |rotate| BoneKey {
            time: 0.0,
            rotate,
            translate: DVec3::ZERO,
        };
        let clip = Clip {
            period: 1.0,
            tracks: vec![vec![key(quarter)], vec![key(quarter)]],
        };
        let posed = skeleton.pose(&clip, 0.25);
        // The upper bone turns about (0,0,1): its tail (origin) goes to (0, 1, 1).
        let elbow = posed[0].transform_point3(DVec3::ZERO);
        assert!(
            (elbow - DVec3::new(0.0, 1.0, 1.0)).length() < 1e-12,
            "{elbow}"
        );
        // The lower bone turns a further quarter about the moved elbow: straight up.
        let hand = posed[1].transform_point3(DVec3::new(0.0, 0.0, -1.0));
        assert!(
            (hand - DVec3::new(0.0, 1.0, 2.0)).length() < 1e-12,
            "{hand}"
        );
        let weights = skeleton.automatic_weights(&[DVec3::new(0.0, 0.0, -0.9)], 0.1);
        assert_eq!(weights[0], vec![(1, 1.0)]);
    }
}
