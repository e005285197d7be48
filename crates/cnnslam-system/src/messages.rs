//! What the threads send each other over their channels. Imports nothing else of the crate.

use std::collections::BTreeMap;

use cnnslam_core::{Frame, Pose};
use cnnslam_map::ParentEdge;
use cnnslam_predict::{PredictError, Prediction};
use cnnslam_tracking::{Brightness, Plane, Pyramid};
use nalgebra::Vector6;

/// A frame that is to become a keyframe, with what the tracker already computed for it.
pub struct KeyframeRequest {
    pub id: usize,
    pub frame: Frame,
    pub pyramid: Pyramid,
    /// The tracker's estimate, in the keyframe poses as the pose graph last left them.
    pub world_from_frame: Pose,
    /// How it was tracked against the keyframe it becomes the child of (none for the first).
    pub parent: Option<ParentEdge>,
    /// The tracker's current estimate of the newest keyframe before this one (the one mapping
    /// propagates depth from), which the pose graph may have moved since mapping made it.
    pub world_from_newest: Option<Pose>,
    /// The camera's velocity when the frame was taken (body twist per second, from the motion
    /// model; none before two trusted poses), for rolling-shutter stereo.
    pub velocity: Option<Vector6<f64>>,
}

/// A tracked frame for refining the keyframe it was tracked against.
pub struct TrackedFrame {
    pub frame_index: usize,
    pub timestamp: f64,
    pub keyframe: usize,
    /// Grey image at input resolution.
    pub image: Plane,
    pub frame_from_keyframe: Pose,
    /// As [`KeyframeRequest::velocity`].
    pub velocity: Option<Vector6<f64>>,
    /// The brightness change the tracker estimated from the keyframe to the frame (none
    /// without affine brightness), undone before stereo compares them zero-mean.
    pub brightness: Option<Brightness>,
}

/// A keyframe request with its prediction (or why there is none).
pub struct PredictedKeyframe {
    pub request: KeyframeRequest,
    pub prediction: Result<Prediction, PredictError>,
    pub seconds: f64,
}

/// The pose graph's keyframe poses after one optimisation (`world_from_keyframe` by id), sent
/// to tracking once per finished keyframe.
#[derive(Clone, Debug)]
pub struct PoseUpdate {
    /// The finished keyframe whose edges were just added.
    pub keyframe: usize,
    pub poses: BTreeMap<usize, Pose>,
}
