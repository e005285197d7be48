//! Held-out scores of the network with the project's own metrics (`cnnslam-eval`): each view
//! whole, padded to a multiple of the network's stride by reflection, as at inference.

use burn::prelude::*;
use burn::tensor::ops::PadMode;
use cnnslam_eval::{ConfusionMatrix, DepthAccumulator, DepthMetrics, SegmentationMetrics};
use cnnslam_mapping::fusion::focal_rescale;
use image::{GrayImage, ImageBuffer, Luma};

use crate::data::{normalise, target_pixel, View};
use crate::model::{Fcrn, STRIDE};

/// Depth and segmentation scores over a set of views.
#[derive(Debug, Clone)]
pub struct Scores {
    pub depth: DepthMetrics,
    pub segmentation: SegmentationMetrics,
}

/// The network on a whole image of any size (`[b, 3, h, w]`, normalised): reflection-padded to
/// a multiple of its stride, run, and its outputs cropped back to `h/2`×`w/2`: depth (m) and
/// class logits. What the exported ONNX graph computes.
#[must_use]
pub fn inference_forward(model: &Fcrn, image: Tensor<4>) -> (Tensor<4>, Tensor<4>) {
    let [_, _, h, w] = image.dims();
    let (pad_h, pad_w) = (
        h.next_multiple_of(STRIDE) - h,
        w.next_multiple_of(STRIDE) - w,
    );
    let (top, left) = (pad_h / 2, pad_w / 2);
    let padded = if pad_h + pad_w > 0 {
        image.pad((left, pad_w - left, top, pad_h - top), PadMode::Reflect)
    } else {
        image
    };
    let out = model.forward(padded);
    let (oh, ow) = (h / 2, w / 2);
    let crop = |t: Tensor<4>| t.slice(s![.., .., top / 2..top / 2 + oh, left / 2..left / 2 + ow]);
    (crop(out.depth), crop(out.logits))
}

/// What the network predicts for one whole view: depth (m) and the most probable class per
/// pixel, at half the view's resolution.
#[must_use]
pub fn predict(model: &Fcrn, view: &View, device: &Device) -> (Vec<f32>, Vec<u8>) {
    let (w, h) = (view.width, view.height);
    let mut data = vec![0.0f32; 3 * w * h];
    for (i, p) in view.rgb.iter().enumerate() {
        for c in 0..3 {
            data[c * w * h + i] = normalise(p[c]);
        }
    }
    let image = Tensor::<4>::from_data(TensorData::new(data, [1, 3, h, w]), device);
    let (depth, logits) = inference_forward(model, image);
    let depth = depth.into_data().try_to_vec::<f32>().unwrap_or_default();
    let classes = logits
        .argmax(1)
        .into_data()
        .try_to_vec::<i32>()
        .unwrap_or_default();
    let labels = classes
        .iter()
        .map(|&c| u8::try_from(c.clamp(0, 255)).unwrap_or(u8::MAX))
        .collect();
    (depth, labels)
}

/// The scores of `model` on `views` against their depth and labels halved to its output. The
/// network learnt a camera of focal length `f_train` (at the views' resolution); a view of
/// another camera (a real recording's) has its prediction rescaled by eq. 5.5 first, as the
/// SLAM system does.
pub fn score(
    model: &Fcrn,
    views: &[View],
    f_train: f64,
    device: &Device,
) -> Result<Scores, String> {
    let mut depth = DepthAccumulator::default();
    let mut confusion = ConfusionMatrix::default();
    for (k, view) in views.iter().enumerate() {
        let (mut d, l) = predict(model, view, device);
        for z in &mut d {
            *z = focal_rescale(*z, view.fx, f_train);
        }
        let (ow, oh) = (view.width / 2, view.height / 2);
        let (mut truth_d, mut truth_l) = (vec![0.0f32; ow * oh], vec![255u8; ow * oh]);
        for y in 0..oh {
            for x in 0..ow {
                let i = target_pixel(y).min(view.height - 1) * view.width
                    + target_pixel(x).min(view.width - 1);
                truth_d[y * ow + x] = view.depth[i];
                truth_l[y * ow + x] = view.labels[i];
            }
        }
        #[expect(clippy::cast_possible_truncation)]
        let (w32, h32) = (ow as u32, oh as u32);
        let image = |v: Vec<f32>| ImageBuffer::<Luma<f32>, Vec<f32>>::from_raw(w32, h32, v);
        let labels = |v: Vec<u8>| GrayImage::from_raw(w32, h32, v);
        let what = format!("held-out view {k}");
        let (Some(pd), Some(td), Some(pl), Some(tl)) =
            (image(d), image(truth_d), labels(l), labels(truth_l))
        else {
            return Err(format!("{what}: the network's output has the wrong size"));
        };
        depth.add(&pd, &td, &what).map_err(|e| e.to_string())?;
        confusion.add(&pl, &tl, &what).map_err(|e| e.to_string())?;
    }
    Ok(Scores {
        depth: depth.metrics(),
        segmentation: confusion.metrics(),
    })
}
