//! A stand-in for relative depth networks (`--depth affine:SOURCE`): another predictor's metric
//! depth `z` given out as `v = a · (1/z + b · m)`, with `m` the image's median inverse depth and
//! a random scale `a` and shift `b` drawn per keyframe, so that nothing of the metric scale
//! survives. It tests the alignment of `affine-inverse` predictions to the map the way a
//! MiDaS-like network would exercise it, with ground truth's error character under control.

use cnnslam_core::{Frame, Intrinsics};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::{DepthPredictor, DepthValues, PredictError, Prediction};

/// Wraps a metric predictor and hides its scale and shift.
pub struct AffineStandIn {
    pub inner: Box<dyn DepthPredictor>,
    /// With the frame index, picks each keyframe's scale and shift.
    pub seed: u64,
}

/// The scale is drawn log-uniformly in `[1/SCALE_SPREAD, SCALE_SPREAD]`.
const SCALE_SPREAD: f32 = 10.0;
/// The shift, as a share of the median inverse depth.
const SHIFT_RANGE: std::ops::RangeInclusive<f32> = -0.3..=0.5;

impl AffineStandIn {
    /// The scale `a` and shift share `b` of frame `index`.
    #[must_use]
    pub fn scale_and_shift(&self, index: usize) -> (f32, f32) {
        let mut rng = Pcg64Mcg::seed_from_u64(self.seed ^ (index as u64).wrapping_mul(0x9E37_79B9));
        let spread = SCALE_SPREAD.ln();
        (
            rng.random_range(-spread..=spread).exp(),
            rng.random_range(SHIFT_RANGE),
        )
    }
}

impl DepthPredictor for AffineStandIn {
    fn name(&self) -> &str {
        "affine"
    }

    fn needs_depth(&self) -> bool {
        self.inner.needs_depth()
    }

    fn predict(&self, frame: &Frame, k: &Intrinsics) -> Result<Prediction, PredictError> {
        let mut prediction = self.inner.predict(frame, k)?;
        if prediction.values != DepthValues::Metric {
            return Err(PredictError::Mismatch(format!(
                "affine:{} gives relative depth already",
                self.inner.name()
            )));
        }
        let mut inverse: Vec<f32> = prediction
            .depth
            .iter()
            .filter(|&&z| z > 0.0)
            .map(|z| 1.0 / z)
            .collect();
        if inverse.is_empty() {
            return Err(PredictError::Mismatch(format!(
                "frame {}: affine:{} predicted no depth",
                frame.index,
                self.inner.name()
            )));
        }
        let mid = inverse.len() / 2;
        let median = *inverse.select_nth_unstable_by(mid, f32::total_cmp).1;
        let (a, b) = self.scale_and_shift(frame.index);
        for v in &mut prediction.depth {
            // A pixel without depth stays 0 (a relative network has no such mark; the
            // alignment treats values as they come).
            if *v > 0.0 {
                *v = a * (1.0 / *v + b * median);
            }
        }
        prediction.values = DepthValues::AffineInverse;
        prediction.exact_inverse_depth_sigma = None;
        Ok(prediction)
    }
}

#[cfg(test)]
// Test arithmetic on small, known numbers: the casts cannot lose anything.
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]
mod tests {
    use super::*;
    use crate::GroundTruth;
    use cnnslam_core::DepthImage;

    fn frame(index: usize) -> Frame {
        let depth = DepthImage::from_fn(8, 6, |x, _| image::Luma([1.0 + x as f32 * 0.5]));
        Frame {
            index,
            timestamp: 0.0,
            name: String::new(),
            rgb: image::RgbImage::new(8, 6),
            depth: Some(depth),
            labels: None,
            world_from_camera: None,
        }
    }

    /// The values are an affine function of the true inverse depth with the drawn scale and
    /// shift; another keyframe gets another scale.
    #[test]
    fn values_are_the_inverse_depth_under_the_drawn_scale_and_shift() {
        let stand_in = AffineStandIn {
            inner: Box::new(GroundTruth {
                inverse_depth_sigma: 0.0,
            }),
            seed: 3,
        };
        let k = Intrinsics {
            fx: 10.0,
            fy: 10.0,
            cx: 4.0,
            cy: 3.0,
            width: 8,
            height: 6,
        };
        let p = stand_in.predict(&frame(4), &k).expect("prediction");
        assert_eq!(p.values, DepthValues::AffineInverse);
        assert!(p.exact_inverse_depth_sigma.is_none());
        let (a, b) = stand_in.scale_and_shift(4);
        // Inverse depths 1/(1 + 0.5x), x = 0..7, six pixels each: the 25th smallest of the 48
        // (the upper median) is that of x = 3.
        let median = 1.0 / 2.5;
        for (i, v) in p.depth.iter().enumerate() {
            let z = 1.0 + (i % 8) as f32 * 0.5;
            assert!((v - a * (1.0 / z + b * median)).abs() < 1e-5, "{v}");
        }
        assert_ne!(stand_in.scale_and_shift(5), (a, b));
        assert_eq!(stand_in.scale_and_shift(4), (a, b));
    }
}
