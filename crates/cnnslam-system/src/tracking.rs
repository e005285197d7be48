//! The tracking thread: every frame is aligned against the current keyframe; when the keyframe
//! criterion fires, the frame goes to the mapping thread to become the next keyframe.
//!
//! Owns: the current keyframe (read-only, shared with mapping), the motion model, the pending
//! keyframe request, the last trusted frame (the keyframe to fall back on when a frame fails).
//! Receives frames and new or refined keyframes; sends keyframe requests (to the predictor),
//! tracked frames (to mapping, for stereo refinement) and events.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Instant;

use cnnslam_core::{Calibration, Frame, Intrinsics, Pose};
use cnnslam_tracking::{Brightness, Plane, Pyramid, TrackResult, Velocity};
use crossbeam_channel::{Receiver, Sender};
use nalgebra::Vector6;
use serde::Serialize;

use crate::config::SlamConfig;
use crate::error::SystemError;
use crate::events::{Event, FrameResult};
use crate::keyframe::{keyframe_score, predicted_score};
use crate::messages::{KeyframeRequest, PoseUpdate, TrackedFrame};
use crate::motion::{tracking_shutter, MotionModel};
use crate::track_frame::{FrameTracker, Start, Tracked};
use cnnslam_map::{most_alike, Keyframe, ParentEdge, Thumbnail};

/// What tracking waits for (the run's `--mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pacing {
    /// Every keyframe it asks for, every refinement and the pose graph after each keyframe:
    /// identical input gives identical output.
    LockStep,
    /// Mapping, when its queue of tracked frames is full: a camera's frames are dropped at the
    /// input then (the reader), rather than refinements, so every tracked frame refines its
    /// keyframe as in lock-step, at the frame rate the machine keeps up with.
    Mapping,
    /// Nothing: a busy mapping thread misses the frames it has no room for (throughput).
    Nothing,
}

/// The channels of the tracking thread.
pub struct TrackingChannels {
    pub frames: Receiver<Result<Frame, SystemError>>,
    pub requests: Sender<KeyframeRequest>,
    pub tracked: Sender<TrackedFrame>,
    pub keyframes: Receiver<Result<Arc<Keyframe>, SystemError>>,
    /// The pose graph's poses (none without the pose graph).
    pub poses: Option<Receiver<PoseUpdate>>,
    pub events: Sender<Event>,
}

/// What the tracking thread counts over a run (`run.json`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct TrackingCounts {
    /// Trusted frames that refined nothing (always 0 in lock-step): the mapping queue was
    /// full, more than 16 waited for a keyframe being made, or one that waited
    /// did not track well against it.
    pub skipped_refinements: usize,
    /// Frames that failed from the motion model's guess and tracked well from another start.
    pub recovered: usize,
    /// Keyframes made from the last trusted frame because the frame after it failed; and
    /// how many of those failed frames then tracked against the new keyframe.
    pub fallback_keyframes: usize,
    pub recovered_by_fallback: usize,
    /// Times an old keyframe was taken up again instead of making a new one.
    pub reused_keyframes: usize,
    /// 1 when the last trusted frame became a keyframe at the end of the input
    /// (`keyframes.final_ratio`), else 0.
    pub final_keyframes: usize,
    /// Frames without a depth image where the keyframe depth needs one (`gt`, `degraded-gt`):
    /// they never become keyframes, and those before the first keyframe are not tracked.
    pub frames_without_depth: usize,
    pub untracked_before_first_keyframe: usize,
    /// Frames without a trusted pose (written as lost), and the times tracking was found
    /// again against a keyframe after it had been lost.
    pub lost_frames: usize,
    pub relocalisations: usize,
    /// The frame whose exposure change switched affine brightness on
    /// (`tracking.auto_exposure`); none if it never did.
    pub auto_exposure_from: Option<usize>,
}

/// Which keyframe a trusted frame refines.
enum Refines {
    /// The current one (its id), from the pose tracked against it.
    Current(usize, Pose),
    /// The pending one, from this pose relative to it through the world poses, once it
    /// arrives.
    Pending(Pose),
    Nothing,
}

/// What a tracked frame means for the keyframes.
struct KeyframeDecision {
    world_from_frame: Pose,
    score: f64,
    needed: bool,
}

/// A trusted frame kept until the next one, in case the next fails and it must become the
/// keyframe.
struct TrustedFrame {
    frame: Frame,
    pyramid: Pyramid,
    world_from_frame: Pose,
    /// How it was tracked against its keyframe.
    parent: ParentEdge,
    /// Its keyframe score over the keyframe's threshold.
    score_ratio: f64,
}

