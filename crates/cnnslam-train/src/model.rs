//! The network: an FCRN-style encoder-decoder (dissertation §4.2, ALGORITHM.md §7) sized for
//! a CPU — an encoder to 1/32 of the input (a reduced ResNet trained from scratch, or
//! EfficientNet-Lite0 that can start from ImageNet weights), four fast up-projections back to
//! 1/2, and two heads on the shared decoder: metric depth and the logits of the four classes.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d, Relu};
use burn::prelude::*;

use crate::efficientnet::{EfficientNetLite, FEATURE_CHANNELS};
use crate::upprojection::UpProjection;

/// The encoder's total stride: a network input must be a multiple of it on both axes.
pub const STRIDE: usize = 32;

/// Which encoder the network has.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum EncoderKind {
    /// A reduced ResNet (`base_channels`, `blocks`), FCRN's kind, from random weights.
    Resnet,
    /// EfficientNet-Lite0 with skip connections into the decoder; starts from ImageNet weights
    /// with `cnnslam-train --pretrained`.
    EfficientLite0,
}

/// Sizes of the network.
#[derive(Config, Debug)]
pub struct FcrnConfig {
    #[config(default = "EncoderKind::Resnet")]
    pub encoder: EncoderKind,
    /// Channels of the first ResNet stage; each further stage doubles them. With
    /// EfficientNet-Lite0 the decoder starts at `16 ×` this many channels.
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

impl TrainedNetwork {
    /// A `network.json`'s text. Those of runs from before the encoder became a choice name no
    /// encoder: their networks are ResNets.
    pub fn from_json(text: &str) -> Result<Self, String> {
        let mut value: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
        if let Some(network) = value.get_mut("network").and_then(|n| n.as_object_mut()) {
            network
                .entry("encoder")
                .or_insert_with(|| serde_json::Value::from("resnet"));
        }
        serde_json::from_value(value).map_err(|e| e.to_string())
    }

    /// Reads a training run's `network.json`.
    pub fn read(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
        Self::from_json(&text)
    }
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

/// The reduced ResNet encoder: a strided 7×7 stem, max pooling and four stages of residual
/// blocks.
#[derive(Module, Debug)]
pub struct ResnetEncoder {
    pub stem: Conv2d,
    pub stem_norm: BatchNorm,
    pub pool: MaxPool2d,
    pub stages: Vec<ResidualBlock>,
    pub relu: Relu,
}

impl ResnetEncoder {
    fn new(config: &FcrnConfig, device: &Device) -> Self {
        let c = config.base_channels;
        let mut stages = Vec::new();
        let mut channels = c;
        for (stage, &blocks) in config.blocks.iter().enumerate() {
            let out = c << stage;
            for b in 0..blocks.max(1) {
                let stride = if stage > 0 && b == 0 { 2 } else { 1 };
                stages.push(ResidualBlock::new([channels, out], stride, device));
                channels = out;
            }
        }
        Self {
            stem: conv([3, c], 7, 2, device),
            stem_norm: BatchNormConfig::new(c).init(device),
            pool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            stages,
            relu: Relu::new(),
        }
    }

    fn forward(&self, image: Tensor<4>) -> Tensor<4> {
        let mut x = self
            .relu
            .forward(self.stem_norm.forward(self.stem.forward(image)));
        x = self.pool.forward(x);
        for block in &self.stages {
            x = block.forward(x);
        }
        x
    }
}

/// The encoder of either kind.
#[derive(Module, Debug)]
pub enum Encoder {
    Resnet(ResnetEncoder),
    EfficientLite0(EfficientNetLite),
}

impl Encoder {
    /// The feature maps the decoder uses, shallow to deep; the last at 1/32.
    pub fn forward(&self, image: Tensor<4>) -> Vec<Tensor<4>> {
        match self {
            Self::Resnet(e) => vec![e.forward(image)],
            Self::EfficientLite0(e) => e.forward(image),
        }
    }

