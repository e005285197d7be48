//! Keyframes and the criterion that makes them (ALGORITHM.md §3).

use cnnslam_core::Pose;
use cnnslam_tracking::KeyframeReference;
use serde::Serialize;

use crate::config::KeyframeConfig;

/// A keyframe as the tracker uses it. Built by the mapping thread, shared read-only.
#[derive(Debug)]
pub struct Keyframe {
    /// 0, 1, … in order of creation.
    pub id: usize,
    pub frame_index: usize,
    pub timestamp: f64,
    /// Owned by the mapping thread until the pose graph exists; the tracker reads it.
    pub world_from_keyframe: Pose,
    /// The keyframe it was tracked against when it was made (none for the first).
    pub parent: Option<usize>,
    /// Inverse depth (1/m, 0 = unknown) and its variance, row-major at input resolution.
    pub inverse_depth: Vec<f32>,
    pub inverse_depth_variance: Vec<f32>,
    pub reference: KeyframeReference,
}

/// What the run reports of each keyframe (`keyframes.txt`, `run.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KeyframeRecord {
    pub id: usize,
    pub frame_index: usize,
    pub timestamp: f64,
    #[serde(skip)]
    pub world_from_keyframe: Pose,
    pub parent: Option<usize>,
    /// Tracking points at the finest tracked level.
    pub points: usize,
    pub mean_inverse_depth: f64,
}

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
