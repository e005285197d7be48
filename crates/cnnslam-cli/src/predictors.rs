//! `--depth` and `--labels`: which predictor gives a keyframe its depth and its classes.

use std::path::PathBuf;

use anyhow::{Context, Result};
use cnnslam_net::OnnxNetwork;
use cnnslam_predict::{
    AffineStandIn, DegradedGroundTruth, DepthPredictor, FilePredictor, GroundTruth, LabelSource,
    WithLabels,
};
use cnnslam_system::SlamConfig;

/// A predictor named on the command line.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// The dataset's ground truth, taken as it is (the upper bound).
    Gt,
    /// Ground truth with a CNN's error character (`[degraded_gt]` of the config).
    DegradedGt,
    /// Precomputed predictions in a folder.
    Files(PathBuf),
    /// The network shipped with cnnslam (`models/fcrn-small.onnx`, built in).
    Cnn,
    /// An ONNX network with its model card beside it.
    Onnx(PathBuf),
    /// Another source's depth as a relative network would give it: inverse depth with a
    /// random scale and shift per keyframe (`affine:degraded-gt`, …), aligned by the mapping
    /// thread.
    Affine(Box<Source>),
}

impl Source {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Gt => "gt",
            Self::DegradedGt => "degraded-gt",
            Self::Files(_) => "files",
            Self::Cnn => "cnn",
            Self::Onnx(_) => "onnx",
            Self::Affine(_) => "affine",
        }
    }

    /// Whether it reads the dataset's ground-truth depth and labels.
    pub fn needs_truth(&self) -> bool {
        match self {
            Self::Gt | Self::DegradedGt => true,
            Self::Affine(inner) => inner.needs_truth(),
            _ => false,
        }
    }

    /// Opens the predictor; networks are loaded and checked here, before the first frame.
    pub fn open(&self, config: &SlamConfig) -> Result<Box<dyn DepthPredictor>> {
        Ok(match self {
            Self::Gt => Box::new(GroundTruth {
                #[expect(clippy::cast_possible_truncation)]
                inverse_depth_sigma: config.gt_depth.inverse_depth_sigma as f32,
            }),
            Self::DegradedGt => Box::new(DegradedGroundTruth {
                config: config.degraded_gt.clone(),
            }),
            Self::Files(dir) => Box::new(FilePredictor::open(dir)?),
            Self::Cnn => Box::new(
                OnnxNetwork::shipped()
                    .context("the shipped network (--depth cnn) does not load")?,
            ),
            Self::Onnx(path) => Box::new(OnnxNetwork::open(path)?),
            Self::Affine(inner) => Box::new(AffineStandIn {
                inner: inner.open(config)?,
                seed: config.degraded_gt.seed,
            }),
        })
    }
}

const EXPECTED: &str =
    "gt, degraded-gt, cnn, onnx:MODEL.onnx, files:DIR or affine:SOURCE (one of these)";

/// `--depth`.
pub fn parse_source(s: &str) -> std::result::Result<Source, String> {
    match s {
        "gt" => Ok(Source::Gt),
        "degraded-gt" => Ok(Source::DegradedGt),
        "cnn" => Ok(Source::Cnn),
        _ => {
            if let Some(inner) = s.strip_prefix("affine:") {
                return match parse_source(inner)? {
                    Source::Affine(_) => Err(format!(
                        "'{s}': affine: takes a metric source (gt, degraded-gt, cnn, onnx:, files:)"
                    )),
                    source => Ok(Source::Affine(Box::new(source))),
                };
            }
            let path = |prefix: &str| {
                s.strip_prefix(prefix)
                    .filter(|p| !p.is_empty())
                    .map(PathBuf::from)
            };
            if let Some(dir) = path("files:") {
                Ok(Source::Files(dir))
            } else if let Some(model) = path("onnx:") {
                Ok(Source::Onnx(model))
            } else {
                Err(format!("'{s}': expected {EXPECTED}"))
            }
        }
    }
}

/// `--labels`: as the depth predictor gives them (`auto`), none, or another predictor's.
#[derive(Clone, Debug, PartialEq)]
pub enum Labels {
    Auto,
    None,
    From(Source),
}

pub fn parse_labels(s: &str) -> std::result::Result<Labels, String> {
    match s {
        "auto" => Ok(Labels::Auto),
        "none" => Ok(Labels::None),
        _ => parse_source(s)
            .map(Labels::From)
            .map_err(|_| format!("'{s}': expected auto, none, {EXPECTED}")),
    }
}

impl Labels {
    pub fn needs_truth(&self) -> bool {
        matches!(self, Self::From(s) if s.needs_truth())
    }
}

/// The depth predictor with its labels source, set up by `config` (`[gt_depth]`,
/// `[degraded_gt]`).
pub fn open(
    depth: &Source,
    labels: &Labels,
    config: &SlamConfig,
) -> Result<Box<dyn DepthPredictor>> {
    let depth_predictor = depth.open(config)?;
    Ok(match labels {
        Labels::Auto => depth_predictor,
        Labels::None => Box::new(WithLabels {
            depth: depth_predictor,
            labels: LabelSource::None,
        }),
        Labels::From(s) if s == depth => depth_predictor,
        Labels::From(s) => Box::new(WithLabels {
            depth: depth_predictor,
            labels: LabelSource::Other(s.open(config)?),
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sources_parse_and_wrong_ones_say_what_is_expected() {
        assert_eq!(parse_source("cnn"), Ok(Source::Cnn));
        assert_eq!(
            parse_source("onnx:net.onnx"),
            Ok(Source::Onnx("net.onnx".into()))
        );
        assert_eq!(parse_source("files:p"), Ok(Source::Files("p".into())));
        assert!(parse_source("onnx:").is_err());
        assert_eq!(
            parse_source("affine:degraded-gt"),
            Ok(Source::Affine(Box::new(Source::DegradedGt)))
        );
        assert!(parse_source("affine:degraded-gt").is_ok_and(|s| s.needs_truth()));
        assert!(parse_source("affine:affine:gt").is_err());
        assert!(parse_source("affine:").is_err());
        let e = parse_source("fcrn").expect_err("unknown");
        assert!(e.contains("onnx:MODEL.onnx"), "{e}");
        assert_eq!(parse_labels("none"), Ok(Labels::None));
        assert_eq!(parse_labels("gt"), Ok(Labels::From(Source::Gt)));
        assert!(parse_labels("x")
            .expect_err("unknown")
            .contains("auto, none"));
    }
}
