//! The network: an FCRN-style encoder-decoder (dissertation §4.2, ALGORITHM.md §7) sized for
//! a CPU — a reduced ResNet encoder to 1/32 of the input, four fast up-projections back to 1/2,
//! and two heads on the shared decoder: metric depth and the logits of the four classes.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d, Relu};
use burn::prelude::*;

use crate::upprojection::UpProjection;

/// The encoder's total stride: a network input must be a multiple of it on both axes.
pub const STRIDE: usize = 32;

/// Sizes of the network.
#[derive(Config, Debug)]
pub struct FcrnConfig {
    /// Channels of the first encoder stage; each further stage doubles them.
    #[config(default = 16)]
    pub base_channels: usize,
    /// Residual blocks per encoder stage (four stages), as in ResNet-18.
    #[config(default = "[2, 2, 2, 2]")]
    pub blocks: [usize; 4],
    /// Classes of the segmentation head.
    #[config(default = 4)]
    pub classes: usize,
}

/// What a training run says about the network it trains (`network.json` beside the
/// checkpoints): its sizes, and the camera and image size it learnt on, for export.
#[derive(Config, Debug)]
pub struct TrainedNetwork {
    pub network: FcrnConfig,
    /// Focal length of the training views at `width`, pixels (`f_train` of eq. 5.5).
    pub f_train: f64,
    /// The training views' size: the image size to run the network at.
    pub width: usize,
    pub height: usize,
}

/// What the network predicts at half the input resolution.
#[derive(Debug, Clone)]
pub struct FcrnOutput {
    /// `[batch, 1, h/2, w/2]`, metres.
    pub depth: Tensor<4>,
    /// `[batch, classes, h/2, w/2]`, logits.
    pub logits: Tensor<4>,
}

fn conv(channels: [usize; 2], kernel: usize, stride: usize, device: &Device) -> Conv2d {
    let p = kernel / 2;
    Conv2dConfig::new(channels, [kernel, kernel])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
        .with_bias(false)
        .init(device)
}

/// ResNet's basic block: two 3×3 convolutions with batch norm and a shortcut (a strided 1×1
/// convolution where the shape changes).
#[derive(Module, Debug)]
pub struct ResidualBlock {
    pub conv1: Conv2d,
    pub norm1: BatchNorm,
    pub conv2: Conv2d,
    pub norm2: BatchNorm,
    pub shortcut: Option<(Conv2d, BatchNorm)>,
    pub relu: Relu,
}

impl ResidualBlock {
    #[must_use]
    pub fn new(channels: [usize; 2], stride: usize, device: &Device) -> Self {
        let shortcut = (stride != 1 || channels[0] != channels[1]).then(|| {
            (
                conv(channels, 1, stride, device),
                BatchNormConfig::new(channels[1]).init(device),
            )
        });
        Self {
            conv1: conv(channels, 3, stride, device),
            norm1: BatchNormConfig::new(channels[1]).init(device),
            conv2: conv([channels[1], channels[1]], 3, 1, device),
            norm2: BatchNormConfig::new(channels[1]).init(device),
            shortcut,
            relu: Relu::new(),
        }
    }

    #[must_use]
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = self
            .relu
            .forward(self.norm1.forward(self.conv1.forward(x.clone())));
        let y = self.norm2.forward(self.conv2.forward(y));
        let skip = match &self.shortcut {
            Some((c, n)) => n.forward(c.forward(x)),
            None => x,
        };
        self.relu.forward(y + skip)
    }
}

/// The whole network.
#[derive(Module, Debug)]
pub struct Fcrn {
    pub stem: Conv2d,
    pub stem_norm: BatchNorm,
    pub pool: MaxPool2d,
    pub stages: Vec<ResidualBlock>,
    pub bottleneck: Conv2d,
    pub bottleneck_norm: BatchNorm,
    pub decoder: Vec<UpProjection>,
    pub depth_head: Conv2d,
    pub class_head: Conv2d,
    pub relu: Relu,
}

impl FcrnConfig {
    #[must_use]
    pub fn init(&self, device: &Device) -> Fcrn {
        let c = self.base_channels;
        let mut stages = Vec::new();
        let mut channels = c;
        for (stage, &blocks) in self.blocks.iter().enumerate() {
            let out = c << stage;
            for b in 0..blocks.max(1) {
                let stride = if stage > 0 && b == 0 { 2 } else { 1 };
                stages.push(ResidualBlock::new([channels, out], stride, device));
                channels = out;
            }
        }
        let mut decoder = Vec::new();
        for _ in 0..4 {
            decoder.push(UpProjection::new([channels, channels / 2], device));
            channels /= 2;
        }
        let head = |out: usize| {
            Conv2dConfig::new([channels, out], [3, 3])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device)
        };
        let deepest = c << 3;
        Fcrn {
            stem: conv([3, c], 7, 2, device),
            stem_norm: BatchNormConfig::new(c).init(device),
            pool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            stages,
            bottleneck: conv([deepest, deepest], 1, 1, device),
            bottleneck_norm: BatchNormConfig::new(deepest).init(device),
            decoder,
            depth_head: head(1),
            class_head: head(self.classes),
            relu: Relu::new(),
        }
    }
}

impl Fcrn {
    /// `image`: `[batch, 3, h, w]`, normalised RGB, `h` and `w` multiples of [`STRIDE`].
    #[must_use]
    pub fn forward(&self, image: Tensor<4>) -> FcrnOutput {
        let mut x = self
            .relu
            .forward(self.stem_norm.forward(self.stem.forward(image)));
        x = self.pool.forward(x);
        for block in &self.stages {
            x = block.forward(x);
        }
        x = self
            .relu
            .forward(self.bottleneck_norm.forward(self.bottleneck.forward(x)));
        for up in &self.decoder {
            x = up.forward(x);
        }
        FcrnOutput {
            depth: self.depth_head.forward(x.clone()),
            logits: self.class_head.forward(x),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_at_half_the_input_resolution() {
        let device = Device::flex();
        let net = FcrnConfig::new().with_base_channels(8).init(&device);
        let out = net.forward(Tensor::<4>::zeros([2, 3, 64, 96], &device));
        assert_eq!(out.depth.dims(), [2, 1, 32, 48]);
        assert_eq!(out.logits.dims(), [2, 4, 32, 48]);
    }
}
