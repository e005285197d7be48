//! A keyframe as the tracker uses it.

use cnnslam_core::Pose;
use cnnslam_tracking::KeyframeReference;
use nalgebra::Matrix6;

use crate::appearance::Thumbnail;

/// How a keyframe was placed: its pose relative to the keyframe it was tracked against (its
/// parent) and the information of that alignment (the pose graph's first edge for it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParentEdge {
    pub parent: usize,
    pub parent_from_keyframe: Pose,
    /// In the tangent space of `keyframe_from_parent` (the tracker's result), which is also
    /// that of `parent_from_keyframe` perturbed on the right.
    pub information: Matrix6<f64>,
}

/// A keyframe as the tracker uses it. Built by the mapping thread, shared read-only; a refined
/// keyframe arrives as a new value with the same id.
#[derive(Debug)]
pub struct Keyframe {
    /// 0, 1, … in order of creation.
    pub id: usize,
    pub frame_index: usize,
    pub timestamp: f64,
    /// The pose the tracker gave it when it was made (its current pose, once the pose graph
    /// has moved it, is the database's and the tracker's to keep).
    pub world_from_keyframe: Pose,
    /// The keyframe it was tracked against when it was made (none for the first).
    pub parent: Option<ParentEdge>,
    /// Its tracking points at every level, from its current (regularised) depth.
    pub reference: KeyframeReference,
    /// Whether its depth is exact (ground truth taken as it is).
    pub exact_depth: bool,
    /// Its small blurry image, to find it by appearance (relocalisation).
    pub thumbnail: Option<Thumbnail>,
}

impl Keyframe {
    /// The id of its parent.
    #[must_use]
    pub fn parent_id(&self) -> Option<usize> {
        self.parent.map(|p| p.parent)
    }
}
