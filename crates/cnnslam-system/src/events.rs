//! What the threads report while the system runs ([`Event`]), in order per thread. Imports
//! nothing else of the crate.

use std::sync::Arc;

use cnnslam_core::{Frame, Pose};
use cnnslam_mapping::semantic::ClassEvidence;
use cnnslam_mapping::stereo::RefineStats;
use cnnslam_tracking::TrackResult;
use image::RgbImage;
use serde::Serialize;

/// What was tracked for one frame.
#[derive(Clone, Debug, Serialize)]
pub struct FrameResult {
    pub index: usize,
    pub timestamp: f64,
    /// The camera's pose: its keyframe's final pose composed with `keyframe_from_frame` once
    /// the run is over; as the tracker first estimated it while the run goes on.
    #[serde(skip)]
    pub world_from_camera: Pose,
    /// The tracker's first estimate (`trajectory_odometry.txt`): before the pose graph moved
    /// any keyframe.
    #[serde(skip)]
    pub odometry: Pose,
    /// The keyframe it was tracked against, and its pose relative to it.
    pub keyframe: usize,
    #[serde(skip)]
    pub keyframe_from_frame: Pose,
    /// Good / (good + bad) residuals: the share that are not gross errors (the tracking
    /// quality), and good residuals as a share of the finest tracked level's pixels.
    pub good_ratio: f64,
    pub good_share: f64,
    /// The share inside the Huber threshold (how closely the frame matches), and the
    /// normalised cross-correlation of keyframe and frame intensities at the tracked points.
    pub inlier_ratio: f64,
    pub correlation: f64,
    /// The frame's mean intensity over the keyframe's at the tracked points (an exposure
    /// change, whatever the brightness model; `tracking.auto_exposure`).
    pub intensity_ratio: f64,
    /// Share of the keyframe's points inside this frame.
    pub usage: f64,
    pub iterations: usize,
    /// Mean weighted squared photometric residual at the finest level (0 for keyframes).
    pub residual: f64,
    /// Whether tracking passed the quality checks.
    pub ok: bool,
    /// No pose could be trusted: the frame is lost (absent from the trajectory; its pose
    /// fields hold the tracker's last guess, for diagnosis only).
    pub lost: bool,
    pub keyframe_score: f64,
    /// Estimated brightness change from the keyframe, `I ≈ a · I_keyframe + b` (1, 0 unless
    /// affine brightness is estimated).
    pub brightness_gain: f32,
    pub brightness_offset: f32,
    #[serde(skip)]
    pub track_secs: f64,
}

/// Reported while the system runs, in order per thread.
#[derive(Clone, Debug)]
pub enum Event {
    Frame(FrameResult),
    /// A new keyframe.
    Keyframe(KeyframeRecord),
    /// A keyframe's final depth, when the next one replaced it or the run ended.
    KeyframeDepth(Box<KeyframeDepth>),
    /// The current keyframe's depth as it is now: when it is made and every
    /// [`RunOptions::keyframe_updates`] refinements (for live views; not kept in [`RunOutput`]).
    KeyframeUpdate(Box<KeyframeDepth>),
    /// One frame refined its keyframe by stereo.
    Refinement(Refinement),
    /// What making a keyframe cost.
    KeyframeTiming(KeyframeTiming),
    /// The pose graph took a finished keyframe: its new edges and every keyframe's pose after
    /// the optimisation.
    Graph(Box<GraphReport>),
}

/// Why the pose graph has an edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeKind {
    /// The keyframe and its parent, aligned again both ways with their final depth.
    Parent,
    /// The same when that check failed: the tracker's alignment as it was.
    Tracked,
    /// A nearby keyframe of similar viewpoint.
    Neighbour,
    /// A keyframe far back in the graph, near in the current estimate: a revisited place.
    Loop,
}

/// One edge of the pose graph (`run.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EdgeRecord {
    pub from: usize,
    pub to: usize,
    pub kind: EdgeKind,
    /// The two keyframes' timestamps.
    pub from_timestamp: f64,
    pub to_timestamp: f64,
}

/// What the pose graph did with one finished keyframe.
#[derive(Clone, Debug)]
pub struct GraphReport {
    pub keyframe: usize,
    pub edges: Vec<EdgeRecord>,
    /// Candidates aligned both ways and refused (the two directions disagreed or a check
    /// failed).
    pub rejected: usize,
    pub poses: Vec<(usize, Pose)>,
    pub iterations: usize,
    pub secs: f64,
}

/// Seconds spent on one new keyframe.
#[derive(Clone, Copy, Debug)]
pub struct KeyframeTiming {
    pub id: usize,
    /// The keyframe's frame and its timestamp.
    pub frame_index: usize,
    pub timestamp: f64,
    /// The depth predictor, on the predictor worker.
    pub prediction_secs: f64,
    /// Focal rescale, propagation, fusion and tracking points, on the mapping thread.
    pub fusion_secs: f64,
}

/// What one stereo refinement did.
#[derive(Clone, Copy, Debug)]
pub struct Refinement {
    pub frame_index: usize,
    pub timestamp: f64,
    pub keyframe: usize,
    pub secs: f64,
    /// Pixels searched and observations fused.
    pub searched: usize,
    pub fused: usize,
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
    /// The prediction as the keyframe got it (after eq. 5.5), m; empty when the map was made
    /// without one (`mapping.cnn` off: the stereo-only baseline).
    pub prediction: Vec<f32>,
    /// The fused labels: each pixel's most probable class under the class evidence of every
    /// keyframe so far that saw its point (§5.3.4), if the prediction gave labels.
    pub labels: Option<Vec<u8>>,
    /// The keyframe's own prediction's most probable class per pixel.
    pub predicted_labels: Option<Vec<u8>>,
    /// The class evidence the fused labels come from.
    pub evidence: Option<Arc<ClassEvidence>>,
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
        #[expect(clippy::cast_precision_loss)]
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

impl FrameResult {
    /// The result of a frame that became `keyframe` at the origin without being tracked (the
    /// first frame): identity pose, every quality measure perfect.
    #[must_use]
    pub fn keyframe(index: usize, timestamp: f64, keyframe: usize, secs: f64) -> Self {
        Self {
            index,
            timestamp,
            world_from_camera: Pose::identity(),
            odometry: Pose::identity(),
            keyframe,
            keyframe_from_frame: Pose::identity(),
            good_ratio: 1.0,
            good_share: 1.0,
            inlier_ratio: 1.0,
            correlation: 1.0,
            intensity_ratio: 1.0,
            usage: 1.0,
            iterations: 0,
            residual: 0.0,
            ok: true,
            lost: false,
            keyframe_score: 0.0,
            brightness_gain: 1.0,
            brightness_offset: 0.0,
            track_secs: secs,
        }
    }

    #[must_use]
    pub fn tracked(
        frame: &Frame,
        keyframe: usize,
        world_from_camera: Pose,
        r: &TrackResult,
        score: f64,
        secs: f64,
    ) -> Self {
        Self {
            index: frame.index,
            timestamp: frame.timestamp,
            world_from_camera,
            odometry: world_from_camera,
            keyframe,
            keyframe_from_frame: r.pose.inverse(),
            good_ratio: r.good_ratio,
            good_share: r.good_share,
            inlier_ratio: r.inlier_ratio,
            correlation: r.correlation,
            intensity_ratio: r.intensity_ratio,
            usage: r.usage,
            iterations: r.iterations,
            residual: r.error,
            ok: r.ok,
            lost: false,
            keyframe_score: score,
            brightness_gain: r.brightness.a,
            brightness_offset: r.brightness.b,
            track_secs: secs,
        }
    }
}
