//! The trained network as an ONNX graph (burn-onnx's exporter) with its model card, for the
//! SLAM binary's tract inference (`cnnslam-net`). Behind the `onnx` feature.

use burn::prelude::*;
use burn_onnx::export::OnnxExporter;

use crate::evaluate::inference_forward;
use crate::model::{Fcrn, TrainedNetwork};

/// The graph of [`inference_forward`] at one input size `[1, 3, height, width]`, weights
/// embedded: outputs 0 depth `[1, 1, height/2, width/2]` (m), 1 class logits.
///
/// Takes the model: the exporter moves it to its capture device, and batch norm's running
/// statistics, shared by every clone of a module, go with it — a clone used afterwards fails.
pub fn onnx_graph(model: Fcrn, width: usize, height: usize) -> Result<Vec<u8>, String> {
    let sample = Tensor::<4>::zeros([1, 3, height, width], &Device::flex());
    OnnxExporter::new()
        .export(&model, sample, inference_forward)
        .map(burn_onnx::export::OnnxModel::into_bytes)
        .map_err(|e| format!("ONNX export failed: {e}"))
}

/// The model card (`cnnslam_predict::model_card`) of a graph written by [`onnx_graph`] for
/// `trained`, its file named `onnx_file` (beside the card).
#[must_use]
pub fn model_card(trained: &TrainedNetwork, onnx_file: &str, provenance: &str) -> String {
    let (w, h) = (trained.width, trained.height);
    format!(
        r#"# {provenance}
[model]
file = "{onnx_file}"

[input]
width = {w}
height = {h}
layout = "nchw"
channels = "rgb"
mean = [0.5, 0.5, 0.5]
std = [0.25, 0.25, 0.25]

[depth]
output = 0
kind = "metric"
f_train = {f}
width = {ow}
height = {oh}

[labels]
output = 1
classes = [0, 1, 2, 3]
scores = "logits"
"#,
        f = trained.f_train,
        ow = w / 2,
        oh = h / 2,
    )
}
