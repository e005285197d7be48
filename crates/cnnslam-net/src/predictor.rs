//! A network as a keyframe depth (and label) predictor: the keyframe image resized and
//! normalised as the card says, the outputs read as the card says and brought back to the
//! keyframe's resolution.

use cnnslam_core::{Frame, Intrinsics};
use cnnslam_predict::model_card::{ChannelOrder, DepthKind, Layout, ModelCard, ScoreKind};
use cnnslam_predict::{ClassProbabilities, DepthPredictor, DepthValues, PredictError, Prediction};

use crate::network::{OnnxNetwork, RawOutput};
use crate::resample::upsample_bilinear;

/// The network's input for `rgb`: resized to the card's size, each channel `(v/255 − mean) / std`,
/// in the card's channel order and layout.
#[must_use]
pub fn network_input(card: &ModelCard, rgb: &image::RgbImage) -> Vec<f32> {
    let small = card.resize_input(rgb);
    let i = &card.input;
    let n = i.width * i.height;
    let mut data = vec![0.0f32; 3 * n];
    for (p, pixel) in small.pixels().enumerate() {
        for c in 0..3 {
            let source = match i.channels {
                ChannelOrder::Rgb => c,
                ChannelOrder::Bgr => 2 - c,
            };
            let v = (f32::from(pixel.0[source]) / 255.0 - i.mean[c]) / i.std[c];
            match i.layout {
                Layout::Nchw => data[c * n + p] = v,
                Layout::Nhwc => data[p * 3 + c] = v,
            }
        }
    }
    data
}

/// Per-pixel probabilities of the four project classes from a `[1, classes, h, w]` output:
/// softmax (for logits), then each network class added to the project class it maps to.
#[must_use]
pub fn project_classes(
    output: &RawOutput,
    mapping: &[u8],
    scores: ScoreKind,
) -> Vec<ClassProbabilities> {
    let (h, w) = output.map_size().unwrap_or((0, 0));
    let n = w * h;
    (0..n)
        .map(|p| {
            let score = |k: usize| output.values[k * n + p];
            let max = (0..mapping.len())
                .map(score)
                .fold(f32::NEG_INFINITY, f32::max);
            let weights: Vec<f32> = (0..mapping.len())
                .map(|k| match scores {
                    ScoreKind::Logits => (score(k) - max).exp(),
                    ScoreKind::Probabilities => score(k).max(0.0),
                })
                .collect();
            let mut p4 = [0.0f32; 4];
            for (k, &class) in mapping.iter().enumerate() {
                if let Some(slot) = p4.get_mut(usize::from(class)) {
                    *slot += weights[k];
                }
            }
            let total: f32 = p4.iter().sum();
            if total > 0.0 {
                p4.map(|v| v / total)
            } else {
                [0.25; 4]
            }
        })
        .collect()
}

impl DepthPredictor for OnnxNetwork {
    fn name(&self) -> &str {
        &self.name
    }

    fn predict(&self, frame: &Frame, _k: &Intrinsics) -> Result<Prediction, PredictError> {
        let error = |message: String| PredictError::File {
            path: self.card.model.file.clone(),
            message,
        };
        let (width, height) = (frame.rgb.width() as usize, frame.rgb.height() as usize);
        let outputs = self
            .run(&network_input(&self.card, &frame.rgb))
            .map_err(|e| error(format!("frame {}: {e}", frame.index)))?;
        let card = &self.card;
        // Sizes were checked against the card when the network was loaded.
        let depth_out = &outputs[card.depth.output];
        let (dh, dw) = depth_out.map_size().unwrap_or((0, 0));
        // Relative networks' values stay as they are (the mapping thread aligns them).
        let values = if card.depth.kind == DepthKind::AffineInverse {
            DepthValues::AffineInverse
        } else {
            DepthValues::Metric
        };
        let metres: Vec<f32> = depth_out
            .values
            .iter()
            .map(|&v| match values {
                DepthValues::Metric => card.metres(v).max(0.0),
                DepthValues::AffineInverse => v,
            })
            .collect();
        let depth = upsample_bilinear(&metres, dw, dh, width, height);
        let classes = card.labels.as_ref().map(|l| {
            let out = &outputs[l.output];
            let (lh, lw) = out.map_size().unwrap_or((0, 0));
            let small = project_classes(out, &l.classes, l.scores);
            let planes: Vec<Vec<f32>> = (0..4)
                .map(|c| {
                    let plane: Vec<f32> = small.iter().map(|p| p[c]).collect();
                    upsample_bilinear(&plane, lw, lh, width, height)
                })
                .collect();
            (0..width * height)
                .map(|p| std::array::from_fn(|c| planes[c][p]))
                .collect()
        });
        #[expect(clippy::cast_precision_loss)]
        let f_train = card.depth.f_train * width as f64 / card.input.width as f64;
        Ok(Prediction {
            width,
            height,
            depth,
            classes,
            f_train,
            exact_inverse_depth_sigma: None,
            values,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logits_become_probabilities_of_the_project_classes() {
        // Three network classes on two pixels; network class 2 is "none" (255).
        let output = RawOutput {
            shape: vec![1, 3, 1, 2],
            values: vec![2.0, 0.0, 0.0, 2.0, 0.0, 0.0],
        };
        let p = project_classes(&output, &[1, 3, 255], ScoreKind::Logits);
        // Pixel 0: wall e² against small e⁰ (class "none" dropped).
        let e2 = 2.0f32.exp();
        assert!((p[0][1] - e2 / (e2 + 1.0)).abs() < 1e-6, "{:?}", p[0]);
        assert!((p[0][3] - 1.0 / (e2 + 1.0)).abs() < 1e-6);
        assert_eq!(p[0][0], 0.0);
        assert!((p[1][3] - e2 / (e2 + 1.0)).abs() < 1e-6, "{:?}", p[1]);
        let probs = RawOutput {
            shape: vec![1, 3, 1, 2],
            values: vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        };
        let p = project_classes(&probs, &[1, 3, 255], ScoreKind::Probabilities);
        assert_eq!(p[0], [0.25; 4], "no evidence: uniform");
    }
}
