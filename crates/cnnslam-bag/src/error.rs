use std::path::{Path, PathBuf};

use thiserror::Error;

/// What is wrong with a bag: the file, and the problem (which names the topic and message where
/// there is one).
#[derive(Debug, Error)]
#[error("{}: {problem}", path.display())]
pub struct BagError {
    pub path: PathBuf,
    pub problem: BagProblem,
}

/// The problem of a [`BagError`], without the file's name.
#[derive(Debug, Error)]
pub enum BagProblem {
    /// The file could not be opened or read.
    #[error("{0}")]
    File(String),
    #[error("corrupt or truncated MCAP after {after} messages: {message}")]
    Corrupt { after: usize, message: String },
    #[error("topic {topic}, message {index}: {message}")]
    Message {
        topic: String,
        index: usize,
        message: String,
    },
    /// The topics asked for are missing or of the wrong kind.
    #[error("{0}")]
    Topics(String),
}

impl BagError {
    pub(crate) fn new(path: &Path, problem: BagProblem) -> Self {
        Self {
            path: path.to_owned(),
            problem,
        }
    }

    pub(crate) fn file(path: &Path, e: &dyn std::fmt::Display) -> Self {
        Self::new(path, BagProblem::File(e.to_string()))
    }

    pub(crate) fn topics(path: &Path, message: impl Into<String>) -> Self {
        Self::new(path, BagProblem::Topics(message.into()))
    }
}
