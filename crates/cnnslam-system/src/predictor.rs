//! The predictor worker: runs the depth predictor (the CNN, later) on each new keyframe image,
//! off the tracking thread, and hands the result to the mapping thread.
//!
//! Owns: the predictor. Receives keyframe requests from tracking; sends predictions to mapping.

use std::time::Instant;

use cnnslam_core::Intrinsics;
use cnnslam_predict::DepthPredictor;
use crossbeam_channel::{Receiver, Sender};

use crate::messages::{KeyframeRequest, PredictedKeyframe};

/// Runs until the tracker stops requesting keyframes (or mapping stops listening).
pub fn run(
    predictor: &dyn DepthPredictor,
    intrinsics: &Intrinsics,
    requests: &Receiver<KeyframeRequest>,
    predictions: &Sender<PredictedKeyframe>,
) {
    for request in requests {
        let started = Instant::now();
        let prediction = predictor.predict(&request.frame, intrinsics);
        let failed = prediction.is_err();
        let sent = predictions.send(PredictedKeyframe {
            request,
            prediction,
            seconds: started.elapsed().as_secs_f64(),
        });
        if sent.is_err() || failed {
            break;
        }
    }
}
