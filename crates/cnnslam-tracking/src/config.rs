//! Tracker settings; defaults are LSD-SLAM's (ALGORITHM.md §2), to be tuned by measurement.

use serde::{Deserialize, Serialize};

/// Settings of [`crate::track`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Pyramid levels below the input (each a 2×2 mean of the finer one).
    pub pyramid_levels: usize,
    /// The finest level tracked (0 = input resolution; LSD-SLAM stops at 1, half resolution).
    pub finest_level: usize,
    /// Most iterations per level, from the finest level upwards (the last entry serves coarser ones).
    pub max_iterations: Vec<usize>,
    /// A keyframe pixel is used when its gradient magnitude reaches this (0–255 scale).
    pub min_gradient: f32,
    /// Image noise variance σ_I² (intensities 0–255).
    pub photometric_variance: f32,
    /// Huber threshold on the normalised residual r/σ.
    pub huber_threshold: f32,
    /// Converged when the error ratio new/old exceeds this.
    pub convergence_ratio: f64,
    /// Converged when the squared step norm falls below this.
    pub convergence_step: f64,
    /// λ after the first failed step (Levenberg–Marquardt damping; 0 = Gauss–Newton).
    pub lambda_initial: f64,
    /// Tracking is good when good pixels exceed this share of the finest tracked level …
    pub min_good_share: f64,
    /// … and good / (good + bad) exceeds this.
    pub min_good_ratio: f64,
    /// Estimate an affine brightness change `a·I + b` between keyframe and frame.
    pub affine_brightness: bool,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            pyramid_levels: 5,
            finest_level: 1,
            max_iterations: vec![20, 50, 100, 100],
            min_gradient: 5.0,
            photometric_variance: 16.0,
            huber_threshold: 1.5,
            convergence_ratio: 0.999,
            convergence_step: 1e-8,
            lambda_initial: 0.2,
            min_good_share: 0.04,
            min_good_ratio: 0.5,
            affine_brightness: false,
        }
    }
}

impl TrackerConfig {
    /// Most iterations at `level`.
    #[must_use]
    pub fn iterations_at(&self, level: usize) -> usize {
        let i = level.saturating_sub(self.finest_level);
        self.max_iterations
            .get(i)
            .or(self.max_iterations.last())
            .copied()
            .unwrap_or(20)
    }
}
