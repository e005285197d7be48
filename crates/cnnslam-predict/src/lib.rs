//! Where a new keyframe's dense depth (and optionally its class probabilities) comes from
//! (ALGORITHM.md §3, step 1): one interface, [`DepthPredictor`], and the predictors that need
//! no network:
//!
//! - [`GroundTruth`] (`--depth gt`): the dataset's depth, the upper bound;
//! - [`DegradedGroundTruth`] (`--depth degraded-gt`): ground truth with the error character of a
//!   CNN such as FCRN (blurred boundaries, smooth scale errors, a global bias, noise, wrong label
//!   regions), seeded;
//! - [`FilePredictor`] (`--depth files:DIR`): precomputed maps, e.g. a Python network's output;
//! - [`AffineStandIn`] (`--depth affine:SOURCE`): another predictor's depth turned into inverse
//!   depth with a random scale and shift per keyframe, a stand-in for relative networks.
//!
//! The ONNX networks (`cnnslam-net`) implement the same trait; [`WithLabels`] pairs the depth of
//! one predictor with the labels of another.

mod affine;
mod blur;
mod combined;
mod degraded;
mod error;
mod files;
mod ground_truth;
pub mod model_card;

pub use affine::AffineStandIn;
pub use combined::{LabelSource, WithLabels};
pub use degraded::{DegradedConfig, DegradedGroundTruth};
pub use error::PredictError;
pub use files::{FilePredictor, FileSettings};
pub use ground_truth::GroundTruth;

use cnnslam_core::{Frame, Intrinsics};

/// Per-pixel probabilities of the four classes (floor, wall, large structure, small structure).
pub type ClassProbabilities = [f32; 4];

/// What the values of [`Prediction::depth`] are.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DepthValues {
    /// Metres, before the focal-length rescale of eq. 5.5.
    #[default]
    Metric,
    /// Inverse depth up to an unknown positive scale and an unknown shift, `1/z = s·v + t`: what
    /// relative monocular networks give (trained scale- and shift-invariant, as MiDaS and Depth
    /// Anything are). The mapping thread aligns each keyframe's values to the depth propagated
    /// from the previous keyframe (`cnnslam_mapping::affine`); eq. 5.5 does not apply.
    AffineInverse,
}

/// What a predictor gives for one keyframe image.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    pub width: usize,
    pub height: usize,
    /// Depth in metres as predicted, before the focal-length rescale of eq. 5.5 (or what
    /// `values` says); 0 = none.
    pub depth: Vec<f32>,
    pub values: DepthValues,
    /// Class probabilities per pixel, if the predictor gives labels.
    pub classes: Option<Vec<ClassProbabilities>>,
    /// The focal length (pixels, at this image's resolution) of the camera the predictor was
    /// trained for: `f_train` of eq. 5.5.
    pub f_train: f64,
    /// Set by predictors whose depth is exact up to this inverse-depth standard deviation (1/m)
    /// — ground truth: the keyframe then takes it as it is, without fusion or refinement.
    pub exact_inverse_depth_sigma: Option<f32>,
}

/// Gives a keyframe image its dense depth. Runs on the predictor worker, never on the tracking
/// thread, and only for new keyframes.
pub trait DepthPredictor: Send {
    /// A short name for reports (`gt`, `degraded-gt`, `files`).
    fn name(&self) -> &str;
    /// The prediction for `frame`, taken by a camera with intrinsics `k`.
    fn predict(&self, frame: &Frame, k: &Intrinsics) -> Result<Prediction, PredictError>;
    /// Whether it reads the frame's ground-truth depth (`gt`, `degraded-gt`): a frame without a
    /// depth image then cannot become a keyframe.
    fn needs_depth(&self) -> bool {
        false
    }
}

/// One-hot probabilities of a label image (unknown labels: uniform).
#[must_use]
pub fn one_hot(labels: &cnnslam_core::LabelImage) -> Vec<ClassProbabilities> {
    labels
        .pixels()
        .map(|l| {
            let mut p = [0.25; 4];
            if usize::from(l.0[0]) < 4 {
                p = [0.0; 4];
                p[usize::from(l.0[0])] = 1.0;
            }
            p
        })
        .collect()
}

/// The most probable class of each pixel.
#[must_use]
pub fn most_probable(classes: &[ClassProbabilities]) -> Vec<u8> {
    classes
        .iter()
        .map(|p| {
            #[expect(clippy::cast_possible_truncation)]
            let label = cnnslam_core::most_likely(p) as u8;
            label
        })
        .collect()
}
