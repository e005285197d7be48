//! ONNX networks for CNN-SLAM keyframes (ALGORITHM.md §7, issue 6), run in-process with tract:
//! a network and its model card ([`cnnslam_predict::model_card::ModelCard`]) make a
//! [`cnnslam_predict::DepthPredictor`] — `--depth onnx:MODEL.onnx`, or `--depth cnn` for the
//! network the project trained and ships ([`OnnxNetwork::shipped`]).
//!
//! Everything that can be wrong with a network is found when it is loaded, not at the first
//! keyframe: operators tract cannot run, an input size the graph does not take, outputs that are
//! missing or have another size than the card says (one inference on a blank image checks them).

mod network;
mod predictor;
mod resample;

pub use network::{card_path, NetError, OnnxNetwork, RawOutput};
pub use predictor::{network_input, project_classes};
pub use resample::upsample_bilinear;

/// The network trained by `cnnslam-train` and shipped with the project (`models/`), and its card.
pub mod shipped {
    /// The ONNX graph.
    pub const ONNX: &[u8] = include_bytes!("../../../models/fcrn-small.onnx");
    /// Its model card (the `file` key names the graph above).
    pub const CARD: &str = include_str!("../../../models/fcrn-small.toml");
}
