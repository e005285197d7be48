//! The model card beside an ONNX network (issue 6): what the network takes and gives, so that
//! a user's own model plugs in without code. TOML, checked when it is read, so that a wrong
//! card fails at start-up and not at the first keyframe.
//!
//! ```toml
//! [model]
//! file = "fcrn-small.onnx"      # relative to the card
//! [input]
//! width = 320
//! height = 256
//! layout = "nchw"               # or "nhwc"
//! channels = "rgb"              # or "bgr"
//! mean = [0.5, 0.5, 0.5]        # subtracted from 0–1 values …
//! std = [0.25, 0.25, 0.25]      # … then divided by these
//! [depth]
//! output = 0                    # index of the output tensor
//! kind = "metric"               # metres; "inverse" (1/m), "relative" (times `scale`) or
//!                               # "affine-inverse" (1/m up to an unknown scale and shift)
//! f_train = 240.6               # focal length of the training camera at the input width, px
//! width = 160                   # the output's resolution (checked against the network)
//! height = 128
//! [labels]                      # optional: a segmentation output, [1, classes, h, w]
//! output = 1
//! classes = [0, 1, 2, 3]        # the network's class k is floor 0, wall 1, large 2, small 3 or 255 (none)
//! scores = "logits"             # or "probabilities" (already softmaxed)
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::PredictError;

/// How the network's depth output is to be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DepthKind {
    /// Metres.
    Metric,
    /// 1 / metres.
    Inverse,
    /// Metres up to a known factor, `scale`.
    Relative,
    /// Inverse depth up to an unknown scale and shift (a relative network such as MiDaS or
    /// Depth Anything): each keyframe's values are aligned to the propagated map's depth.
    #[serde(rename = "affine-inverse")]
    AffineInverse,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    Nchw,
    Nhwc,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChannelOrder {
    Rgb,
    Bgr,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// The ONNX file, relative to the card (made absolute by [`ModelCard::read`]).
    pub file: PathBuf,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputSection {
    pub width: usize,
    pub height: usize,
    pub layout: Layout,
    pub channels: ChannelOrder,
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthSection {
    pub output: usize,
    pub kind: DepthKind,
    /// For `relative` depth: metres per output unit.
    #[serde(default)]
    pub scale: Option<f64>,
    /// Focal length of the training camera at the input width, pixels (eq. 5.5); not needed
    /// for `affine-inverse` depth, which has no scale of its own.
    #[serde(default)]
    pub f_train: f64,
    /// The output's resolution, pixels.
    pub width: usize,
    pub height: usize,
}

/// What a segmentation output's values are.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScoreKind {
    /// Unnormalised: a softmax over the classes gives the probabilities.
    #[default]
    Logits,
    /// Probabilities already.
    Probabilities,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelSection {
    pub output: usize,
    /// The project class (0–3, or 255 for none) of each of the network's classes.
    pub classes: Vec<u8>,
    #[serde(default)]
    pub scores: ScoreKind,
}

/// A parsed and checked model card.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelCard {
    pub model: ModelSection,
    pub input: InputSection,
    pub depth: DepthSection,
    #[serde(default)]
    pub labels: Option<LabelSection>,
}

impl ModelCard {
    /// Reads and checks the card at `path`; the model file is resolved against its folder.
    pub fn read(path: &Path) -> Result<Self, PredictError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| PredictError::file(path, format!("cannot read the model card: {e}")))?;
        let mut card = Self::parse(&text).map_err(|m| PredictError::file(path, m))?;
        if card.model.file.is_relative() {
            let dir = path.parent().unwrap_or_else(|| Path::new("."));
            card.model.file = dir.join(&card.model.file);
        }
        Ok(card)
    }

    /// Parses and checks a card's text; the message names the key that is wrong.
    pub fn parse(text: &str) -> Result<Self, String> {
        let card: Self =
            toml::from_str(text).map_err(|e| format!("not a valid model card: {e}"))?;
        card.check()?;
        Ok(card)
    }

    fn check(&self) -> Result<(), String> {
        let i = &self.input;
        if i.width == 0 || i.height == 0 {
            return Err(format!(
                "input.width and input.height must be positive, got {}×{}",
                i.width, i.height
            ));
        }
        if let Some(k) = i.std.iter().position(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(format!("input.std[{k}] must be positive, got {}", i.std[k]));
        }
        let d = &self.depth;
        if d.width == 0 || d.height == 0 {
            return Err(format!(
                "depth.width and depth.height must be positive, got {}×{}",
                d.width, d.height
            ));
        }
        if d.kind != DepthKind::AffineInverse && !(d.f_train.is_finite() && d.f_train > 0.0) {
            return Err(format!(
                "depth.f_train must be positive pixels (the training camera's focal length), got {}",
                d.f_train
            ));
        }
        match (d.kind, d.scale) {
            (DepthKind::Relative, None) => {
                return Err("depth.kind = \"relative\" needs depth.scale (metres per unit)".into())
            }
            (DepthKind::Relative, Some(s)) if !(s.is_finite() && s > 0.0) => {
                return Err(format!("depth.scale must be positive, got {s}"))
            }
            (DepthKind::Metric | DepthKind::Inverse | DepthKind::AffineInverse, Some(_)) => {
                return Err("depth.scale is only for depth.kind = \"relative\"".into())
            }
            _ => {}
        }
        if let Some(l) = &self.labels {
            if l.classes.is_empty() {
                return Err(
                    "labels.classes must list the project class of each network class".into(),
                );
            }
            if let Some(k) = l.classes.iter().position(|&c| c > 3 && c != 255) {
                return Err(format!(
                    "labels.classes[{k}] is {}: expected 0 floor, 1 wall, 2 large structure, 3 small structure or 255 none",
                    l.classes[k]
                ));
            }
            if l.output == d.output {
                return Err(format!(
                    "labels.output and depth.output are both output {}",
                    d.output
                ));
            }
        }
        Ok(())
    }

    /// The keyframe image resized to the network's input: one rule (image's triangle filter)
    /// for training views and inference, so that a network sees at run time what it learnt on.
    #[must_use]
    pub fn resize_input(&self, rgb: &image::RgbImage) -> image::RgbImage {
        #[expect(clippy::cast_possible_truncation)]
        let (w, h) = (self.input.width as u32, self.input.height as u32);
        resize_rgb(rgb, w, h)
    }

    /// Metres from one depth output value (an `affine-inverse` value has none of its own: it
    /// is returned as it is, for the mapping thread's alignment).
    #[must_use]
    pub fn metres(&self, value: f32) -> f32 {
        match self.depth.kind {
            DepthKind::Metric | DepthKind::AffineInverse => value,
            DepthKind::Inverse => {
                if value > 0.0 {
                    1.0 / value
                } else {
                    0.0
                }
            }
            #[expect(clippy::cast_possible_truncation)]
            DepthKind::Relative => value * self.depth.scale.unwrap_or(1.0) as f32,
        }
    }
}

