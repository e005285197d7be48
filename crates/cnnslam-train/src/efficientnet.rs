//! EfficientNet-Lite0 (Tan & Le, ICML 2019; the mobile "lite" variant: no squeeze-and-excitation,
//! ReLU6, fixed stem) as an encoder that can start from ImageNet weights, as FCRN's ResNet-50
//! did (dissertation §4.2). A network trained from scratch on renders learns what renders look
//! like; features learnt on real photographs carry over to real rooms (docs/model.md).
//!
//! Field names follow the PyTorch port of the weights (`_blocks.3._depthwise_conv.weight` →
//! `blocks.3.depthwise_conv.weight`), so [`crate::pretrained`] maps names by dropping the
//! underscores.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::prelude::*;

/// Batch norm's ε of the original (TensorFlow) training.
const BN_EPSILON: f64 = 1e-3;

/// One inverted-residual block of EfficientNet-Lite0: kernel, stride, expansion, channels in
/// and out, in the order of the weights' `_blocks.N`.
const BLOCKS: [(usize, usize, usize, usize, usize); 16] = [
    (3, 1, 1, 32, 16),
    (3, 2, 6, 16, 24),
    (3, 1, 6, 24, 24),
    (5, 2, 6, 24, 40),
    (5, 1, 6, 40, 40),
    (3, 2, 6, 40, 80),
    (3, 1, 6, 80, 80),
    (3, 1, 6, 80, 80),
    (5, 1, 6, 80, 112),
    (5, 1, 6, 112, 112),
    (5, 1, 6, 112, 112),
    (5, 2, 6, 112, 192),
    (5, 1, 6, 192, 192),
    (5, 1, 6, 192, 192),
    (5, 1, 6, 192, 192),
    (3, 1, 6, 192, 320),
];

/// The blocks after which the encoder hands a feature map on: 1/4 (24 channels), 1/8 (40),
/// 1/16 (112) and 1/32 (320) of the input.
const OUTPUT_AFTER: [usize; 4] = [2, 4, 10, 15];

/// Channels of the feature maps [`EfficientNetLite::forward`] returns, shallow to deep.
pub const FEATURE_CHANNELS: [usize; 4] = [24, 40, 112, 320];

/// TensorFlow's "same" padding (top, left, bottom, right) for an input of even size, which
/// every stage of a network input that is a multiple of 32 has: a strided convolution pads
/// more after than before, as the weights were trained.
fn same_padding(kernel: usize, stride: usize) -> PaddingConfig2d {
    let total = if stride == 2 { kernel - 2 } else { kernel - 1 };
    let (before, after) = (total / 2, total - total / 2);
    PaddingConfig2d::Explicit(before, before, after, after)
}

fn conv(
    channels: [usize; 2],
    kernel: usize,
    stride: usize,
    groups: usize,
    device: &Device,
) -> Conv2d {
    Conv2dConfig::new(channels, [kernel, kernel])
        .with_stride([stride, stride])
        .with_padding(same_padding(kernel, stride))
        .with_groups(groups)
        .with_bias(false)
        .init(device)
}

fn norm(channels: usize, device: &Device) -> BatchNorm {
    BatchNormConfig::new(channels)
        .with_epsilon(BN_EPSILON)
        .init(device)
}

/// `min(max(x, 0), 6)` written with ReLUs only, which the ONNX exporter lowers (it has no clamp).
#[must_use]
pub fn relu6(x: Tensor<4>) -> Tensor<4> {
    let x = burn::tensor::activation::relu(x);
    x.clone() - burn::tensor::activation::relu(x - 6.0)
}

/// Inverted residual block: 1×1 expansion, depthwise k×k, 1×1 linear projection, and the
/// input added back where the shape is kept.
#[derive(Module, Debug)]
pub struct MbConv {
    pub expand_conv: Option<Conv2d>,
    pub bn0: Option<BatchNorm>,
    pub depthwise_conv: Conv2d,
    pub bn1: BatchNorm,
    pub project_conv: Conv2d,
    pub bn2: BatchNorm,
    pub residual: bool,
}

impl MbConv {
    fn new(spec: (usize, usize, usize, usize, usize), device: &Device) -> Self {
        let (kernel, stride, expansion, input, output) = spec;
        let hidden = input * expansion;
        let expanded = expansion != 1;
        Self {
            expand_conv: expanded.then(|| conv([input, hidden], 1, 1, 1, device)),
            bn0: expanded.then(|| norm(hidden, device)),
            depthwise_conv: conv([hidden, hidden], kernel, stride, hidden, device),
            bn1: norm(hidden, device),
            project_conv: conv([hidden, output], 1, 1, 1, device),
            bn2: norm(output, device),
            residual: stride == 1 && input == output,
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let mut y = x.clone();
        if let (Some(conv), Some(norm)) = (&self.expand_conv, &self.bn0) {
            y = relu6(norm.forward(conv.forward(y)));
        }
        y = relu6(self.bn1.forward(self.depthwise_conv.forward(y)));
        y = self.bn2.forward(self.project_conv.forward(y));
        if self.residual {
            y + x
        } else {
            y
        }
    }
}

/// The encoder: stem and the sixteen blocks (the classifier's head is not kept).
#[derive(Module, Debug)]
pub struct EfficientNetLite {
    pub conv_stem: Conv2d,
    pub bn0: BatchNorm,
    pub blocks: Vec<MbConv>,
}

impl EfficientNetLite {
    #[must_use]
    pub fn new(device: &Device) -> Self {
        Self {
            conv_stem: conv([3, 32], 3, 2, 1, device),
            bn0: norm(32, device),
            blocks: BLOCKS.iter().map(|&b| MbConv::new(b, device)).collect(),
        }
    }

    /// `[b, 3, h, w]` → the feature maps at 1/4, 1/8, 1/16 and 1/32 ([`FEATURE_CHANNELS`]).
    #[must_use]
    pub fn forward(&self, image: Tensor<4>) -> Vec<Tensor<4>> {
        let mut x = relu6(self.bn0.forward(self.conv_stem.forward(image)));
        let mut features = Vec::with_capacity(OUTPUT_AFTER.len());
        for (i, block) in self.blocks.iter().enumerate() {
            x = block.forward(x);
            if OUTPUT_AFTER.contains(&i) {
                features.push(x.clone());
            }
        }
        features
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn features_come_at_four_strides_with_their_channels() {
        let device = Device::flex();
        let net = EfficientNetLite::new(&device);
        let features = net.forward(Tensor::<4>::zeros([1, 3, 64, 96], &device));
        let dims: Vec<[usize; 4]> = features.iter().map(Tensor::dims).collect();
        assert_eq!(
            dims,
            vec![
                [1, 24, 16, 24],
                [1, 40, 8, 12],
                [1, 112, 4, 6],
                [1, 320, 2, 3]
            ]
        );
    }

    #[test]
    fn relu6_clips_at_zero_and_six() {
        let device = Device::flex();
        let x = Tensor::<1>::from_floats([-2.0, 0.5, 5.0, 9.0], &device).reshape([1, 1, 1, 4]);
        let y: Vec<f32> = relu6(x).into_data().try_to_vec().expect("f32");
        assert_eq!(y, vec![0.0, 0.5, 5.0, 6.0]);
    }
}
