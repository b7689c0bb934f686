//! Wall-clock time per pipeline stage, summed over frames.

use std::time::Duration;

/// A pipeline stage as the timing table names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Host: bone matrices and their upload.
    Animate,
    /// Skinning of vertices and spheres, cluster bounds.
    Skin,
    /// Log visibility per receiver vertex, with culling.
    Accumulate,
    /// The exp of the log visibility.
    Exp,
    /// Occlusion fields of rigid blockers multiplied in (PSF).
    Fields,
    /// Local lights' source radiance fields gathered (SRF).
    Sources,
    /// The separated sun's visibility past the blockers' spheres.
    Sun,
    /// Per-vertex radiance.
    Shade,
    /// The raster pass.
    Raster,
}

impl Stage {
    /// Every stage in pipeline order (the discriminant is the position).
    pub const ALL: [Stage; 9] = [
        Stage::Animate,
        Stage::Skin,
        Stage::Accumulate,
        Stage::Exp,
        Stage::Fields,
        Stage::Sources,
        Stage::Sun,
        Stage::Shade,
        Stage::Raster,
    ];

    /// The stage as the timing table prints it.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Animate => "animate",
            Stage::Skin => "skin",
            Stage::Accumulate => "accumulate log",
            Stage::Exp => "exp",
            Stage::Fields => "fields (psf)",
            Stage::Sources => "sources (srf)",
            Stage::Sun => "sun",
            Stage::Shade => "shade",
            Stage::Raster => "raster",
        }
    }
}

/// Time per stage (each stage ends with a backend sync, so GPU work is counted), indexed
/// by [`Stage`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StageTimes {
    seconds: [f64; Stage::ALL.len()],
}

impl std::ops::Index<Stage> for StageTimes {
    type Output = f64;
    fn index(&self, stage: Stage) -> &f64 {
        &self.seconds[stage as usize]
    }
}

impl std::ops::IndexMut<Stage> for StageTimes {
    fn index_mut(&mut self, stage: Stage) -> &mut f64 {
        &mut self.seconds[stage as usize]
    }
}

impl StageTimes {
    /// Adds `time` to `stage`.
    pub fn add(&mut self, stage: Stage, time: Duration) {
        self[stage] += time.as_secs_f64();
    }

    /// Adds every stage of `other`.
    pub fn accumulate(&mut self, other: &StageTimes) {
        for stage in Stage::ALL {
            self[stage] += other[stage];
        }
    }

    /// Every stage with its seconds, in pipeline order.
    pub fn iter(&self) -> impl Iterator<Item = (Stage, f64)> + '_ {
        Stage::ALL.into_iter().map(|s| (s, self[s]))
    }

    /// Every stage's seconds scaled by `factor` (e.g. one over the frame count).
    pub fn scaled(&self, factor: f64) -> StageTimes {
        StageTimes {
            seconds: self.seconds.map(|s| s * factor),
        }
    }

    /// All stages.
    pub fn total(&self) -> f64 {
        self.seconds.iter().sum()
    }

    /// Everything but the raster pass: the shadow and shading work per frame.
    pub fn shading(&self) -> f64 {
        self.total() - self[Stage::Raster]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_index_their_own_slot() {
        for (k, stage) in Stage::ALL.into_iter().enumerate() {
            assert_eq!(stage as usize, k);
            let mut t = StageTimes::default();
            t.add(stage, Duration::from_millis(5));
            assert_eq!(t.iter().filter(|(_, s)| *s > 0.0).count(), 1);
            assert!((t[stage] - 0.005).abs() < 1e-12);
        }
    }
}
