//! Every finished keyframe, by id, with its current pose.
//!
//! A pose is a similarity ([`Sim3`]): scale 1 where keyframe depth is metric, the keyframe's
//! depth units in world units where it is not (the stereo-only baseline's Sim(3) graph).

use std::collections::BTreeMap;
use std::sync::Arc;

use cnnslam_core::{Pose, Sim3};
use cnnslam_tracking::Pyramid;

use crate::keyframe::Keyframe;

/// A finished keyframe: its final tracking points (the keyframe) and its image pyramid, so that
/// other keyframes can be aligned against it and it against them.
#[derive(Debug)]
pub struct StoredKeyframe {
    pub keyframe: Arc<Keyframe>,
    pub pyramid: Pyramid,
}

/// The finished keyframes and their current poses (`world_from_keyframe`).
#[derive(Debug, Default)]
pub struct KeyframeDatabase {
    keyframes: BTreeMap<usize, Arc<StoredKeyframe>>,
    poses: BTreeMap<usize, Sim3>,
}

impl KeyframeDatabase {
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds (or replaces) a keyframe at `pose`.
    pub fn insert(&mut self, stored: StoredKeyframe, pose: Sim3) {
        let id = stored.keyframe.id;
        self.keyframes.insert(id, Arc::new(stored));
        self.poses.insert(id, pose);
    }

    #[must_use]
    pub fn get(&self, id: usize) -> Option<&Arc<StoredKeyframe>> {
        self.keyframes.get(&id)
    }

    #[must_use]
    pub fn pose(&self, id: usize) -> Option<Sim3> {
        self.poses.get(&id).copied()
    }

    /// Moves keyframe `id` (a pose-graph result); unknown ids are ignored.
    pub fn set_pose(&mut self, id: usize, pose: Sim3) {
        if let Some(p) = self.poses.get_mut(&id) {
            *p = pose;
        }
    }

    #[must_use]
    pub fn len(&self) -> usize {
        self.keyframes.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.keyframes.is_empty()
    }

    /// All keyframes in id order with their poses.
    pub fn iter(&self) -> impl Iterator<Item = (&Arc<StoredKeyframe>, Sim3)> {
        self.keyframes
            .iter()
            .filter_map(|(id, k)| self.poses.get(id).map(|p| (k, *p)))
    }

    /// The current poses by id.
    #[must_use]
    pub fn poses(&self) -> &BTreeMap<usize, Sim3> {
        &self.poses
    }

    /// The current poses' rigid parts by id: the cameras' poses (a camera has no scale).
    #[must_use]
    pub fn rigid_poses(&self) -> BTreeMap<usize, Pose> {
        self.poses.iter().map(|(&id, p)| (id, p.rigid)).collect()
    }
}
