//! Animation clips: per node, translation / rotation / scale channels sampled with LINEAR,
//! STEP or CUBICSPLINE interpolation as the glTF 2.0 specification defines them
//! (section 3.11 and appendix C): rotations slerp under LINEAR, cubic splines are Hermite
//! with tangents scaled by the key interval, and cubic rotations are normalised after.

use glam::{DQuat, DVec3};

/// How key values are interpolated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    /// Linear (slerp for rotations).
    Linear,
    /// The previous key's value until the next key.
    Step,
    /// Cubic Hermite spline with an in-tangent and an out-tangent per key.
    CubicSpline,
}

/// Which node property a channel animates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Property {
    /// Translation.
    Translation,
    /// Rotation (a unit quaternion).
    Rotation,
    /// Non-uniform scale.
    Scale,
}

/// One animated property of one node. Values are 4-vectors (`xyz` for translation and
/// scale, `xyzw` for rotation); under CUBICSPLINE each key holds in-tangent, value and
/// out-tangent, in that order.
#[derive(Clone, Debug)]
pub struct Channel {
    /// The node it moves.
    pub node: usize,
    /// The property.
    pub property: Property,
    /// The interpolation.
    pub interpolation: Interpolation,
    /// Key times in seconds, strictly increasing.
    pub times: Vec<f64>,
    /// Key values (three per key under CUBICSPLINE).
    pub values: Vec<[f64; 4]>,
}

/// A named animation.
#[derive(Clone, Debug)]
pub struct Clip {
    /// Its name (or `animations[k]` when the file gives none).
    pub name: String,
    /// The last key time over every channel, seconds.
    pub duration: f64,
    /// Its channels.
    pub channels: Vec<Channel>,
}

/// How scene time past a clip's end maps into it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    /// Start again (time modulo the duration).
    Loop,
    /// Hold the last pose.
    Clamp,
}

impl Clip {
    /// The clip time at scene time `t` seconds.
    pub fn time(&self, t: f64, wrap: Wrap) -> f64 {
        match wrap {
            Wrap::Loop if self.duration > 0.0 => t.rem_euclid(self.duration),
            _ => t.clamp(0.0, self.duration),
        }
    }
}

impl Channel {
    /// The value at clip time `t` (the end keys hold outside the keyed range).
    pub fn sample(&self, t: f64) -> [f64; 4] {
        let cubic = self.interpolation == Interpolation::CubicSpline;
        let value = |k: usize| {
            if cubic {
                self.values[3 * k + 1]
            } else {
                self.values[k]
            }
        };
        let last = self.times.len() - 1;
        if t <= self.times[0] {
            return value(0);
        }
        if t >= self.times[last] {
            return value(last);
        }
        let b = self.times.partition_point(|&x| x <= t);
        let a = b - 1;
        let span = self.times[b] - self.times[a];
        let s = (t - self.times[a]) / span;
        match self.interpolation {
            Interpolation::Step => value(a),
            Interpolation::Linear => match self.property {
                Property::Rotation => {
                    let q = quat(value(a)).slerp(quat(value(b)), s);
                    [q.x, q.y, q.z, q.w]
                }
                _ => {
                    let (va, vb) = (value(a), value(b));
                    [0, 1, 2, 3].map(|c| va[c] + (vb[c] - va[c]) * s)
                }
            },
            Interpolation::CubicSpline => {
                let (s2, s3) = (s * s, s * s * s);
                let (h00, h10) = (2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s);
                let (h01, h11) = (-2.0 * s3 + 3.0 * s2, s3 - s2);
                let (va, out_a) = (self.values[3 * a + 1], self.values[3 * a + 2]);
                let (in_b, vb) = (self.values[3 * b], self.values[3 * b + 1]);
                let v = [0, 1, 2, 3].map(|c| {
                    h00 * va[c] + h10 * span * out_a[c] + h01 * vb[c] + h11 * span * in_b[c]
                });
                if self.property == Property::Rotation {
                    let q = quat(v).normalize();
                    [q.x, q.y, q.z, q.w]
                } else {
                    v
                }
            }
        }
    }
}

/// A node's local transform as translation, rotation, scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trs {
    /// Translation.
    pub translation: DVec3,
    /// Rotation.
    pub rotation: DQuat,
    /// Scale.
    pub scale: DVec3,
}

impl Trs {
    /// `T * R * S`.
    pub fn matrix(&self) -> glam::DMat4 {
        glam::DMat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }

    /// This transform with `channel`'s value at clip time `t`.
    pub fn with(mut self, channel: &Channel, t: f64) -> Self {
        let v = channel.sample(t);
        match channel.property {
            Property::Translation => self.translation = DVec3::new(v[0], v[1], v[2]),
            Property::Rotation => self.rotation = quat(v).normalize(),
            Property::Scale => self.scale = DVec3::new(v[0], v[1], v[2]),
        }
        self
    }
}

fn quat(v: [f64; 4]) -> DQuat {
    DQuat::from_xyzw(v[0], v[1], v[2], v[3])
}