/// A frame trusted while the pending keyframe was being made (outside lock-step), kept to
/// refine that keyframe once it arrives.
struct WaitingFrame {
    frame_index: usize,
    timestamp: f64,
    pyramid: Pyramid,
    /// Its pose relative to the pending keyframe through the world poses (the start of its
    /// tracking against it).
    frame_from_pending: Pose,
    /// The camera's velocity then ([`TrackedFrame::velocity`]).
    velocity: Option<Vector6<f64>>,
    /// The id of the keyframe it waits for.
    keyframe: usize,
}

/// At most this many frames wait for the pending keyframe (an image pyramid each, 1.6 MB at
/// 640×480; the shipped network and the fusion take ~8–11 frames' time on a loaded 2-core
/// machine); later ones are counted as skipped refinements.
const WAITING_AT_MOST: usize = 16;

/// Once their keyframe has arrived, at most this many waiting frames are tracked against it
/// per frame processed: the work its arrival brings is spread over the frames after it. All at
/// once, the frame it arrived with took 40–60 ms in realtime mode (one frame in a keyframe's
/// ~17, so the 99th percentile of tracking's time per frame), against ~3 ms per frame.
const WAITING_PER_FRAME: usize = 2;

/// How often tracking, waiting for room in mapping's queue, takes what was sent to it.
const ROOM_POLL: std::time::Duration = std::time::Duration::from_millis(2);

struct Tracking {
    /// The run's settings; `tracker.affine_brightness` switches on when the camera shows
    /// auto exposure ([`Tracking::watch_exposure`]).
    config: SlamConfig,
    intrinsics: Intrinsics,
    /// The camera's rolling-shutter readout time (0: global shutter).
    readout_secs: f64,
    /// The last keyframe a frame was sent to mapping for (which settles its velocity).
    settled_velocity: Option<usize>,
    /// What tracking waits for (lock-step, mapping, nothing).
    pacing: Pacing,
    /// A frame can become a keyframe only with a depth image (ground-truth depth sources).
    keyframes_need_depth: bool,
    channels: TrackingChannels,
    current: Option<Arc<Keyframe>>,
    /// Every keyframe so far, by id, in its latest version (for reuse).
    store: BTreeMap<usize, Arc<Keyframe>>,
    /// Every keyframe's current pose (`world_from_keyframe`): as the tracker made it, then as
    /// the pose graph moves it; and how each was placed relative to its parent (to move the
    /// keyframes the graph does not hold yet with their parents).
    poses: BTreeMap<usize, Pose>,
    parents: BTreeMap<usize, ParentEdge>,
    /// The id of the keyframe asked for and not yet received, and the frames trusted since.
    pending: Option<usize>,
    waiting: Vec<WaitingFrame>,
    next_id: usize,
    counts: TrackingCounts,
    /// The inlier ratio of the first frame trusted against each keyframe: the keyframe
    /// criterion compares later frames with it. Kept when a keyframe is taken up again (reuse,
    /// relocalisation): measured from the first frame after that instead, a keyframe taken up
    /// at a poor match never faded, and on fr1/rpy the alignment then slid 0.5 m in 8 frames.
    first_inliers: BTreeMap<usize, f64>,
    last_trusted: Option<TrustedFrame>,
    tracker: FrameTracker,
    /// Frames in a row without a trusted pose.
    untrusted_run: usize,
}

/// Runs until the frames run out; returns what it counted, or an error if a frame could not
/// be read or a keyframe could not be made.
pub fn run(
    config: &SlamConfig,
    calibration: &Calibration,
    pacing: Pacing,
    keyframes_need_depth: bool,
    channels: TrackingChannels,
) -> Result<TrackingCounts, SystemError> {
    let mut t = Tracking {
        config: config.clone(),
        intrinsics: calibration.intrinsics,
        readout_secs: calibration.rolling_shutter_secs,
        settled_velocity: None,
        pacing,
        keyframes_need_depth,
        channels,
        current: None,
        store: BTreeMap::new(),
        poses: BTreeMap::new(),
        parents: BTreeMap::new(),
        pending: None,
        waiting: Vec::new(),
        next_id: 0,
        counts: TrackingCounts::default(),
        first_inliers: BTreeMap::new(),
        last_trusted: None,
        tracker: FrameTracker::new(MotionModel::default(), Brightness::default()),
        untrusted_run: 0,
    };
    while let Ok(item) = t.channels.frames.recv() {
        t.process(item?)?;
    }
    // The last frames waited for a keyframe that is still being made.
    t.receive_pending()?;
    t.refine_with_waiting(usize::MAX)?;
    t.make_final_keyframe()?;
    Ok(t.counts)
}

impl Tracking {
    /// Tracking waits for every keyframe, refinement and graph update ([`Pacing::LockStep`]).
    fn lock_step(&self) -> bool {
        self.pacing == Pacing::LockStep
    }

    /// Tracking waits for mapping when its queue is full ([`Pacing::Mapping`]).
    fn waits_for_mapping(&self) -> bool {
        self.pacing == Pacing::Mapping
    }

