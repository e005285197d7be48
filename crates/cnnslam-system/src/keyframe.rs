//! The criterion that makes keyframes (ALGORITHM.md §3).

use cnnslam_core::Pose;

use crate::config::KeyframeConfig;

/// LSD-SLAM's keyframe score (ALGORITHM.md §3):
///
/// ```text
/// d = t · mean_inverse_depth(k),   score = w_dist² ‖d‖² + w_usage² (1 − usage)²
/// ```
///
/// with `t` the frame's position in the keyframe's camera frame and `usage` the share of the
/// keyframe's points still inside the frame. A new keyframe is made when it exceeds the threshold.
#[must_use]
pub fn keyframe_score(
    keyframe_from_frame: &Pose,
    mean_inverse_depth: f64,
    usage: f64,
    config: &KeyframeConfig,
) -> f64 {
    let d = keyframe_from_frame.translation.vector.norm() * mean_inverse_depth;
    (config.distance_weight * d).powi(2) + (config.usage_weight * (1.0 - usage)).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;

    #[test]
    fn score_grows_with_distance_and_lost_usage() {
        let c = KeyframeConfig {
            distance_weight: 4.0,
            usage_weight: 3.0,
            threshold: 1.0,
            exact_depth_threshold: 2.0,
            quality_ratio: 0.7,
            reuse: true,
            reuse_ratio: 0.5,
            reuse_correlation: 0.94,
        };
        let at = |x: f64| {
            Pose::from_parts(
                Translation3::new(x, 0.0, 0.0),
                nalgebra::UnitQuaternion::identity(),
            )
        };
        assert_eq!(keyframe_score(&at(0.0), 0.5, 1.0, &c), 0.0);
        // 0.5 m at mean depth 2 m: d = 0.25, (4 · 0.25)² = 1.
        assert!((keyframe_score(&at(0.5), 0.5, 1.0, &c) - 1.0).abs() < 1e-12);
        // A third of the points lost: (3 · 1/3)² = 1.
        assert!((keyframe_score(&at(0.0), 0.5, 2.0 / 3.0, &c) - 1.0).abs() < 1e-12);
    }
}
