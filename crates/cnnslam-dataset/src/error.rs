//! The one error type of the dataset crate; every variant names the file (and line) at fault.

use std::path::PathBuf;

/// Why a sequence, calibration or trajectory could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file or folder could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A line of a text file is not what its format expects.
    #[error("{}:{line}: {message}", path.display())]
    Line {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// An image is missing, unreadable or of the wrong kind.
    #[error("{}: {message}", path.display())]
    Image { path: PathBuf, message: String },
    /// A calibration file is malformed or incomplete.
    #[error("calibration {}: {message}", path.display())]
    Calibration { path: PathBuf, message: String },
    /// The folder's contents do not make a sequence (no frames, nothing associates, …).
    #[error("{}: {message}", path.display())]
    Sequence { path: PathBuf, message: String },
    /// A frame index past the end of the sequence.
    #[error("frame {index} is out of range (the sequence has {len} frames)")]
    FrameOutOfRange { index: usize, len: usize },
}

impl DatasetError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn line(path: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        Self::Line {
            path: path.into(),
            line,
            message: message.into(),
        }
    }

    pub(crate) fn sequence(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Sequence {
            path: path.into(),
            message: message.into(),
        }
    }
}

pub type Result<T, E = DatasetError> = std::result::Result<T, E>;
