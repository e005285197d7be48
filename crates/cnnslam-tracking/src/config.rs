//! Tracker settings; defaults are LSD-SLAM's (ALGORITHM.md §2), to be tuned by measurement.

use serde::{Deserialize, Serialize};

/// Settings of [`crate::track`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Pyramid levels below the input (each a 2×2 mean of the finer one).
    pub pyramid_levels: usize,
    /// Tracking ends at the first level at most this wide (LSD-SLAM stops at half resolution:
    /// 320 for 640×480 input) …
    pub finest_width: usize,
    /// … and starts at the coarsest level at least this wide.
    pub coarsest_width: usize,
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
    /// A residual is a gross error, "bad", when `r² ≥ gross_error_constant +
    /// gross_error_gradient_weight · ‖∇I‖²` (LSD-SLAM's 40² and 0.5²; intensities 0–255, the
    /// gradient per pixel of the level); every other residual is "good".
    pub gross_error_constant: f32,
    pub gross_error_gradient_weight: f32,
    /// Tracking is good when good pixels exceed this share of the finest tracked level …
    pub min_good_share: f64,
    /// … and good / (good + bad) exceeds this …
    pub min_good_ratio: f64,
    /// … and the keyframe's and the frame's intensities at the tracked points correlate
    /// better than this (normalised cross-correlation).
    pub min_correlation: f64,
    /// Estimate an affine brightness change `a·I + b` between keyframe and frame.
    pub affine_brightness: bool,
    /// With `affine_brightness`, estimate the offset `b` as well as the gain `a`; without it
    /// the change is a gain alone, as an exposure change is in gamma-encoded intensities
    /// (`(e·L)^(1/γ) = e^(1/γ) · L^(1/γ)`) until they clip.
    pub brightness_offset: bool,
    /// With `affine_brightness`, how firmly each alignment holds the brightness change near
    /// where it started (the last trusted frame's): the weight `λ_a` per residual in view of
    /// the prior on the gain, `λ_a · 10⁻⁴` on the offset ([`crate::track`]'s
    /// `brightness_prior`); 0: none.
    pub brightness_prior: f64,
    /// How firmly [`crate::track_near`] holds the camera's centre (in its keyframe's
    /// coordinates) near the motion model's prediction: the weight `λ_t` per residual in view,
    /// per square metre, of its motion prior. A hand-held camera does not change its velocity
    /// by metres per second within a frame, and depth that is wrong lets a translation stand in
    /// for a fast rotation; 0: none.
    pub motion_prior: f64,
    /// Warp each point to the pose of the frame row it lands in, and the keyframe's points
    /// from their rows' poses, when the camera has a rolling shutter (its calibration's
    /// `rolling_shutter_secs`), at the velocities the frame's [`crate::Pyramid::shutter`]
    /// gives.
    pub rolling_shutter: bool,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            pyramid_levels: 5,
            finest_width: 320,
            coarsest_width: 40,
            max_iterations: vec![20, 50, 100, 100],
            min_gradient: 5.0,
            photometric_variance: 16.0,
            huber_threshold: 1.5,
            convergence_ratio: 0.999,
            convergence_step: 1e-8,
            lambda_initial: 0.2,
            gross_error_constant: 1600.0,
            gross_error_gradient_weight: 0.25,
            min_good_share: 0.04,
            min_good_ratio: 0.5,
            min_correlation: 0.5,
            affine_brightness: false,
            brightness_offset: true,
            brightness_prior: 30.0,
            motion_prior: 0.0,
            rolling_shutter: true,
        }
    }
}

impl TrackerConfig {
    /// The levels tracked, finest and coarsest, for a pyramid with these level widths.
    #[must_use]
    pub fn tracked_levels(&self, widths: &[usize]) -> (usize, usize) {
        let last = widths.len().saturating_sub(1);
        let finest = widths
            .iter()
            .position(|&w| w <= self.finest_width)
            .unwrap_or(last);
        let coarsest = widths
            .iter()
            .rposition(|&w| w >= self.coarsest_width)
            .unwrap_or(0)
            .max(finest);
        (finest, coarsest)
    }

    /// Most iterations at `level`, `finest` being the finest level tracked.
    #[must_use]
    pub fn iterations_at(&self, level: usize, finest: usize) -> usize {
        let i = level.saturating_sub(finest);
        self.max_iterations
            .get(i)
            .or(self.max_iterations.last())
            .copied()
            .unwrap_or(20)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracked_levels_follow_the_input_size() {
        let c = TrackerConfig::default();
        assert_eq!(c.tracked_levels(&[640, 320, 160, 80, 40]), (1, 4));
        assert_eq!(c.tracked_levels(&[320, 160, 80, 40, 20]), (0, 3));
        assert_eq!(c.tracked_levels(&[1280, 640, 320, 160, 80]), (2, 4));
        assert_eq!(c.tracked_levels(&[64, 32]), (0, 0));
    }
}
