//! Evaluation of a SLAM run: absolute trajectory error (ATE) after Horn/Umeyama alignment,
//! relative pose error (RPE), depth accuracy, semantic segmentation scores and the point map's
//! accuracy and completeness.
//!
//! The trajectory metrics follow the TUM RGB-D benchmark scripts (`associate.py`,
//! `evaluate_ate.py`, `evaluate_rpe.py`) and agree with evo to 1e-6 m (tested against evo
//! itself). No file I/O happens here.

mod align;
mod depth;
mod error;
mod map_points;
mod segmentation;
mod stats;
mod trajectory;

pub use align::{umeyama, Alignment, Sim3};
pub use depth::{DepthAccumulator, DepthMetrics, ACCURATE_RATIO};
pub use error::EvalError;
pub use map_points::{MapAccumulator, MapMetrics, MapSample, MAP_TOLERANCE_M};
pub use segmentation::{ConfusionMatrix, SegmentationMetrics};
pub use stats::Stats;
pub use trajectory::{
    ate, rotation_ate, rpe, Association, AteOptions, AteResult, RpeDelta, RpeResult,
};