    /// Takes what mapping sent: a refined version of the current keyframe replaces it, the
    /// pending new keyframe becomes current. `block` waits for one message; otherwise only
    /// what has arrived is taken.
    fn receive(&mut self, block: bool) -> Result<(), SystemError> {
        if !self.lock_step() {
            self.take_pose_updates(false)?;
        }
        self.receive_keyframes(block)
    }

    /// [`Tracking::receive`] without the pose graph's updates.
    fn receive_keyframes(&mut self, block: bool) -> Result<(), SystemError> {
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
            self.store.insert(keyframe.id, Arc::clone(&keyframe));
            if Some(keyframe.id) == self.pending {
                let finished_one = keyframe.id > 0;
                self.current = Some(keyframe);
                self.pending = None;
                // A new keyframe starts with its own brightness reference.
                self.tracker.brightness = Brightness::default();
                // Making it finished the keyframe before: in lock-step, wait for the graph.
                if self.lock_step() && finished_one {
                    self.take_pose_updates(true)?;
                }
            } else if self.current.as_ref().is_some_and(|c| c.id == keyframe.id) {
                self.current = Some(keyframe);
            }
        }
    }

    /// Takes the pose graph's updates: with `block` waits for one (lock-step), otherwise takes
    /// what has arrived.
    fn take_pose_updates(&mut self, block: bool) -> Result<(), SystemError> {
        let Some(updates) = self.channels.poses.clone() else {
            return Ok(());
        };
        if block {
            let update = updates.recv().map_err(|_| SystemError::Thread("graph"))?;
            self.apply(&update);
        }
        while let Ok(update) = updates.try_recv() {
            self.apply(&update);
        }
        Ok(())
    }

    /// Moves the keyframes to the pose graph's poses, those the graph does not hold yet with
    /// their parents, and everything the tracker keeps in world coordinates (the motion
    /// model, the last good and the last trusted frame) with the current keyframe.
    fn apply(&mut self, update: &PoseUpdate) {
        let current = self.current.as_ref().map(|k| k.id);
        let before = current.and_then(|id| self.poses.get(&id).copied());
        self.poses
            .extend(update.poses.iter().map(|(&id, &pose)| (id, pose)));
        let held: BTreeSet<usize> = update.poses.keys().copied().collect();
        for (&id, edge) in &self.parents {
            if held.contains(&id) {
                continue;
            }
            if let Some(&parent) = self.poses.get(&edge.parent) {
                let moved = cnnslam_core::se3::renormalized(parent * edge.parent_from_keyframe);
                self.poses.insert(id, moved);
            }
        }
        let after = current.and_then(|id| self.poses.get(&id).copied());
        if let (Some(before), Some(after)) = (before, after) {
            let correction = cnnslam_core::se3::renormalized(after * before.inverse());
            self.tracker.rebase(&correction);
            if let Some(t) = self.last_trusted.as_mut() {
                t.world_from_frame = correction * t.world_from_frame;
            }
        }
    }

    /// `keyframe`'s current pose.
    fn pose_of(&self, keyframe: &Keyframe) -> Pose {
        self.poses
            .get(&keyframe.id)
            .copied()
            .unwrap_or(keyframe.world_from_keyframe)
    }

    /// Waits until the pending keyframe has arrived.
    fn receive_pending(&mut self) -> Result<(), SystemError> {
        while self.pending.is_some() {
            self.receive(true)?;
        }
        Ok(())
    }

    /// At the end of the input, the last trusted frame becomes a keyframe if it has moved
    /// at least `keyframes.final_ratio` of the way to the next keyframe: what the camera saw
    /// since the last keyframe then joins the map and the pose graph, so a recording that ends
    /// where it began closes its loop. (On `revisit` the loop keyframe is made at the last
    /// frames or not at all: with the network's depth and seed 6001 a change of a fraction of
    /// a millimetre in the poses left the last frame at 0.96 of the threshold, no loop edge,
    /// and 333 mm ATE against 165 mm with it.)
    ///
    /// Only a frame tracked against the current keyframe: outside lock-step the last frames
    /// may have been tracked against the one before while the current one was being made.
    fn make_final_keyframe(&mut self) -> Result<(), SystemError> {
        let ratio = self.config.keyframes.final_ratio;
        let current = self.current.as_ref().map(|k| k.id);
        let Some(last) = self
            .last_trusted
            .take_if(|l| ratio > 0.0 && l.score_ratio >= ratio && Some(l.parent.parent) == current)
        else {
            return Ok(());
        };
        self.counts.final_keyframes += 1;
        self.request_keyframe_from(last)?;
        self.receive_pending()
    }

    /// Whether `frame` may become a keyframe (it has depth, where keyframe depth needs it).
    fn can_be_keyframe(&self, frame: &Frame) -> bool {
        !self.keyframes_need_depth || frame.depth.is_some()
    }

    /// Asks for the trusted frame `last` to become a keyframe, placed where it was tracked.
    fn request_keyframe_from(&mut self, last: TrustedFrame) -> Result<(), SystemError> {
        self.request_keyframe(
            last.frame,
            last.pyramid,
            last.world_from_frame,
            Some(last.parent),
        )
    }

    /// Asks for `frame` to become a keyframe, placed relative to its `parent` (none: the
    /// first keyframe).
    fn request_keyframe(
        &mut self,
        frame: Frame,
        pyramid: Pyramid,
        world_from_frame: Pose,
        parent: Option<ParentEdge>,
    ) -> Result<(), SystemError> {
        if self.waits_for_mapping() {
            // Pacing on mapping: the frames still waiting for the current keyframe refine it
            // before the next one replaces it (spread over the frames, a keyframe soon after
            // the last one left some unrefined).
            self.refine_with_waiting(usize::MAX)?;
        }
        let id = self.next_id;
        let world_from_newest = id.checked_sub(1).and_then(|n| self.poses.get(&n).copied());
        self.poses.insert(id, world_from_frame);
        if let Some(edge) = parent {
            self.parents.insert(id, edge);
        }
        let request = KeyframeRequest {
            id,
            frame,
            pyramid,
            world_from_frame,
            parent,
            world_from_newest,
            velocity: self.tracker.motion.velocity(),
        };
        self.pending = Some(self.next_id);
        self.next_id += 1;
        // The new keyframe is later than any frame trusted so far.
        self.last_trusted = None;
        self.channels
            .requests
            .send(request)
            .map_err(|_| SystemError::Thread("predictor"))?;
        if self.lock_step() {
            self.receive_pending()?;
        }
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
        let mut pyramid = Pyramid::with_detail(
            grey,
            &self.intrinsics,
            self.config.tracker.pyramid_levels,
            self.config.tracker.finest_width,
        );
        // The frame's rows as the motion model expects them to have moved.
        pyramid.shutter = tracking_shutter(
            &self.config.tracker,
            self.readout_secs,
            self.tracker.motion.velocity(),
        );
        let has_depth = self.can_be_keyframe(&frame);
        if !has_depth {
            self.counts.frames_without_depth += 1;
        }
        if self.lock_step() {
            self.receive_pending()?;
        } else {
            self.receive(false)?;
        }
        self.refine_with_waiting(WAITING_PER_FRAME)?;
        let Some(mut keyframe) = self.current.clone() else {
            if !has_depth {
                // Nothing to track against, and this frame cannot start the map.
                self.counts.untracked_before_first_keyframe += 1;
                return Ok(());
            }
            // The first frame is the first keyframe, at the origin of the world frame.
            let (index, timestamp) = (frame.index, frame.timestamp);
            self.request_keyframe(frame, pyramid, Pose::identity(), None)?;
            self.receive_pending()?;
            self.tracker.motion.update(timestamp, Pose::identity());
            let id = self.current.as_ref().map_or(0, |k| k.id);
            return self.emit(FrameResult::keyframe(
                index,
                timestamp,
                id,
                started.elapsed().as_secs_f64(),
            ));
        };
        let track = |t: &Self| {
            let at = t.pose_of(&keyframe);
            t.tracker
                .track_next(&keyframe, at, &pyramid, frame.timestamp, &t.config)
        };
        let mut tracked = track(self);
        if self.watch_exposure(frame.index, &tracked.result) {
            // Its exposure changed: tracked again, now with the brightness change estimated.
            tracked = track(self);
        }
        if tracked.recovered {
            self.counts.recovered += 1;
        }
        if !tracked.trusted(&self.config) && self.pending.is_some() {
            if let Some(again) = self.against_pending(&keyframe, &pyramid, frame.timestamp)? {
                (keyframe, tracked) = again;
            }
        }
        if !tracked.trusted(&self.config) && self.pending.is_none() {
            if let Some(again) = self.fall_back(&keyframe, &pyramid, frame.timestamp)? {
                (keyframe, tracked) = again;
            }
        }
        let lost = self.untrusted_run >= self.config.tracking.relocalise_after;
        if lost && self.relocalised(&tracked) {
            // Found again where the motion model expected it (a blackout, not a jump).
            self.counts.relocalisations += 1;
        } else if lost {
            // A lost track is found again only by an alignment that clears the stricter bar:
            // after a jump, a frame can pass the usual checks at a wrong pose near the old one.
            match self.relocalise(&pyramid, frame.timestamp) {
                Some((found, again)) => {
                    self.counts.relocalisations += 1;
                    // The velocity from before the jump is meaningless now.
                    self.tracker.motion = MotionModel::default();
                    self.current = Some(Arc::clone(&found));
                    (keyframe, tracked) = (found, again);
                }
                None => {
                    // Not trusted, and not fed to the motion model either: a pose near the
                    // old one that passed the usual checks may be wrong (see above).
                    tracked.result.good_ratio = 0.0;
                    tracked.result.ok = false;
                }
            }
        }
        let trusted = tracked.trusted(&self.config);
        if trusted {
            self.untrusted_run = 0;
        } else {
            self.untrusted_run += 1;
            self.counts.lost_frames += 1;
        }
        if trusted {
            self.settle_rows(&mut pyramid, &keyframe, &tracked, frame.timestamp);
        }
        let mut decision = self.keyframe_decision(&keyframe, &tracked);
        if trusted && decision.needed && self.pending.is_none() && self.config.keyframes.reuse {
            // Before a new keyframe, an old one that sees this view better (the camera came
            // back): tracking against it adds no new link to the chain of keyframes.
            if let Some((old, again)) =
                self.reusable_keyframe(&keyframe, &tracked, &pyramid, decision.world_from_frame)
            {
                self.counts.reused_keyframes += 1;
                self.current = Some(Arc::clone(&old));
                decision = self.keyframe_decision(&old, &again);
                (keyframe, tracked) = (old, again);
            }
        }
        self.tracker
            .accept(&tracked, self.pose_of(&keyframe), frame.timestamp);
        let result = &tracked.result;
        let placed = ParentEdge {
            parent: keyframe.id,
            parent_from_keyframe: result.pose.inverse(),
            information: result.information,
        };
        if trusted {
            self.first_inliers
                .entry(keyframe.id)
                .or_insert(result.inlier_ratio);
        }
        let world_from_frame = decision.world_from_frame;
        let mut reported = FrameResult::tracked(
            &frame,
            keyframe.id,
            world_from_frame,
            result,
            decision.score,
            started.elapsed().as_secs_f64(),
        );
        reported.lost = !trusted;
        self.emit(reported)?;
        if !tracked.trusted(&self.config) {
            return Ok(());
        }
        if self.pending.is_none() && decision.needed && has_depth {
            self.request_keyframe(frame, pyramid, world_from_frame, Some(placed))?;
            return Ok(());
        }
        match self.refinement_target(&keyframe, result.pose, world_from_frame) {
            Refines::Current(id, frame_from_keyframe) => {
                // The first frame sent settles the keyframe's velocity (one that mapping had
                // no room for outside lock-step leaves it as the tracker gave it).
                self.settled_velocity = Some(id);
                self.send_for_refinement(
                    (frame.index, frame.timestamp),
                    id,
                    &pyramid,
                    (frame_from_keyframe, self.tracker.motion.velocity()),
                    result.brightness,
                )?;
            }
            Refines::Pending(frame_from_pending)
                if self.waiting.len() < WAITING_AT_MOST || self.waits_for_mapping() =>
            {
                let pending = self.pending.unwrap_or(keyframe.id);
                if self.waiting.len() >= WAITING_AT_MOST {
                    // Pacing on mapping: no further ahead of the keyframe being made.
                    self.receive_pending()?;
                }
                self.waiting.push(WaitingFrame {
                    frame_index: frame.index,
                    timestamp: frame.timestamp,
                    pyramid: pyramid.clone(),
                    frame_from_pending,
                    velocity: self.tracker.motion.velocity(),
                    keyframe: pending,
                });
            }
            Refines::Pending(_) => self.counts.skipped_refinements += 1,
            Refines::Nothing => {}
        }
        if has_depth {
            self.last_trusted = Some(TrustedFrame {
                frame,
                pyramid,
                world_from_frame,
                parent: placed,
                score_ratio: decision.score / self.threshold(&keyframe),
            });
        }
        Ok(())
    }

    /// A frame that `keyframe` lost while a newer keyframe is on its way (outside lock-step,
    /// where tracking does not wait for keyframes): waits for it and tracks the frame again
    /// against it, which is nearer. A few frames' latency, caught up afterwards, costs less
    /// than losing the track on a busy machine (the network's prediction is what takes long).
    /// `None` when the newer keyframe is the same one.
    fn against_pending(
        &mut self,
        keyframe: &Keyframe,
        pyramid: &Pyramid,
        timestamp: f64,
    ) -> Result<Option<(Arc<Keyframe>, Tracked)>, SystemError> {
        self.receive_pending()?;
        self.refine_with_waiting(WAITING_PER_FRAME)?;
        let Some(fresh) = self.current.clone().filter(|k| k.id != keyframe.id) else {
            return Ok(None);
        };
        let again = self.tracker.track_next(
            &fresh,
            self.pose_of(&fresh),
            pyramid,
            timestamp,
            &self.config,
        );
        Ok(Some((fresh, again)))
    }

    /// A frame that `keyframe` lost: the last frame it tracked well becomes the keyframe (LSD-SLAM
    /// and DSO make keyframes while tracking is still good for the same reason), and the frame
    /// is tracked again against it (waiting for it outside lock-step, as
    /// [`Self::against_pending`]): that keyframe and the new result. `None` when there is no
    /// such frame.
    fn fall_back(
        &mut self,
        keyframe: &Keyframe,
        pyramid: &Pyramid,
        timestamp: f64,
    ) -> Result<Option<(Arc<Keyframe>, Tracked)>, SystemError> {
        let Some(last) = self.last_trusted.take() else {
            return Ok(None);
        };
        self.counts.fallback_keyframes += 1;
        self.request_keyframe_from(last)?;
        let again = self.against_pending(keyframe, pyramid, timestamp)?;
        if again.as_ref().is_some_and(|(_, t)| t.trusted(&self.config)) {
            self.counts.recovered_by_fallback += 1;
        }
        Ok(again)
    }

    /// Whether `tracked` is good enough to end a lost track.
    fn relocalised(&self, tracked: &Tracked) -> bool {
        tracked.trusted(&self.config)
            && tracked.result.ok
            && tracked.result.correlation >= self.config.tracking.relocalise_correlation
    }

    /// A lost track found again: the frame tried against the current keyframe, the newest
    /// ones and those most alike by appearance (up to `relocalise_candidates`), each from the
    /// motion model's prediction, from the keyframe's own pose and from that pose turned as
    /// the thumbnails' best shift says, with the wide set of starts, wherever the result lands
    /// (no bound on the jump from before the loss); the first that passes the checks and
    /// correlates at least `relocalise_correlation`.
    fn relocalise(&self, pyramid: &Pyramid, timestamp: f64) -> Option<(Arc<Keyframe>, Tracked)> {
        let t = &self.config.tracking;
        let mut order: Vec<usize> = self.current.iter().map(|k| k.id).collect();
        order.extend(self.store.keys().rev().take(2));
        // keyframe_from_frame as each keyframe's thumbnail matches the frame's best.
        let mut turned = BTreeMap::new();
        if let Some(thumbnail) = Thumbnail::of(pyramid) {
            let alike = most_alike(&thumbnail, self.store.values().map(AsRef::as_ref));
            for (m, id) in alike {
                if m.shift != (0, 0) {
                    turned.insert(id, thumbnail.rotation_for(m.shift));
                }
                order.push(id);
            }
        }
        let mut seen = BTreeSet::new();
        order.retain(|id| seen.insert(*id));
        let predicted = self.tracker.motion.predict(timestamp);
        for id in order.into_iter().take(t.relocalise_candidates) {
            let candidate = self.store.get(&id)?;
            let at = self.pose_of(candidate);
            let at_turned = turned.get(&id).map(|turn| at * turn);
            for start in predicted.into_iter().chain([at]).chain(at_turned) {
                let again = self.tracker.track_from(
                    candidate,
                    at,
                    pyramid,
                    Start::Anywhere(start),
                    &self.config,
                );
                if self.relocalised(&again) {
                    return Some((Arc::clone(candidate), again));
                }
            }
        }
        None
    }

    /// The frame's world pose, its keyframe score and whether it needs a new keyframe: when
    /// the score says the frame is far enough, when the frame matches the keyframe much worse
    /// than the first frame trusted against it did (motion blur, exposure, parallax the score
    /// does not see), or when too few good pixels remain (the keyframe is losing the view):
    /// waiting longer would end in a lost track.
    fn keyframe_decision(&self, keyframe: &Keyframe, tracked: &Tracked) -> KeyframeDecision {
        let r = &tracked.result;
        let k = &self.config.keyframes;
        let score = keyframe_score(
            &r.pose.inverse(),
            keyframe.reference.mean_inverse_depth,
            r.usage,
            k,
        );
        let faded = self
            .first_inliers
            .get(&keyframe.id)
            .is_some_and(|&first| r.inlier_ratio < k.quality_ratio * first);
        KeyframeDecision {
            world_from_frame: cnnslam_core::se3::renormalized(
                self.pose_of(keyframe) * r.pose.inverse(),
            ),
            score,
            needed: score > self.threshold(keyframe) || faded || !r.ok,
        }
    }

    /// The keyframe score above which a new keyframe is made.
    fn threshold(&self, keyframe: &Keyframe) -> f64 {
        let k = &self.config.keyframes;
        if keyframe.exact_depth {
            k.exact_depth_threshold
        } else {
            k.threshold
        }
    }

    /// The old keyframe (not `current`) whose keyframe score for a camera at
    /// `world_from_frame` is lowest, predicted from the share of its points in view, if that is
    /// below `reuse_ratio` of the threshold, the frame tracks well against it (from the wide
    /// set of starts: the camera's estimate may have drifted from the old keyframe's), stays
    /// below the threshold and correlates with it nearly as well as with `current` (as
    /// `tracked`, `reuse_correlation`): the keyframe and the frame tracked against it. (Without
    /// the last check a blurred old keyframe was taken up with a pose 3° off and led tracking
    /// astray.)
    fn reusable_keyframe(
        &self,
        current: &Keyframe,
        tracked_current: &Tracked,
        pyramid: &Pyramid,
        world_from_frame: Pose,
    ) -> Option<(Arc<Keyframe>, Tracked)> {
        let (score, best) = self
            .store
            .values()
            .filter(|old| old.id != current.id)
            .filter_map(|old| {
                let frame_from_keyframe = world_from_frame.inverse() * self.pose_of(old);
                let score =
                    predicted_score(&old.reference, pyramid, &frame_from_keyframe, &self.config)?;
                Some((score, old))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))?;
        if score > self.config.keyframes.reuse_ratio * self.threshold(best) {
            return None;
        }
        let tracked = self.tracker.track_from(
            best,
            self.pose_of(best),
            pyramid,
            Start::Wide(world_from_frame),
            &self.config,
        );
        let decision = self.keyframe_decision(best, &tracked);
        let matches = tracked.result.correlation
            >= self.config.keyframes.reuse_correlation * tracked_current.result.correlation;
        (tracked.trusted(&self.config) && !decision.needed && matches)
            .then(|| (Arc::clone(best), tracked))
    }

    /// Which keyframe a trusted frame tracked against `keyframe` refines, and its pose
    /// relative to it: only the newest keyframe is being refined by mapping (a reused one keeps
    /// its depth). Outside lock-step a frame is tracked against the keyframe before while the
    /// new one is being made; it is to refine the new one all the same, as in lock-step, once
    /// it has been tracked against it ([`Self::refine_with_waiting`]); the world poses place it
    /// relative to it meanwhile.
    fn refinement_target(
        &self,
        keyframe: &Keyframe,
        frame_from_keyframe: Pose,
        world_from_frame: Pose,
    ) -> Refines {
        if !self.config.mapping.refine || keyframe.exact_depth {
            // Not refined, but the first frame after a rolling-shutter keyframe settles its
            // velocity (mapping's `keyframe_velocity`).
            return if self.settles_velocity(keyframe) {
                Refines::Current(keyframe.id, frame_from_keyframe)
            } else {
                Refines::Nothing
            };
        }
        if let Some(pending) = self.pending {
            return self.poses.get(&pending).map_or(Refines::Nothing, |p| {
                Refines::Pending(world_from_frame.inverse() * *p)
            });
        }
        if self.next_id.checked_sub(1) == Some(keyframe.id) {
            Refines::Current(keyframe.id, frame_from_keyframe)
        } else {
            Refines::Nothing
        }
    }

    /// Gives the frame of `pyramid` the velocity of the pose `tracked` found against
    /// `keyframe` (since the last trusted frame, as the motion model will have it once the
    /// pose is accepted), for what tracks it again: an old keyframe that sees it better, or
    /// the keyframe it waits for.
    fn settle_rows(
        &self,
        pyramid: &mut Pyramid,
        keyframe: &Keyframe,
        tracked: &Tracked,
        timestamp: f64,
    ) {
        let since = self
            .tracker
            .motion
            .velocity_since_last(timestamp, &self.pose_of(keyframe));
        if let (Some(shutter), Some(since)) = (pyramid.shutter.as_mut(), since) {
            shutter.velocity = Velocity::Known(since.at(&tracked.result.pose));
        }
    }

    /// Whether a frame tracked against `keyframe` now would be the first after it, with rows
    /// to move: the newest keyframe, made, its velocity not yet settled.
    fn settles_velocity(&self, keyframe: &Keyframe) -> bool {
        self.config.tracker.rolling_shutter
            && self.readout_secs > 0.0
            && self.pending.is_none()
            && self.next_id.checked_sub(1) == Some(keyframe.id)
            && self.settled_velocity != Some(keyframe.id)
    }

    /// Once the keyframe they waited for is current, the frames trusted while it was being
    /// made are tracked against it, `at_most` of them per call, oldest first (from where the
    /// world poses place them: a few iterations),
    /// and those that track well refine it, as in lock-step. Stereo with a pose from the
    /// keyframe before, over a wider baseline, would write its errors into the new depth with a
    /// stereo match's confidence (on living2 under load the inlier ratio fell from 0.87 to 0.83
    /// when it did). The frames keep their first pose in the trajectory: against the keyframe
    /// before, already refined, rather than the new one before any refinement (on the real
    /// clip frames given the second pose jittered 2.1× as much as the others, those keeping
    /// the first 1.3×).
    fn refine_with_waiting(&mut self, at_most: usize) -> Result<(), SystemError> {
        let Some(keyframe) = self.current.clone() else {
            return Ok(());
        };
        let mut tracked = 0;
        while tracked < at_most {
            let Some(w) = self.waiting.first() else {
                break;
            };
            if Some(w.keyframe) == self.pending {
                // Its keyframe is still being made.
                break;
            }
            let w = self.waiting.remove(0);
            if w.keyframe != keyframe.id {
                // Its keyframe was replaced before the frame's turn came (an old one taken up
                // again, or relocalisation).
                self.counts.skipped_refinements += 1;
                continue;
            }
            tracked += 1;
            let result = cnnslam_tracking::track(
                &keyframe.reference,
                &w.pyramid,
                &w.frame_from_pending,
                Brightness::default(),
                &self.config.tracker,
            );
            let moved =
                (result.pose.translation.vector - w.frame_from_pending.translation.vector).norm();
            if result.good_ratio > self.config.tracker.min_good_ratio
                && moved <= self.config.tracking.max_jump
            {
                let at = (w.frame_index, w.timestamp);
                let pose = (result.pose, w.velocity);
                self.send_for_refinement(at, keyframe.id, &w.pyramid, pose, result.brightness)?;
            } else {
                self.counts.skipped_refinements += 1;
            }
        }
        Ok(())
    }

    /// Switches affine brightness on from frame `index` on (true: it did) when its `result`
    /// shows an exposure change beyond `tracking.auto_exposure`: the frame correlates with
    /// the keyframe (`tracker.min_correlation`: the right view, whatever the brightness), but
    /// its mean intensity at the tracked points over the keyframe's lies outside
    /// `[1 / (1 + s), 1 + s]`. The change is measured without a brightness model (the mean
    /// ratio, which a misregistered warp does not bias), also on a frame the change made
    /// fail. A real camera's auto exposure swings by tens of per cent within a keyframe
    /// (fr1/rpy), while the renders' stay within a few per cent, so those runs keep the plain
    /// model (docs/real-data.md).
    fn watch_exposure(&mut self, index: usize, result: &TrackResult) -> bool {
        let share = self.config.tracking.auto_exposure;
        if self.config.tracker.affine_brightness
            || share <= 0.0
            || result.correlation < self.config.tracker.min_correlation
        {
            return false;
        }
        let ratio = result.intensity_ratio;
        let changed = ratio > 1.0 + share || ratio * (1.0 + share) < 1.0;
        if changed {
            self.config.tracker.affine_brightness = true;
            self.counts.auto_exposure_from = Some(index);
        }
        changed
    }

    /// Hands a tracked frame to mapping for stereo refinement of its keyframe. In lock-step the
    /// tracker waits for the refined keyframe; pacing on mapping ([`Pacing::Mapping`]) it waits
    /// only while mapping's queue is full ([`Tracking::wait_for_room`]); otherwise a full queue
    /// misses the frame (counted) rather than slowing tracking down.
    fn send_for_refinement(
        &mut self,
        (frame_index, timestamp): (usize, f64),
        keyframe: usize,
        pyramid: &Pyramid,
        (frame_from_keyframe, velocity): (Pose, Option<Vector6<f64>>),
        brightness: Brightness,
    ) -> Result<(), SystemError> {
        let Some(level0) = pyramid.levels.first() else {
            return Ok(());
        };
        let tracked = TrackedFrame {
            frame_index,
            timestamp,
            keyframe,
            image: level0.image.clone(),
            frame_from_keyframe,
            velocity,
            brightness: self.config.tracker.affine_brightness.then_some(brightness),
        };
        if self.lock_step() {
            self.channels
                .tracked
                .send(tracked)
                .map_err(|_| SystemError::Thread("mapping"))?;
            self.receive(true)?;
        } else if self.waits_for_mapping() {
            self.wait_for_room(tracked)?;
        } else if let Err(crossbeam_channel::TrySendError::Full(_)) =
            self.channels.tracked.try_send(tracked)
        {
            self.counts.skipped_refinements += 1;
        }
        Ok(())
    }

    /// Sends `tracked` to mapping, waiting while its queue is full and taking the keyframes
    /// mapping sends meanwhile (mapping may itself be waiting for room in their channel). The
    /// graph's updates wait: they would move the world poses of the frame being processed.
    fn wait_for_room(&mut self, tracked: TrackedFrame) -> Result<(), SystemError> {
        use crossbeam_channel::SendTimeoutError;
        let mut tracked = tracked;
        loop {
            match self.channels.tracked.send_timeout(tracked, ROOM_POLL) {
                Ok(()) => return Ok(()),
                Err(SendTimeoutError::Timeout(t)) => {
                    tracked = t;
                    self.receive_keyframes(false)?;
                }
                Err(SendTimeoutError::Disconnected(_)) => {
                    return Err(SystemError::Thread("mapping"))
                }
            }
        }
    }
}
