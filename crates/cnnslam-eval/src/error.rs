//! Why an evaluation could not be computed.

/// Evaluation errors; inputs are data, so every one says what was missing or wrong.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EvalError {
    /// Too few poses matched by timestamp to align the trajectories.
    #[error("only {matched} pose pairs matched within {max_dt} s (at least {needed} are needed); check the timestamps, --max-dt and --offset")]
    TooFewPairs {
        matched: usize,
        needed: usize,
        max_dt: f64,
    },
    /// The matched positions do not determine an alignment (all in one point).
    #[error("the matched estimated positions are all the same point; no alignment is defined")]
    Degenerate,
    /// No pose pair is separated by the requested RPE interval.
    #[error("no pose pairs are {0} apart; use a shorter --rpe-delta")]
    NoRpePairs(String),
    /// Two images to compare differ in size.
    #[error("{what}: prediction is {pred_w}×{pred_h}, ground truth {gt_w}×{gt_h}")]
    SizeMismatch {
        what: String,
        pred_w: u32,
        pred_h: u32,
        gt_w: u32,
        gt_h: u32,
    },
}

/// Fails unless a prediction and its ground truth have the same size (`what` names the pair).
pub(crate) fn check_same_size(
    predicted: (u32, u32),
    truth: (u32, u32),
    what: &str,
) -> Result<(), EvalError> {
    if predicted == truth {
        return Ok(());
    }
    Err(EvalError::SizeMismatch {
        what: what.to_owned(),
        pred_w: predicted.0,
        pred_h: predicted.1,
        gt_w: truth.0,
        gt_h: truth.1,
    })
}
