//! The criterion that makes keyframes (ALGORITHM.md §3).

use cnnslam_core::Pose;
use cnnslam_tracking::{KeyframeReference, Pyramid};

use crate::config::{KeyframeConfig, SlamConfig};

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

/// The keyframe score a camera at `frame_from_keyframe` would have against the keyframe of
/// `reference`, its usage predicted from the share of the keyframe's points in view at the
/// coarsest tracked level of `pyramid` (an image of the same camera): how keyframe reuse and the
/// pose graph's candidates rank old keyframes without tracking against each. `None` when the
/// pyramid lacks that level.
#[must_use]
pub fn predicted_score(
    reference: &KeyframeReference,
    pyramid: &Pyramid,
    frame_from_keyframe: &Pose,
    config: &SlamConfig,
) -> Option<f64> {
    let widths: Vec<usize> = pyramid.levels.iter().map(|l| l.image.width).collect();
    let (_, level) = config.tracker.tracked_levels(&widths);
    let k = &pyramid.levels.get(level)?.intrinsics;
    let usage = reference.visible_share(level, k, frame_from_keyframe);
    Some(keyframe_score(
        &frame_from_keyframe.inverse(),
        reference.mean_inverse_depth,
        usage,
        &config.keyframes,
    ))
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
            final_ratio: 0.5,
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
