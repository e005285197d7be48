//! The tracking thread: every frame is aligned against the current keyframe; when the keyframe
//! criterion fires, the frame goes to the mapping thread to become the next keyframe.
//!
//! Owns: the current keyframe (read-only, shared with mapping), the motion model, the pending
//! keyframe request. Receives frames and finished keyframes; sends keyframe requests and events.

use std::sync::Arc;
use std::time::Instant;

use cnnslam_core::{Frame, Intrinsics, Pose};
use cnnslam_tracking::{track, Brightness, Plane, Pyramid, TrackResult};
use crossbeam_channel::{Receiver, Sender};

use crate::config::SlamConfig;
use crate::error::SystemError;
use crate::keyframe::{keyframe_score, Keyframe};
use crate::motion::MotionModel;
use crate::system::{Event, FrameResult};

/// A frame that is to become a keyframe, with what the tracker already computed for it.
pub struct KeyframeRequest {
    pub id: usize,
    pub frame: Frame,
    pub pyramid: Pyramid,
    pub world_from_frame: Pose,
    pub parent: Option<usize>,
}

/// The channels of the tracking thread.
pub struct TrackingChannels {
    pub frames: Receiver<Result<Frame, SystemError>>,
    pub requests: Sender<KeyframeRequest>,
    pub keyframes: Receiver<Result<Arc<Keyframe>, SystemError>>,
    pub events: Sender<Event>,
}

struct Tracking<'a> {
    config: &'a SlamConfig,
    intrinsics: Intrinsics,
    deterministic: bool,
    channels: TrackingChannels,
    current: Option<Arc<Keyframe>>,
    pending: bool,
    next_id: usize,
    motion: MotionModel,
    brightness: Brightness,
}

/// Runs until the frames run out; returns an error if a frame could not be read or a keyframe
/// could not be made.
pub fn run(
    config: &SlamConfig,
    intrinsics: Intrinsics,
    deterministic: bool,
    channels: TrackingChannels,
) -> Result<(), SystemError> {
    let mut t = Tracking {
        config,
        intrinsics,
        deterministic,
        channels,
        current: None,
        pending: false,
        next_id: 0,
        motion: MotionModel::default(),
        brightness: Brightness::default(),
    };
    while let Ok(item) = t.channels.frames.recv() {
        t.process(item?)?;
    }
    Ok(())
}

impl Tracking<'_> {
    fn receive_keyframe(&mut self, block: bool) -> Result<(), SystemError> {
        if !self.pending {
            return Ok(());
        }
        let received = if block {
            self.channels
                .keyframes
                .recv()
                .map_err(|_| SystemError::Thread("mapping"))?
        } else {
            match self.channels.keyframes.try_recv() {
                Ok(k) => k,
                Err(crossbeam_channel::TryRecvError::Empty) => return Ok(()),
                Err(crossbeam_channel::TryRecvError::Disconnected) => {
                    return Err(SystemError::Thread("mapping"))
                }
            }
        };
        self.current = Some(received?);
        self.pending = false;
        // A new keyframe starts with its own brightness reference.
        self.brightness = Brightness::default();
        Ok(())
    }

    fn request_keyframe(
        &mut self,
        frame: Frame,
        pyramid: Pyramid,
        world_from_frame: Pose,
    ) -> Result<(), SystemError> {
        let request = KeyframeRequest {
            id: self.next_id,
            frame,
            pyramid,
            world_from_frame,
            parent: self.current.as_ref().map(|k| k.id),
        };
        self.next_id += 1;
        self.channels
            .requests
            .send(request)
            .map_err(|_| SystemError::Thread("mapping"))?;
        self.pending = true;
        Ok(())
    }

    fn emit(&self, result: FrameResult) -> Result<(), SystemError> {
        self.channels
            .events
            .send(Event::Frame(result))
            .map_err(|_| SystemError::Thread("main"))
    }

    fn process(&mut self, frame: Frame) -> Result<(), SystemError> {
        let started = Instant::now();
        let grey = Plane::from_rgb(&frame.rgb);
        let pyramid = Pyramid::with_detail(
            grey,
            &self.intrinsics,
            self.config.tracker.pyramid_levels,
            self.config.tracker.finest_width,
        );
        self.receive_keyframe(self.deterministic)?;
        let Some(keyframe) = self.current.clone() else {
            // The first frame is the first keyframe, at the origin of the world frame.
            let (index, timestamp) = (frame.index, frame.timestamp);
            self.request_keyframe(frame, pyramid, Pose::identity())?;
            self.receive_keyframe(true)?;
            self.motion.update(Pose::identity());
            let id = self.current.as_ref().map_or(0, |k| k.id);
            return self.emit(FrameResult::keyframe(
                index,
                timestamp,
                id,
                started.elapsed().as_secs_f64(),
            ));
        };
        let predicted = self
            .motion
            .predict()
            .unwrap_or(keyframe.world_from_keyframe);
        let guess = predicted.inverse() * keyframe.world_from_keyframe;
        let mut result = track(
            &keyframe.reference,
            &pyramid,
            &guess,
            self.brightness,
            &self.config.tracker,
        );
        if !result.ok {
            // Retry from the keyframe's own pose; take the retry only if it passes the checks
            // (a lower error alone can mean fewer points in view, not a better pose).
            let retry = track(
                &keyframe.reference,
                &pyramid,
                &Pose::identity(),
                self.brightness,
                &self.config.tracker,
            );
            if retry.ok {
                result = retry;
            }
        }
        let world_from_frame =
            cnnslam_core::se3::renormalized(keyframe.world_from_keyframe * result.pose.inverse());
        self.motion.update(world_from_frame);
        if result.ok {
            self.brightness = result.brightness;
        }
        let score = keyframe_score(
            &result.pose.inverse(),
            keyframe.reference.mean_inverse_depth,
            result.usage,
            &self.config.keyframes,
        );
        let frame_result = FrameResult::tracked(
            &frame,
            keyframe.id,
            world_from_frame,
            &result,
            score,
            started.elapsed().as_secs_f64(),
        );
        self.emit(frame_result)?;
        // A frame may become a keyframe when its residuals are mostly good, even if few pixels
        // have texture (a painted wall in view): waiting would only age the keyframe further.
        let trusted = result.good_ratio > self.config.tracker.min_good_ratio;
        if trusted && !self.pending && score > self.config.keyframes.threshold {
            self.request_keyframe(frame, pyramid, world_from_frame)?;
            if self.deterministic {
                self.receive_keyframe(true)?;
            }
        }
        Ok(())
    }
}

impl FrameResult {
    fn keyframe(index: usize, timestamp: f64, keyframe: usize, secs: f64) -> Self {
        Self {
            index,
            timestamp,
            world_from_camera: Pose::identity(),
            keyframe,
            good_ratio: 1.0,
            good_share: 1.0,
            usage: 1.0,
            iterations: 0,
            ok: true,
            keyframe_score: 0.0,
            brightness_gain: 1.0,
            brightness_offset: 0.0,
            track_secs: secs,
        }
    }

    fn tracked(
        frame: &Frame,
        keyframe: usize,
        world_from_camera: Pose,
        r: &TrackResult,
        score: f64,
        secs: f64,
    ) -> Self {
        Self {
            index: frame.index,
            timestamp: frame.timestamp,
            world_from_camera,
            keyframe,
            good_ratio: r.good_ratio,
            good_share: r.good_share,
            usage: r.usage,
            iterations: r.iterations,
            ok: r.ok,
            keyframe_score: score,
            brightness_gain: r.brightness.a,
            brightness_offset: r.brightness.b,
            track_secs: secs,
        }
    }
}
