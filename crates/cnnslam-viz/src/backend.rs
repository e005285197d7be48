//! What every visualisation output does with a run.

use std::sync::Arc;

use cnnslam_core::{Intrinsics, Pose};
use cnnslam_system::Event;

use crate::points::MapPoints;
use image::RgbImage;

use crate::error::VizError;

/// What is known of a run before its first frame.
#[derive(Clone, Debug)]
pub struct RunStart {
    /// A name for the recording (the dataset folder).
    pub name: String,
    pub intrinsics: Intrinsics,
    /// Ground-truth camera-to-world poses with their timestamps (empty when unknown).
    pub ground_truth: Vec<(f64, Pose)>,
}

/// One output (a Rerun stream, an MCAP file). Called on the sink thread only, in the order
/// the run reported things.
pub trait Backend: Send {
    fn start(&mut self, run: &RunStart) -> Result<(), VizError>;
    /// A frame's colour image as it was read (may be skipped when the sink is behind).
    fn image(&mut self, index: usize, timestamp: f64, rgb: &Arc<RgbImage>) -> Result<(), VizError>;
    fn event(&mut self, event: &Event) -> Result<(), VizError>;
    /// The run's semantic map (`map.ply`'s points) in the world frame, once, after the last
    /// event: the labels fused over every keyframe that saw a point, revisits included.
    fn map(&mut self, map: &MapPoints) -> Result<(), VizError>;
    /// The run is over: write what is pending and close.
    fn finish(&mut self) -> Result<(), VizError>;
}
