//! One frame's pose against one keyframe, with the checks a photometric track needs beyond its
//! residuals: the motion model's guess, a recovery from other starts when that fails, and the
//! plausibility of what comes out. Used by the tracking thread (and only there).

use cnnslam_core::Pose;
use cnnslam_tracking::{
    rotated_starts, track_from_starts, track_near, Brightness, Pyramid, ShutterMotion, TrackResult,
};

use crate::config::SlamConfig;
use crate::motion::MotionModel;
use cnnslam_map::Keyframe;

/// Where tracking starts from.
#[derive(Clone, Copy)]
pub enum Start {
    /// The constant-velocity prediction at this timestamp.
    MotionModel(f64),
    /// A `world_from_frame` known better, searched around widely.
    Wide(Pose),
    /// A guess for a lost camera, searched around widely and taken wherever it lands (the
    /// camera may have been carried anywhere while lost): the caller's stricter checks are the
    /// only guard.
    Anywhere(Pose),
}

/// What the tracker keeps from frame to frame.
pub struct FrameTracker {
    pub motion: MotionModel,
    /// The brightness change of the last trusted frame from its keyframe: the next frame's
    /// starting value.
    pub brightness: Brightness,
    /// Frames since the last one that tracked well, and its pose (the plausibility check).
    frames_since_ok: usize,
    last_good: Option<Pose>,
}

/// One frame tracked against one keyframe.
pub struct Tracked {
    /// `frame_from_keyframe` and the quality figures.
    pub result: TrackResult,
    /// Nothing plausible was found: the pose is the last good one's, and not trusted.
    pub jumped: bool,
    /// The motion model's guess failed and another start gave a result that passed.
    pub recovered: bool,
}

impl Tracked {
    /// Whether the frame's pose can be built on: most residuals are not gross errors and the
    /// pose is plausible. (A trusted frame may still fail the good-pixel share of
    /// [`TrackResult::ok`]: a painted wall in view.)
    pub fn trusted(&self, config: &SlamConfig) -> bool {
        self.result.good_ratio > config.tracker.min_good_ratio && !self.jumped
    }
}

impl FrameTracker {
    pub fn new(motion: MotionModel, brightness: Brightness) -> Self {
        Self {
            motion,
            brightness,
            frames_since_ok: 0,
            last_good: None,
        }
    }

    /// Tracks the next frame (of `pyramid`, taken at `timestamp`) against `keyframe`: from the
    /// motion model's guess, and when that fails or jumps from the best of the other starts.
    pub fn track_next(
        &self,
        keyframe: &Keyframe,
        world_from_keyframe: Pose,
        pyramid: &Pyramid,
        timestamp: f64,
        config: &SlamConfig,
    ) -> Tracked {
        let placed = (keyframe, world_from_keyframe);
        self.track(placed, pyramid, Start::MotionModel(timestamp), config)
    }

    /// Tracks a frame against `keyframe` (at `world_from_keyframe`) from `start`:
    /// [`Start::Wide`] for a frame whose pose is known better than the motion model's guess
    /// (the estimate may have drifted from the keyframe's), [`Start::Anywhere`] for a lost
    /// camera (relocalisation).
    pub fn track_from(
        &self,
        keyframe: &Keyframe,
        world_from_keyframe: Pose,
        pyramid: &Pyramid,
        start: Start,
        config: &SlamConfig,
    ) -> Tracked {
        self.track((keyframe, world_from_keyframe), pyramid, start, config)
    }

