//! Keyframes and the criterion that makes them (ALGORITHM.md §3).

use std::sync::Arc;

use cnnslam_core::Pose;
use cnnslam_mapping::stereo::RefineStats;
use cnnslam_tracking::KeyframeReference;
use image::RgbImage;
use serde::Serialize;

use crate::config::KeyframeConfig;

/// A keyframe as the tracker uses it. Built by the mapping thread, shared read-only; a refined
/// keyframe arrives as a new value with the same id.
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
    /// Its tracking points at every level, from its current (regularised) depth.
    pub reference: KeyframeReference,
    /// Whether its depth is exact (ground truth taken as it is).
    pub exact_depth: bool,
}

/// A keyframe's depth: when the mapping thread is done with it (the next keyframe replaced it,
/// or the run ended), what `RUN_DIR/keyframes/` holds; or as it is during refinement.
#[derive(Clone, Debug)]
pub struct KeyframeDepth {
    pub id: usize,
    pub timestamp: f64,
    /// The last frame that refined it (its own frame before the first refinement), and that
    /// frame's timestamp: when this depth holds.
    pub frame_index: usize,
    pub frame_timestamp: f64,
    pub world_from_keyframe: Pose,
    /// The keyframe's colour image (shared, not copied, between reports).
    pub rgb: Arc<RgbImage>,
    pub width: usize,
    pub height: usize,
    /// Final depth (m, 0 = none) and its standard deviation (m).
    pub depth: Vec<f32>,
    pub sigma: Vec<f32>,
    /// The prediction as the keyframe got it (after eq. 5.5), m.
    pub prediction: Vec<f32>,
    /// The prediction's most probable class per pixel, if it gave labels.
    pub labels: Option<Vec<u8>>,
    /// Frames that refined it, and what stereo did over all of them.
    pub refinements: usize,
    pub stereo: RefineStats,
}

/// What `run.json` reports of a keyframe's depth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KeyframeDepthRecord {
    pub id: usize,
    pub timestamp: f64,
    pub refinements: usize,
    /// Share of pixels with depth.
    pub density: f64,
    pub stereo_searched: usize,
    pub stereo_fused: usize,
    pub stereo_created: usize,
    pub stereo_inconsistent: usize,
    pub stereo_unmatched: usize,
    pub stereo_dropped: usize,
}

impl KeyframeDepth {
    #[must_use]
    pub fn record(&self) -> KeyframeDepthRecord {
        let with_depth = self.depth.iter().filter(|&&d| d > 0.0).count();
        #[allow(clippy::cast_precision_loss)]
        let density = with_depth as f64 / self.depth.len().max(1) as f64;
        KeyframeDepthRecord {
            id: self.id,
            timestamp: self.timestamp,
            refinements: self.refinements,
            density,
            stereo_searched: self.stereo.searched,
            stereo_fused: self.stereo.fused,
            stereo_created: self.stereo.created,
            stereo_inconsistent: self.stereo.inconsistent,
            stereo_unmatched: self.stereo.unmatched,
            stereo_dropped: self.stereo.dropped,
        }
    }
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
