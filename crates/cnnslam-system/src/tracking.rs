//! The tracking thread: every frame is aligned against the current keyframe; when the keyframe
//! criterion fires, the frame goes to the mapping thread to become the next keyframe.
//!
//! Owns: the current keyframe (read-only, shared with mapping), the motion model, the pending
//! keyframe request. Receives frames and new or refined keyframes; sends keyframe requests (to
//! the predictor), tracked frames (to mapping, for stereo refinement) and events.

use std::sync::Arc;
use std::time::Instant;

use cnnslam_core::{Frame, Intrinsics, Pose};
use cnnslam_tracking::{track, Brightness, Plane, Pyramid, TrackResult};
use crossbeam_channel::{Receiver, Sender};

use crate::config::SlamConfig;
use crate::error::SystemError;
use crate::keyframe::{keyframe_score, Keyframe};
use crate::mapping::TrackedFrame;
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
    pub tracked: Sender<TrackedFrame>,
    pub keyframes: Receiver<Result<Arc<Keyframe>, SystemError>>,
    pub events: Sender<Event>,
}

struct Tracking<'a> {
    config: &'a SlamConfig,
    intrinsics: Intrinsics,
    deterministic: bool,
    channels: TrackingChannels,
    current: Option<Arc<Keyframe>>,
    /// The id of the keyframe asked for and not yet received.
    pending: Option<usize>,
    next_id: usize,
    /// Tracked frames mapping was too busy to take (not deterministic mode).
    skipped_refinements: usize,
    /// Running mean of the good ratio of tracked frames (see [`crate::config::TrackingConfig`]).
    quality: Option<f64>,
    /// Frames since the last one that tracked well, and its pose (the plausibility check).
    frames_since_ok: usize,
    last_good: Option<Pose>,
    motion: MotionModel,
    brightness: Brightness,
}

/// Runs until the frames run out; returns how many tracked frames mapping was too busy to
/// take, or an error if a frame could not be read or a keyframe could not be made.
pub fn run(
    config: &SlamConfig,
    intrinsics: Intrinsics,
    deterministic: bool,
    channels: TrackingChannels,
) -> Result<usize, SystemError> {
    let mut t = Tracking {
        config,
        intrinsics,
        deterministic,
        channels,
        current: None,
        pending: None,
        next_id: 0,
        skipped_refinements: 0,
        quality: None,
        frames_since_ok: 0,
        last_good: None,
        motion: MotionModel::default(),
        brightness: Brightness::default(),
    };
    while let Ok(item) = t.channels.frames.recv() {
        t.process(item?)?;
    }
    Ok(t.skipped_refinements)
}