/// `rgb` resized to `width`×`height` with a triangle (linear) filter, or as it is when it has
/// that size already. Training views and inference inputs both go through it.
#[must_use]
pub fn resize_rgb(rgb: &image::RgbImage, width: u32, height: u32) -> image::RgbImage {
    if rgb.dimensions() == (width, height) {
        return rgb.clone();
    }
    image::imageops::resize(rgb, width, height, image::imageops::FilterType::Triangle)
}

#[cfg(test)]
mod tests {
    use super::*;

    const CARD: &str = r#"
[model]
file = "net.onnx"
[input]
width = 320
height = 256
layout = "nchw"
channels = "rgb"
mean = [0.5, 0.5, 0.5]
std = [0.25, 0.25, 0.25]
[depth]
output = 0
kind = "metric"
f_train = 240.6
width = 160
height = 128
[labels]
output = 1
classes = [0, 1, 2, 3, 255]
"#;

    #[test]
    fn a_card_parses_and_resolves_its_model_file() {
        let tmp = tempfile::tempdir().expect("tmp");
        let path = tmp.path().join("net.toml");
        std::fs::write(&path, CARD).expect("write");
        let card = ModelCard::read(&path).expect("card");
        assert_eq!(card.model.file, tmp.path().join("net.onnx"));
        assert_eq!((card.input.width, card.input.height), (320, 256));
        assert_eq!(card.labels.as_ref().map(|l| l.classes.len()), Some(5));
        assert_eq!(card.metres(2.5), 2.5);
    }

    #[test]
    fn depth_kinds_convert_to_metres() {
        let inverse =
            ModelCard::parse(&CARD.replace("\"metric\"", "\"inverse\"")).expect("inverse");
        assert_eq!(inverse.metres(0.5), 2.0);
        assert_eq!(inverse.metres(0.0), 0.0);
        let relative = ModelCard::parse(
            &CARD.replace("kind = \"metric\"", "kind = \"relative\"\nscale = 0.001"),
        )
        .expect("relative");
        assert!((relative.metres(1500.0) - 1.5).abs() < 1e-6);
        // A relative network's card needs no focal length; its values pass through.
        let affine = ModelCard::parse(
            &CARD
                .replace("kind = \"metric\"", "kind = \"affine-inverse\"")
                .replace("f_train = 240.6", ""),
        )
        .expect("affine-inverse");
        assert_eq!(affine.depth.kind, DepthKind::AffineInverse);
        assert_eq!(affine.metres(-0.25), -0.25);
    }

    #[test]
    fn wrong_cards_name_what_is_wrong() {
        for (from, to, expected) in [
            ("width = 320", "width = 0", "input.width"),
            (
                "std = [0.25, 0.25, 0.25]",
                "std = [0.25, 0.0, 0.25]",
                "input.std[1]",
            ),
            ("f_train = 240.6", "f_train = -1.0", "depth.f_train"),
            ("kind = \"metric\"", "kind = \"relative\"", "depth.scale"),
            (
                "kind = \"metric\"",
                "kind = \"disparity\"",
                "unknown variant",
            ),
            (
                "classes = [0, 1, 2, 3, 255]",
                "classes = [0, 7]",
                "labels.classes[1] is 7",
            ),
            ("output = 1", "output = 0", "both output 0"),
            (
                "layout = \"nchw\"",
                "layout = \"nchw\"\nbatch = 4",
                "unknown field",
            ),
            ("f_train = 240.6", "", "f_train"),
            (
                "kind = \"metric\"",
                "kind = \"affine-inverse\"\nscale = 2.0",
                "depth.scale is only for",
            ),
            ("kind = \"metric\"", "kind = \"affine\"", "unknown variant"),
            ("height = 128", "height = 0", "depth.height"),
            (
                "classes = [0, 1, 2, 3, 255]",
                "classes = [0, 1, 2, 3, 255]\nscores = \"softmax\"",
                "unknown variant",
            ),
        ] {
            let text = CARD.replace(from, to);
            let e = ModelCard::parse(&text).expect_err(expected);
            assert!(e.contains(expected), "{expected}: {e}");
        }
        let e = ModelCard::read(Path::new("/nonexistent/net.toml")).expect_err("missing");
        assert!(e.to_string().contains("/nonexistent/net.toml"), "{e}");
    }
}
