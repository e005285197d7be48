//! Depth from one predictor, labels from another (`--depth … --labels …`): one network may give
//! both, or a depth network may be paired with ground-truth labels or another segmenter.

use cnnslam_core::{Frame, Intrinsics};

use crate::{DepthPredictor, PredictError, Prediction};

/// Where a keyframe's class probabilities come from.
pub enum LabelSource {
    /// Whatever the depth predictor gives (possibly none).
    Depth,
    /// No labels.
    None,
    /// This predictor's classes (its depth is not used).
    Other(Box<dyn DepthPredictor>),
}

/// The depth of `depth`, the classes of `labels`.
pub struct WithLabels {
    pub depth: Box<dyn DepthPredictor>,
    pub labels: LabelSource,
}

impl DepthPredictor for WithLabels {
    fn name(&self) -> &str {
        self.depth.name()
    }

    fn needs_depth(&self) -> bool {
        self.depth.needs_depth() || matches!(&self.labels, LabelSource::Other(p) if p.needs_depth())
    }

    fn predict(&self, frame: &Frame, k: &Intrinsics) -> Result<Prediction, PredictError> {
        let mut prediction = self.depth.predict(frame, k)?;
        match &self.labels {
            LabelSource::Depth => {}
            LabelSource::None => prediction.classes = None,
            LabelSource::Other(p) => {
                let labels = p.predict(frame, k)?;
                if (labels.width, labels.height) != (prediction.width, prediction.height) {
                    return Err(PredictError::Mismatch(format!(
                        "frame {}: labels from {} are {}×{}, depth from {} is {}×{}",
                        frame.index,
                        p.name(),
                        labels.width,
                        labels.height,
                        self.depth.name(),
                        prediction.width,
                        prediction.height
                    )));
                }
                prediction.classes = labels.classes;
            }
        }
        Ok(prediction)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DepthValues, GroundTruth};
    use cnnslam_core::{DepthImage, LabelImage};

    struct Constant(f32);

    impl DepthPredictor for Constant {
        fn name(&self) -> &str {
            "constant"
        }
        fn predict(&self, frame: &Frame, k: &Intrinsics) -> Result<Prediction, PredictError> {
            let (w, h) = (frame.rgb.width() as usize, frame.rgb.height() as usize);
            Ok(Prediction {
                width: w,
                height: h,
                depth: vec![self.0; w * h],
                classes: Some(vec![[1.0, 0.0, 0.0, 0.0]; w * h]),
                f_train: k.fx,
                exact_inverse_depth_sigma: None,
                values: DepthValues::Metric,
            })
        }
    }

    #[test]
    fn depth_from_one_labels_from_another() {
        let frame = Frame {
            index: 0,
            timestamp: 0.0,
            name: String::new(),
            rgb: image::RgbImage::new(4, 3),
            depth: Some(DepthImage::from_pixel(4, 3, image::Luma([2.0]))),
            labels: Some(LabelImage::from_pixel(4, 3, image::Luma([1]))),
            world_from_camera: None,
        };
        let k = Intrinsics {
            fx: 4.0,
            fy: 4.0,
            cx: 2.0,
            cy: 1.5,
            width: 4,
            height: 3,
        };
        let gt = || {
            Box::new(GroundTruth {
                inverse_depth_sigma: 0.01,
            })
        };
        let combined = WithLabels {
            depth: Box::new(Constant(3.0)),
            labels: LabelSource::Other(gt()),
        };
        let p = combined.predict(&frame, &k).expect("predict");
        assert_eq!(p.depth[0], 3.0, "depth of the depth predictor");
        assert_eq!(
            p.classes.expect("labels")[0],
            [0.0, 1.0, 0.0, 0.0],
            "labels of gt"
        );
        let none = WithLabels {
            depth: Box::new(Constant(3.0)),
            labels: LabelSource::None,
        };
        assert!(none.predict(&frame, &k).expect("predict").classes.is_none());
        let own = WithLabels {
            depth: Box::new(Constant(3.0)),
            labels: LabelSource::Depth,
        };
        assert_eq!(
            own.predict(&frame, &k).expect("p").classes.expect("l")[0][0],
            1.0
        );
    }
}
