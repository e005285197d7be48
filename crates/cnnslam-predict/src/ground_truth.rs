//! `--depth gt`: the dataset's own depth and labels.

use cnnslam_core::{Frame, Intrinsics};

use crate::{one_hot, DepthPredictor, DepthValues, PredictError, Prediction};

/// The frame's ground-truth depth (and labels, when the dataset has them), "trained" for this
/// very camera (`f_train = f_x`, so eq. 5.5 changes nothing), exact up to an inverse-depth
/// standard deviation (a depth error growing with z², as a structured-light sensor's does).
#[derive(Clone, Copy, Debug)]
pub struct GroundTruth {
    pub inverse_depth_sigma: f32,
}

/// The frame's depth in metres (0 = none), or the error that names the predictor.
pub(crate) fn ground_truth_depth(
    frame: &Frame,
    predictor: &'static str,
) -> Result<Vec<f32>, PredictError> {
    let depth = frame.depth.as_ref().ok_or(PredictError::NoGroundTruth {
        predictor,
        index: frame.index,
        timestamp: frame.timestamp,
    })?;
    Ok(depth
        .pixels()
        .map(|d| {
            if d.0[0] > 0.0 && d.0[0].is_finite() {
                d.0[0]
            } else {
                0.0
            }
        })
        .collect())
}

impl DepthPredictor for GroundTruth {
    fn name(&self) -> &str {
        "gt"
    }

    fn needs_depth(&self) -> bool {
        true
    }

    fn predict(&self, frame: &Frame, k: &Intrinsics) -> Result<Prediction, PredictError> {
        Ok(Prediction {
            width: frame.rgb.width() as usize,
            height: frame.rgb.height() as usize,
            depth: ground_truth_depth(frame, "gt")?,
            classes: frame.labels.as_ref().map(one_hot),
            f_train: k.fx,
            exact_inverse_depth_sigma: Some(self.inverse_depth_sigma),
            values: DepthValues::Metric,
        })
    }
}
