use thiserror::Error;

/// Why a visualisation output could not be opened or written.
#[derive(Debug, Error)]
pub enum VizError {
    #[error("Rerun ({what}): {message}")]
    Rerun { what: String, message: String },
    #[error("{path}: {message}")]
    File { path: String, message: String },
    #[error("the visualisation thread stopped unexpectedly")]
    Thread,
}

impl VizError {
    pub(crate) fn rerun(what: &str, e: impl std::fmt::Display) -> Self {
        Self::Rerun {
            what: what.to_owned(),
            message: e.to_string(),
        }
    }
}
