//! The mapping thread: turns keyframe requests into keyframes — depth from the depth source,
//! tracking points at every pyramid level — and hands them to the tracker.
//!
//! Owns: the depth source. Receives keyframe requests; sends keyframes and events.
//! (Depth fusion and stereo refinement of keyframes join here in a later issue.)

use std::sync::Arc;
use std::time::Instant;

use cnnslam_tracking::KeyframeReference;
use crossbeam_channel::{Receiver, Sender};

use crate::config::SlamConfig;
use crate::depth_source::DepthSource;
use crate::error::SystemError;
use crate::keyframe::{Keyframe, KeyframeRecord};
use crate::system::Event;
use crate::tracking::KeyframeRequest;

/// Runs until the tracker stops sending requests. Returns the seconds spent per keyframe.
pub fn run(
    config: &SlamConfig,
    depth: &dyn DepthSource,
    requests: &Receiver<KeyframeRequest>,
    keyframes: &Sender<Result<Arc<Keyframe>, SystemError>>,
    events: &Sender<Event>,
) -> Result<Vec<f64>, SystemError> {
    let mut seconds = Vec::new();
    for request in requests {
        let started = Instant::now();
        let (inverse_depth, inverse_depth_variance) = match depth.keyframe_depth(&request.frame) {
            Ok(d) => d,
            Err(e) => {
                let message = e.to_string();
                // The tracker waits for this keyframe: tell it, then stop.
                let _ = keyframes.send(Err(e));
                return Err(SystemError::Depth {
                    source_name: depth.name().to_owned(),
                    message,
                });
            }
        };
        let reference = KeyframeReference::new(
            &request.pyramid,
            &inverse_depth,
            &inverse_depth_variance,
            &config.tracker,
        );
        let widths: Vec<usize> = request
            .pyramid
            .levels
            .iter()
            .map(|l| l.image.width)
            .collect();
        let (finest, _) = config.tracker.tracked_levels(&widths);
        let record = KeyframeRecord {
            id: request.id,
            frame_index: request.frame.index,
            timestamp: request.frame.timestamp,
            world_from_keyframe: request.world_from_frame,
            parent: request.parent,
            points: reference.levels.get(finest).map_or(0, Vec::len),
            mean_inverse_depth: reference.mean_inverse_depth,
        };
        let keyframe = Keyframe {
            id: request.id,
            frame_index: request.frame.index,
            timestamp: request.frame.timestamp,
            world_from_keyframe: request.world_from_frame,
            parent: request.parent,
            inverse_depth,
            inverse_depth_variance,
            reference,
        };
        seconds.push(started.elapsed().as_secs_f64());
        events
            .send(Event::Keyframe(record))
            .map_err(|_| SystemError::Thread("main"))?;
        // The tracker may have finished the sequence while this keyframe was being made (one
        // asked for at the last frames); the keyframe is recorded all the same.
        let _ = keyframes.send(Ok(Arc::new(keyframe)));
    }
    Ok(seconds)
}
