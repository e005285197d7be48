//! Why a run stopped.

/// Errors of a SLAM run.
#[derive(Debug, thiserror::Error)]
pub enum SystemError {
    /// Reading the sequence failed.
    #[error(transparent)]
    Dataset(#[from] cnnslam_dataset::DatasetError),
    /// The depth source cannot give a keyframe its depth.
    #[error("depth source `{source_name}`: {message}")]
    Depth {
        source_name: String,
        message: String,
    },
    /// The configuration is invalid.
    #[error("configuration {origin}: {message}")]
    Config { origin: String, message: String },
    /// A thread of the system stopped unexpectedly.
    #[error("the {0} thread stopped unexpectedly")]
    Thread(&'static str),
}
