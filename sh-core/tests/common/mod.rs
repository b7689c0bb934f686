//! Shared helpers for sh-core's integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// Test randomness on top of sh-core's deterministic generator.
pub struct Rng(sh_core::sampling::SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(sh_core::sampling::SplitMix64::new(seed))
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        self.0.range(lo, hi)
    }
    pub fn direction(&mut self) -> [f64; 3] {
        self.0.direction()
    }
    pub fn quaternion(&mut self) -> [f64; 4] {
        self.0.quaternion()
    }
    pub fn coeffs(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.range(-1.0, 1.0)).collect()
    }
    /// A uniformly random rotation matrix (row-major).
    pub fn rotation(&mut self) -> [[f64; 3]; 3] {
        quaternion_matrix(self.quaternion())
    }
}

pub use sh_core::rotation::quaternion_matrix;

pub fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

pub fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

pub fn transpose(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [m[0][i], m[1][i], m[2][i]])
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

pub fn reference() -> serde_json::Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/sh_reference.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// SH expansion evaluated at a direction (f64 reference path).
pub fn evaluate(order: usize, coeffs: &[f64], dir: [f64; 3]) -> f64 {
    let mut basis = vec![0.0; order * order];
    sh_core::eval_recurrence(order, dir, &mut basis);
    coeffs.iter().zip(&basis).map(|(c, y)| c * y).sum()
}
