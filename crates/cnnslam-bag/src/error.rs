use std::path::Path;

use thiserror::Error;

/// What is wrong with a bag, naming the file and where possible the topic and message.
#[derive(Debug, Error)]
pub enum BagError {
    #[error("{path}: {message}")]
    File { path: String, message: String },
    #[error("{path}: corrupt or truncated MCAP after {after} messages: {message}")]
    Corrupt {
        path: String,
        after: usize,
        message: String,
    },
    #[error("{path}: topic {topic}, message {index}: {message}")]
    Message {
        path: String,
        topic: String,
        index: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    Topics { path: String, message: String },
}

impl BagError {
    pub(crate) fn file(path: &Path, e: &dyn std::fmt::Display) -> Self {
        Self::File {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }

    pub(crate) fn topics(path: &Path, message: impl Into<String>) -> Self {
        Self::Topics {
            path: path.display().to_string(),
            message: message.into(),
        }
    }
}