impl Tracking<'_> {
    /// Takes what mapping sent: a refined version of the current keyframe replaces it, the
    /// pending new keyframe becomes current. `block` waits for one message; otherwise only
    /// what has arrived is taken.
    fn receive(&mut self, block: bool) -> Result<(), SystemError> {
        let mut wait = block;
        loop {
            let received = if wait {
                wait = false;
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
            let keyframe = received?;
            if Some(keyframe.id) == self.pending {
                self.current = Some(keyframe);
                self.pending = None;
                // A new keyframe starts with its own brightness reference.
                self.brightness = Brightness::default();
            } else if self.current.as_ref().is_some_and(|c| c.id == keyframe.id) {
                self.current = Some(keyframe);
            }
        }
    }

    /// Whether `r`'s good ratio fell suddenly below its running mean: the sign of a track that
    /// converged to a wrong pose, while its residuals may still look acceptable.
    fn is_drop(&self, r: &TrackResult) -> bool {
        self.quality
            .is_some_and(|m| r.good_ratio < self.config.tracking.quality_drop * m)
    }

    /// Waits until the pending keyframe has arrived.
    fn receive_pending(&mut self) -> Result<(), SystemError> {
        while self.pending.is_some() {
            self.receive(true)?;
        }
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
        self.pending = Some(self.next_id);
        self.next_id += 1;
        self.channels
            .requests
            .send(request)
            .map_err(|_| SystemError::Thread("predictor"))?;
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
        if self.deterministic {
            self.receive_pending()?;
        } else {
            self.receive(false)?;
        }
        let Some(keyframe) = self.current.clone() else {
            // The first frame is the first keyframe, at the origin of the world frame.
            let (index, timestamp) = (frame.index, frame.timestamp);
            self.request_keyframe(frame, pyramid, Pose::identity())?;
            self.receive_pending()?;
            self.motion.update(timestamp, Pose::identity());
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
            .predict(frame.timestamp)
            .unwrap_or(keyframe.world_from_keyframe);
        let guess = predicted.inverse() * keyframe.world_from_keyframe;
        let track_from = |start: &Pose, brightness| {
            track(
                &keyframe.reference,
                &pyramid,
                start,
                brightness,
                &self.config.tracker,
            )
        };
        // A result that puts the camera implausibly far from the constant-velocity prediction
        // (or, after frames that did not track well, from the last one that did) converged to
        // a wrong minimum, whatever its residuals say. The allowance grows with each frame
        // since that last good one, so that the track can be found again.
        let anchor = match (self.frames_since_ok, self.last_good) {
            (0, _) | (_, None) => predicted,
            (_, Some(good)) => good,
        };
        #[allow(clippy::cast_precision_loss)]
        let max_jump = self.config.tracking.max_jump * (1 + self.frames_since_ok) as f64;
        let plausible = |r: &TrackResult| {
            let world_from_frame = keyframe.world_from_keyframe * r.pose.inverse();
            (world_from_frame.translation.vector - anchor.translation.vector).norm() <= max_jump
        };
        let mut result = track_from(&guess, self.brightness);
        let mut jumped = !plausible(&result);
        if !result.ok || jumped || self.is_drop(&result) {
            // Retry from the last trusted pose (no motion) and from the keyframe's own pose; take
            // a plausible retry only if it passes the checks (a lower error alone can mean
            // fewer points in view, not a better pose) and its residuals are better.
            let mut starts = vec![Pose::identity()];
            if let Some(last) = self.motion.last() {
                starts.insert(0, last.inverse() * keyframe.world_from_keyframe);
            }
            for start in starts {
                let retry = track_from(&start, self.brightness);
                if retry.ok
                    && plausible(&retry)
                    && (jumped || !result.ok || retry.good_ratio > result.good_ratio)
                {
                    result = retry;
                    jumped = false;
                }
            }
        }
        if jumped {
            // Nothing plausible: the frame stays where the last good one was, untrusted.
            result.pose = anchor.inverse() * keyframe.world_from_keyframe;
            result.ok = false;
            result.good_ratio = 0.0;
        }
        let dropped = self.is_drop(&result);
        if result.ok && !dropped {
            self.frames_since_ok = 0;
            self.last_good = Some(keyframe.world_from_keyframe * result.pose.inverse());
        } else {
            self.frames_since_ok += 1;
        }
        if result.ok {
            let q = self.config.tracking.quality_smoothing;
            self.quality = Some(
                self.quality
                    .map_or(result.good_ratio, |m| m + q * (result.good_ratio - m)),
            );
        }
        let world_from_frame =
            cnnslam_core::se3::renormalized(keyframe.world_from_keyframe * result.pose.inverse());
        // A frame after a sudden drop of quality still moves the motion model: with exact depth
        // such frames are mostly right, and leaving them out raised office2's ATE (`--depth
        // gt`) from 6.5 to 8.4 mm.
        if result.ok {
            self.motion.update(frame.timestamp, world_from_frame);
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
        // have texture (a painted wall in view): waiting would only age the keyframe further;
        // not after a sudden drop of quality (a wrong pose would become a keyframe's).
        let trusted = result.good_ratio > self.config.tracker.min_good_ratio && !dropped;
        // A new keyframe when the score says the frame is far enough, or when tracking is
        // still trusted but too few good pixels remain (the keyframe is losing the view):
        // waiting longer would end in a lost track.
        let threshold = if keyframe.exact_depth {
            self.config.keyframes.exact_depth_threshold
        } else {
            self.config.keyframes.threshold
        };
        let needed = score > threshold || !result.ok;
        if trusted && self.pending.is_none() && needed {
            self.request_keyframe(frame, pyramid, world_from_frame)?;
            if self.deterministic {
                self.receive_pending()?;
            }
        } else if trusted && self.config.mapping.refine && !keyframe.exact_depth {
            self.send_for_refinement(&frame, keyframe.id, pyramid, result.pose)?;
        }
        Ok(())
    }

    /// Hands a tracked frame to mapping for stereo refinement of its keyframe. In deterministic
    /// mode the tracker waits for the refined keyframe; otherwise a busy mapping thread misses
    /// the frame (counted) rather than slowing tracking down.
    fn send_for_refinement(
        &mut self,
        frame: &Frame,
        keyframe: usize,
        pyramid: Pyramid,
        frame_from_keyframe: Pose,
    ) -> Result<(), SystemError> {
        let Some(level0) = pyramid.levels.into_iter().next() else {
            return Ok(());
        };
        let tracked = TrackedFrame {
            frame_index: frame.index,
            timestamp: frame.timestamp,
            keyframe,
            image: level0.image,
            frame_from_keyframe,
        };
        if self.deterministic {
            self.channels
                .tracked
                .send(tracked)
                .map_err(|_| SystemError::Thread("mapping"))?;
            self.receive(true)?;
        } else if let Err(crossbeam_channel::TrySendError::Full(_)) =
            self.channels.tracked.try_send(tracked)
        {
            self.skipped_refinements += 1;
        }
        Ok(())
    }
}

impl FrameResult {
    /// The result of a frame that became `keyframe` at the origin without being tracked (the
    /// first frame): identity pose, every quality measure perfect.
    #[must_use]
    pub fn keyframe(index: usize, timestamp: f64, keyframe: usize, secs: f64) -> Self {
        Self {
            index,
            timestamp,
            world_from_camera: Pose::identity(),
            keyframe,
            good_ratio: 1.0,
            good_share: 1.0,
            usage: 1.0,
            iterations: 0,
            residual: 0.0,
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
            residual: r.error,
            ok: r.ok,
            keyframe_score: score,
            brightness_gain: r.brightness.a,
            brightness_offset: r.brightness.b,
            track_secs: secs,
        }
    }
}
