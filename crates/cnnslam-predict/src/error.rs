//! What can go wrong when predicting.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    #[error("frame {index} (t = {timestamp:.6}) has no ground-truth depth; --depth {predictor} needs a dataset with depth")]
    NoGroundTruth {
        predictor: &'static str,
        index: usize,
        timestamp: f64,
    },
    #[error("no prediction for frame {index} ('{name}', t = {timestamp:.6}) in {}: expected a file named {name}.png, {name}_depth.png, .npy or .tiff (or one named by the timestamp)", dir.display())]
    Missing {
        dir: PathBuf,
        index: usize,
        name: String,
        timestamp: f64,
    },
    #[error("{0}")]
    Mismatch(String),
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
}

impl PredictError {
    pub(crate) fn file(path: &std::path::Path, message: impl Into<String>) -> Self {
        Self::File {
            path: path.to_owned(),
            message: message.into(),
        }
    }
}