    /// Tracks the frame of `pyramid` against `keyframe` (at its current pose): from the guess
    /// of `start`, and when that fails or jumps (or always, for [`Start::Wide`]), from the best
    /// of the other starts (no motion, the keyframe's pose, and both turned about every axis,
    /// DSO's set).
    fn track(
        &self,
        (keyframe, world_from_keyframe): (&Keyframe, Pose),
        pyramid: &Pyramid,
        start: Start,
        config: &SlamConfig,
    ) -> Tracked {
        let moving = self.rows_moving_with_estimate(pyramid, world_from_keyframe, start);
        let pyramid = moving.as_ref().unwrap_or(pyramid);
        let (predicted, wide) = match start {
            Start::MotionModel(timestamp) => (self.motion.predict(timestamp), false),
            Start::Wide(world_from_frame) | Start::Anywhere(world_from_frame) => {
                (Some(world_from_frame), true)
            }
        };
        let anywhere = matches!(start, Start::Anywhere(_));
        let predicted = predicted.unwrap_or(world_from_keyframe);
        let guess = predicted.inverse() * world_from_keyframe;
        // A result that puts the camera implausibly far from the constant-velocity prediction
        // (or, after frames that did not track well, from the last one that did) converged to
        // a wrong minimum, whatever its residuals say. The allowance grows with each frame
        // since that last good one, so that the track can be found again.
        let anchor = match (self.frames_since_ok, self.last_good) {
            (0, _) | (_, None) => predicted,
            (_, Some(good)) => good,
        };
        #[expect(clippy::cast_precision_loss)]
        let max_jump = config.tracking.max_jump * (1 + self.frames_since_ok) as f64;
        let plausible = |r: &TrackResult| {
            if anywhere {
                return true;
            }
            let world_from_frame = world_from_keyframe * r.pose.inverse();
            (world_from_frame.translation.vector - anchor.translation.vector).norm() <= max_jump
        };
        // The motion prior holds the camera near the motion model's prediction, for every
        // start; a pose known otherwise (or a lost camera's) has no prediction to hold to.
        let prior = (!wide).then_some(&guess);
        let reference = &keyframe.reference;
        let mut result = track_near(
            reference,
            pyramid,
            &guess,
            self.brightness,
            prior,
            &config.tracker,
        );
        let mut jumped = !plausible(&result);
        let mut recovered = false;
        if wide || !result.ok || jumped {
            let starts = self.recovery_starts(&guess, world_from_keyframe, config);
            // Take a plausible retry only if it passes the checks (a lower error alone can
            // mean fewer points in view, not a better pose) and matches better.
            if let Some(retry) = track_from_starts(
                reference,
                pyramid,
                &starts,
                self.brightness,
                prior,
                &config.tracker,
            ) {
                if retry.ok
                    && plausible(&retry)
                    && (jumped || !result.ok || retry.inlier_ratio > result.inlier_ratio)
                {
                    recovered = !result.ok || jumped;
                    result = retry;
                    jumped = false;
                }
            }
        }
        if jumped {
            result.pose = anchor.inverse() * world_from_keyframe;
            result.ok = false;
            result.good_ratio = 0.0;
            result.inlier_ratio = 0.0;
        }
        Tracked {
            result,
            jumped,
            recovered,
        }
    }

    /// The frame of `pyramid` with its rows moved at the velocity of the pose being estimated
    /// against a keyframe at `world_from_keyframe` ([`MotionModel::velocity_since_last`]),
    /// when its rows are moved at all and it follows the last trusted frame (the motion
    /// model's start); none where the frame keeps its own velocity.
    fn rows_moving_with_estimate(
        &self,
        pyramid: &Pyramid,
        world_from_keyframe: Pose,
        start: Start,
    ) -> Option<Pyramid> {
        let Start::MotionModel(timestamp) = start else {
            return None;
        };
        let shutter = pyramid.shutter?;
        let velocity = self
            .motion
            .velocity_since_last(timestamp, &world_from_keyframe)?;
        // The levels are shared: the copy costs no image.
        let mut moving = pyramid.clone();
        moving.shutter = Some(ShutterMotion {
            velocity,
            ..shutter
        });
        Some(moving)
    }

    /// The starts of a recovery, `frame_from_keyframe`, likeliest first: the motion model's
    /// guess, no motion since the last trusted frame, the keyframe's own pose, then the first
    /// two turned by each of `recovery_rotations_deg` about the 26 axes.
    fn recovery_starts(
        &self,
        guess: &Pose,
        world_from_keyframe: Pose,
        config: &SlamConfig,
    ) -> Vec<Pose> {
        let mut starts = vec![*guess];
        if let Some(last) = self.motion.last() {
            starts.push(last.inverse() * world_from_keyframe);
        }
        starts.push(Pose::identity());
        let bases: Vec<Pose> = starts.iter().take(2).copied().collect();
        for &degrees in &config.tracking.recovery_rotations_deg {
            for base in &bases {
                starts.extend(rotated_starts(base, degrees.to_radians()));
            }
        }
        starts
    }

    /// Takes what `tracked` says about the camera into the motion model, the brightness and
    /// the quality checks of the next frame.
    pub fn accept(&mut self, tracked: &Tracked, world_from_keyframe: Pose, timestamp: f64) {
        let r = &tracked.result;
        let world_from_frame =
            cnnslam_core::se3::renormalized(world_from_keyframe * r.pose.inverse());
        if r.ok {
            self.frames_since_ok = 0;
            self.last_good = Some(world_from_frame);
            self.motion.update(timestamp, world_from_frame);
            self.brightness = r.brightness;
        } else {
            self.frames_since_ok += 1;
        }
    }
}

impl FrameTracker {
    /// Moves what it keeps in world coordinates by `correction` (`new_world_from_old`): the
    /// pose graph moved the current keyframe.
    pub fn rebase(&mut self, correction: &Pose) {
        self.motion.rebase(correction);
        if let Some(good) = self.last_good.as_mut() {
            *good = cnnslam_core::se3::renormalized(correction * *good);
        }
    }
}