    /// Channels of the deepest feature map.
    fn deepest_channels(config: &FcrnConfig) -> usize {
        match config.encoder {
            EncoderKind::Resnet => config.base_channels << 3,
            EncoderKind::EfficientLite0 => FEATURE_CHANNELS[3],
        }
    }
}

/// The whole network.
#[derive(Module, Debug)]
pub struct Fcrn {
    pub encoder: Encoder,
    pub bottleneck: Conv2d,
    pub bottleneck_norm: BatchNorm,
    pub decoder: Vec<UpProjection>,
    /// 1×1 projections of the encoder's shallower feature maps added after the first three
    /// up-projections (1/16, 1/8, 1/4; none for the ResNet encoder, as in FCRN): the fine
    /// structure that 1/32 has lost.
    pub skips: Vec<Conv2d>,
    pub depth_head: Conv2d,
    pub class_head: Conv2d,
    pub relu: Relu,
}

impl FcrnConfig {
    #[must_use]
    pub fn init(&self, device: &Device) -> Fcrn {
        let deepest = Encoder::deepest_channels(self);
        let (encoder, mut channels) = match self.encoder {
            EncoderKind::Resnet => (Encoder::Resnet(ResnetEncoder::new(self, device)), deepest),
            EncoderKind::EfficientLite0 => (
                Encoder::EfficientLite0(EfficientNetLite::new(device)),
                self.base_channels << 4,
            ),
        };
        let bottleneck = conv([deepest, channels], 1, 1, device);
        let bottleneck_norm = BatchNormConfig::new(channels).init(device);
        let mut decoder = Vec::new();
        let mut skips = Vec::new();
        for up in 0..4 {
            decoder.push(UpProjection::new([channels, channels / 2], device));
            channels /= 2;
            if self.encoder == EncoderKind::EfficientLite0 && up < 3 {
                let from = FEATURE_CHANNELS[2 - up];
                skips.push(Conv2dConfig::new([from, channels], [1, 1]).init(device));
            }
        }
        let head = |out: usize| {
            Conv2dConfig::new([channels, out], [3, 3])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device)
        };
        Fcrn {
            encoder,
            bottleneck,
            bottleneck_norm,
            decoder,
            skips,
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
        let features = self.encoder.forward(image);
        self.decode(features)
    }

    /// [`Fcrn::forward`] with the encoder held as it is: run in inference mode (batch norm on
    /// its running statistics, none updated) outside the gradient graph, so that training
    /// moves the decoder and heads only. Features learnt on real photographs stay what they
    /// are, whatever renders they are shown.
    #[must_use]
    pub fn forward_frozen_encoder(&self, image: Tensor<4>) -> FcrnOutput {
        let features = self
            .encoder
            .valid()
            .forward(image.without_autodiff())
            .into_iter()
            .map(Tensor::autodiff)
            .collect();
        self.decode(features)
    }

    /// The decoder and heads on the encoder's feature maps (shallow to deep).
    fn decode(&self, mut features: Vec<Tensor<4>>) -> FcrnOutput {
        let deepest = features
            .pop()
            .expect("the encoder gives its deepest feature map");
        let mut x = self.relu.forward(
            self.bottleneck_norm
                .forward(self.bottleneck.forward(deepest)),
        );
        for (i, up) in self.decoder.iter().enumerate() {
            x = up.forward(x);
            if let (Some(skip), Some(feature)) = (self.skips.get(i), features.pop()) {
                x = x + skip.forward(feature);
            }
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

    #[test]
    fn the_efficientnet_network_has_skips_and_the_same_outputs() {
        let device = Device::flex();
        let config = FcrnConfig::new()
            .with_encoder(EncoderKind::EfficientLite0)
            .with_base_channels(4);
        let net = config.init(&device);
        assert_eq!(net.skips.len(), 3);
        let out = net.forward(Tensor::<4>::zeros([1, 3, 64, 96], &device));
        assert_eq!(out.depth.dims(), [1, 1, 32, 48]);
        assert_eq!(out.logits.dims(), [1, 4, 32, 48]);
    }

    #[test]
    fn older_network_descriptions_mean_the_resnet() {
        let old = r#"{"network":{"base_channels":16,"blocks":[2,2,2,2],"classes":4},"f_train":240.6,"width":320,"height":240}"#;
        let trained = TrainedNetwork::from_json(old).expect("an old description");
        assert_eq!(trained.network.encoder, EncoderKind::Resnet);
        assert_eq!(trained.network.base_channels, 16);
        let lite = TrainedNetwork {
            network: FcrnConfig::new().with_encoder(EncoderKind::EfficientLite0),
            f_train: 240.6,
            width: 320,
            height: 240,
        };
        let again = TrainedNetwork::from_json(&serde_json::to_string(&lite).expect("json"))
            .expect("a new description");
        assert_eq!(again.network.encoder, EncoderKind::EfficientLite0);
        assert!(TrainedNetwork::from_json(r#"{"network":{}}"#).is_err());
    }
}
