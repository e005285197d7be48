//! Where keyframe depth comes from. Until the network exists (a later issue), the dataset's
//! ground truth (`--depth gt`), which makes tracking testable on its own.

use cnnslam_core::Frame;

use crate::error::SystemError;

/// Gives a new keyframe its dense inverse depth and variance. Runs on the mapping thread, never
/// on the tracking thread.
pub trait DepthSource: Send {
    /// A short name for reports (`gt`, …).
    fn name(&self) -> &str;
    /// Inverse depth (1/m, 0 = unknown) and its variance, row-major at the frame's resolution.
    fn keyframe_depth(&self, frame: &Frame) -> Result<(Vec<f32>, Vec<f32>), SystemError>;
}

/// The frame's ground-truth depth, with a fixed inverse-depth standard deviation.
#[derive(Clone, Debug)]
pub struct GroundTruthDepth {
    pub inverse_depth_sigma: f32,
}

impl DepthSource for GroundTruthDepth {
    fn name(&self) -> &str {
        "gt"
    }

    fn keyframe_depth(&self, frame: &Frame) -> Result<(Vec<f32>, Vec<f32>), SystemError> {
        let depth = frame.depth.as_ref().ok_or_else(|| SystemError::Depth {
            source_name: "gt".into(),
            message: format!("frame {} (t = {:.6}) has no ground-truth depth; --depth gt needs a dataset with depth", frame.index, frame.timestamp),
        })?;
        let inverse: Vec<f32> = depth
            .pixels()
            .map(|d| {
                if d.0[0] > 0.0 && d.0[0].is_finite() {
                    1.0 / d.0[0]
                } else {
                    0.0
                }
            })
            .collect();
        let variance = vec![self.inverse_depth_sigma * self.inverse_depth_sigma; inverse.len()];
        Ok((inverse, variance))
    }
}
