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
    Exp,
    /// Occlusion fields of rigid blockers multiplied in (PSF).
    Fields,
    /// Local lights' source radiance fields gathered (SRF).
    Sources,
    Shade,
    Raster,
}

impl Stage {
    pub const ALL: [Stage; 8] = [
        Stage::Animate,
        Stage::Skin,
        Stage::Accumulate,
        Stage::Exp,
        Stage::Fields,
        Stage::Sources,
        Stage::Shade,
        Stage::Raster,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Animate => "animate",
            Stage::Skin => "skin",
            Stage::Accumulate => "accumulate log",
            Stage::Exp => "exp",
            Stage::Fields => "fields (psf)",
            Stage::Sources => "sources (srf)",
            Stage::Shade => "shade",
            Stage::Raster => "raster",
        }
    }
}

/// Time per stage (each stage ends with a backend sync, so GPU work is counted).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StageTimes {
    pub seconds: [f64; 8],
}

impl StageTimes {
    pub fn add(&mut self, stage: Stage, time: Duration) {
        let k = Stage::ALL.iter().position(|s| *s == stage).unwrap();
        self.seconds[k] += time.as_secs_f64();
    }

    pub fn accumulate(&mut self, other: &StageTimes) {
        for (a, b) in self.seconds.iter_mut().zip(other.seconds) {
            *a += b;
        }
    }

    pub fn total(&self) -> f64 {
        self.seconds.iter().sum()
    }

    /// Everything but the raster pass: the shadow and shading work per frame.
    pub fn shading(&self) -> f64 {
        self.total() - self.seconds[7]
    }
}
