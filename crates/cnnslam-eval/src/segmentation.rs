//! Semantic segmentation scores against ground-truth label images (dissertation §4.5.3): pixel
//! accuracy, mean class accuracy, mean IoU and frequency-weighted IoU, from a confusion matrix.

use cnnslam_core::{LabelImage, SemanticClass};
use serde::Serialize;

use crate::error::{check_same_size, EvalError};

const N: usize = SemanticClass::ALL.len();

/// Rows: true class; columns: predicted class, plus a last column for "no prediction" (255 or
/// an unknown id), which counts as wrong. Pixels without a true class are not counted.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ConfusionMatrix {
    pub counts: [[u64; N + 1]; N],
}

/// The scores of a confusion matrix; classes absent from the ground truth are left out of the
/// means.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SegmentationMetrics {
    pub pixel_accuracy: f64,
    pub mean_class_accuracy: f64,
    pub mean_iou: f64,
    pub frequency_weighted_iou: f64,
    /// Per class (floor, wall, large structure, small structure): IoU, or `None` if absent.
    pub class_iou: [Option<f64>; N],
    pub pixels: u64,
}

impl ConfusionMatrix {
    /// Adds one label image pair.
    pub fn add(
        &mut self,
        predicted: &LabelImage,
        truth: &LabelImage,
        what: &str,
    ) -> Result<(), EvalError> {
        check_same_size(predicted.dimensions(), truth.dimensions(), what)?;
        for (p, t) in predicted.pixels().zip(truth.pixels()) {
            let Some(t) = SemanticClass::from_id(t.0[0]) else {
                continue;
            };
            let column = SemanticClass::from_id(p.0[0]).map_or(N, |c| usize::from(c.id()));
            self.counts[usize::from(t.id())][column] += 1;
        }
        Ok(())
    }

    /// Pixel accuracy `Σ n_ii / Σ t_i`, mean class accuracy `mean_i n_ii / t_i`, mean IoU
    /// `mean_i n_ii / (t_i + Σ_j n_ji − n_ii)` and frequency-weighted IoU `Σ_i (t_i / Σ t) IoU_i`
    /// (Long et al., CVPR 2015, §5).
    #[must_use]
    pub fn metrics(&self) -> SegmentationMetrics {
        let truth: Vec<u64> = self.counts.iter().map(|row| row.iter().sum()).collect();
        let predicted: Vec<u64> = (0..N)
            .map(|j| self.counts.iter().map(|row| row[j]).sum())
            .collect();
        let total: u64 = truth.iter().sum();
        let correct: u64 = (0..N).map(|i| self.counts[i][i]).sum();
        #[expect(clippy::cast_precision_loss)]
        let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        let present: Vec<usize> = (0..N).filter(|&i| truth[i] > 0).collect();
        let mut class_iou = [None; N];
        for &i in &present {
            class_iou[i] = Some(ratio(
                self.counts[i][i],
                truth[i] + predicted[i] - self.counts[i][i],
            ));
        }
        #[expect(clippy::cast_precision_loss)]
        let mean = |v: Vec<f64>| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        SegmentationMetrics {
            pixel_accuracy: ratio(correct, total),
            mean_class_accuracy: mean(
                present
                    .iter()
                    .map(|&i| ratio(self.counts[i][i], truth[i]))
                    .collect(),
            ),
            mean_iou: mean(present.iter().filter_map(|&i| class_iou[i]).collect()),
            frequency_weighted_iou: present
                .iter()
                .map(|&i| ratio(truth[i], total) * class_iou[i].unwrap_or(0.0))
                .sum(),
            class_iou,
            pixels: total,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cnnslam_core::LABEL_NONE as NONE;

    #[test]
    fn scores_on_a_constructed_case() {
        // Truth: 4 floor, 2 wall, 2 none. Prediction: 3 floor right, 1 floor as wall,
        // 1 wall right, 1 wall missing.
        let truth = LabelImage::from_raw(8, 1, vec![0, 0, 0, 0, 1, 1, NONE, NONE]).expect("8x1");
        let predicted = LabelImage::from_raw(8, 1, vec![0, 0, 0, 1, 1, NONE, 2, 3]).expect("8x1");
        let mut m = ConfusionMatrix::default();
        m.add(&predicted, &truth, "t").expect("same size");
        let s = m.metrics();
        assert_eq!(s.pixels, 6);
        assert!((s.pixel_accuracy - 4.0 / 6.0).abs() < 1e-12);
        assert!((s.mean_class_accuracy - (0.75 + 0.5) / 2.0).abs() < 1e-12);
        // IoU floor = 3 / (4 + 3 − 3) = 0.75; wall = 1 / (2 + 2 − 1) = 1/3.
        assert!((s.class_iou[0].expect("floor") - 0.75).abs() < 1e-12);
        assert!((s.class_iou[1].expect("wall") - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.class_iou[2], None);
        assert!((s.mean_iou - (0.75 + 1.0 / 3.0) / 2.0).abs() < 1e-12);
        assert!((s.frequency_weighted_iou - (4.0 / 6.0 * 0.75 + 2.0 / 6.0 / 3.0)).abs() < 1e-12);
    }
}
