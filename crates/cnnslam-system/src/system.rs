//! The facade: starts the reader, tracking and mapping threads, collects what they report.

use std::sync::Arc;
use std::thread;
use std::time::Instant;

use cnnslam_core::Frame;
use cnnslam_dataset::Sequence;
use crossbeam_channel::{bounded, TrySendError};
use serde::Serialize;

use cnnslam_predict::DepthPredictor;

use crate::config::SlamConfig;
use crate::error::SystemError;
use crate::events::{Event, FrameResult, KeyframeDepthRecord, KeyframeRecord};
use crate::graph::{GraphChannels, GraphSummary};
use crate::mapping::{MappingChannels, MappingTimes};
use crate::tracking::{self, Pacing, TrackingChannels, TrackingCounts};

/// How [`run`] schedules its threads and what it reports beyond the results.
#[derive(Clone, Copy, Debug)]
pub struct RunOptions {
    pub mode: Mode,
    /// Report the current keyframe's depth ([`Event::KeyframeUpdate`]) when it is made and
    /// after every this many refinements; 0: never (each report copies the maps).
    pub keyframe_updates: usize,
}

impl RunOptions {
    #[must_use]
    pub fn new(mode: Mode) -> Self {
        Self {
            mode,
            keyframe_updates: 0,
        }
    }
}

/// How the threads are scheduled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Frames as fast as they can be read; a busy mapping thread misses frames for refinement.
    FreeRunning,
    /// Frames released at their timestamps, as a live camera delivers them; a machine that
    /// cannot keep up drops the camera's oldest unread frames ([`RunOutput::dropped_frames`])
    /// while tracking waits for mapping.
    Realtime,
    /// Tracking and mapping in lock-step: identical input gives identical output.
    Deterministic,
}

/// Wall-clock figures of a run (not reproducible between runs).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    pub total_secs: f64,
    pub frames_per_sec: f64,
    /// Per frame on the tracking thread: pyramid, alignment, keyframe decision.
    pub track_ms_mean: f64,
    pub track_ms_median: f64,
    pub track_ms_p99: f64,
    pub track_ms_max: f64,
    /// Per keyframe on the mapping thread (fusion, regularisation, tracking points).
    pub keyframe_ms_mean: f64,
    /// Per prediction on the predictor worker.
    pub predict_ms_mean: f64,
    /// Per refining frame on the mapping thread (stereo, regularisation, tracking points).
    pub refine_ms_mean: f64,
    pub refinements: usize,
    /// The pose graph thread per finished keyframe (constraints and optimisation).
    pub graph_ms_mean: f64,
    pub graph_optimisations: usize,
    /// Trusted frames that refined nothing (always 0 when deterministic; `TrackingCounts`).
    pub skipped_refinements: usize,
}

/// Everything a run produced.
#[derive(Debug)]
pub struct RunOutput {
    pub frames: Vec<FrameResult>,
    pub keyframes: Vec<KeyframeRecord>,
    pub keyframe_depths: Vec<KeyframeDepthRecord>,
    pub tracking: TrackingCounts,
    /// The pose graph at the end (none with it off).
    pub graph: Option<GraphSummary>,
    pub timings: Timings,
    /// The frames (indices) dropped unread in `--mode realtime` because tracking was a whole
    /// queue (`read_ahead`) behind the camera ([`release`]).
    pub dropped_frames: Vec<usize>,
    /// Why the run ended before the sequence did (a frame that could not be read, a keyframe
    /// the depth source could not predict, a thread that failed); everything above is what
    /// was done until then.
    pub stopped_by: Option<SystemError>,
}

/// Tracked frames waiting for the mapping thread, which takes all of them at once (a full
/// queue drops the newest: mapping is further behind than the regularisation it shares between
/// them can make up). Each holds a grey image at input resolution (1.2 MB at 640×480).
const REFINEMENT_QUEUE: usize = 8;

/// Finished keyframes waiting for the graph thread, which yields to every other thread
/// ([`at_lowest_priority`]): mapping waits for it only this far behind. With room for two, a
/// graph starved by another process's load held up mapping, then the predictor and
/// tracking's keyframe requests (fr1/rpy realtime under two busy loops: 65.6 s for the 10 s
/// clip, 6.5 s per frame at the 99th percentile). The queued keyframes are those the graph's
/// database is about to hold; lock-step waits for the graph after each keyframe, so there the
/// queue holds one.
const GRAPH_BACKLOG: usize = 32;

fn spawn<T: Send + 'static>(
    name: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<thread::JoinHandle<T>, SystemError> {
    thread::Builder::new()
        .name(name.to_owned())
        .spawn(f)
        .map_err(|_| SystemError::Thread("spawn"))
}

/// Outside lock-step the pose graph's thread lowers its own priority to the least, so that on a
/// machine with fewer cores than busy threads its alignments do not preempt a frame's tracking
/// (`--mode realtime` on `loop`, 2 cores: tracking's 99th percentile per frame with the graph
/// within 6 % of `--no-graph`, 17 % above it without; docs/reliability.md). Only the graph's: its
/// answers are welcome whenever they come, while prediction and mapping must keep up with the
/// camera, and at the lowest priority another process's load starved them (office0 under two
/// busy loops: predictions 44 → 995 ms, 42 of 300 frames refined, ATE 5 × lock-step's).
/// Lock-step waits for it anyway. A platform where it cannot be lowered costs only latency, so
/// a failure is ignored.
fn at_lowest_priority(mode: Mode) {
    if mode != Mode::Deterministic {
        let _ = thread_priority::set_current_thread_priority(thread_priority::ThreadPriority::Min);
    }
}

/// [`spawn`] for a thread at the lowest priority outside lock-step ([`at_lowest_priority`]).
fn spawn_at_lowest_priority<T: Send + 'static>(
    name: &str,
    mode: Mode,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<thread::JoinHandle<T>, SystemError> {
    spawn(name, move || {
        at_lowest_priority(mode);
        f()
    })
}

/// Runs the system over `sequence`, keyframe depth from `predictor`, scheduled by
/// `options.mode` ([`Mode::Deterministic`]: the tracker waits for each keyframe it asks for and
/// for each refinement). `on_event` sees every frame and keyframe as it is reported (progress display,
/// writing keyframe depth maps). A run that fails part-way returns what it did until then,
/// with the cause in [`RunOutput::stopped_by`].
///
/// # Errors
/// When a thread cannot be started.
#[allow(clippy::too_many_lines)]
pub fn run(
    mut sequence: Box<dyn Sequence>,
    predictor: Box<dyn DepthPredictor>,
    config: &SlamConfig,
    options: RunOptions,
    mut on_event: impl FnMut(&Event),
) -> Result<RunOutput, SystemError> {
    let mode = options.mode;
    let started = Instant::now();
    let calibration = sequence.info().calibration;
    let intrinsics = calibration.intrinsics;
    let (frame_tx, frame_rx) = bounded::<Result<Frame, SystemError>>(config.read_ahead);
    let (request_tx, request_rx) = bounded(1);
    let (prediction_tx, prediction_rx) = bounded(1);
    let (tracked_tx, tracked_rx) = bounded(REFINEMENT_QUEUE);
    let (keyframe_tx, keyframe_rx) = bounded(4);
    let graph_on = config.graph.enabled;
    let (finished_tx, finished_rx) = bounded(GRAPH_BACKLOG);
    let (poses_tx, poses_rx) = bounded(4);
    let (event_tx, event_rx) = bounded::<Event>(256);

    // In realtime the reader holds the queue's other end too, to drop the oldest frame when
    // it is full; that keeps the channel open after tracking ends, which the tracker's token
    // tells instead.
    let unread = (mode == Mode::Realtime).then(|| frame_rx.clone());
    let tracking_token = Arc::new(());
    let tracking_alive = Arc::clone(&tracking_token);
    let reader = spawn("reader", move || {
        let mut clock: Option<(Instant, f64)> = None;
        let mut dropped = Vec::new();
        while let Some(frame) = sequence.next_frame() {
            if let (Mode::Realtime, Ok(f)) = (mode, &frame) {
                // Release each frame at its timestamp after the first one's.
                let (start, t0) = *clock.get_or_insert((Instant::now(), f.timestamp));
                let due = std::time::Duration::from_secs_f64((f.timestamp - t0).max(0.0));
                if let Some(wait) = due.checked_sub(start.elapsed()) {
                    thread::sleep(wait);
                }
            }
            let failed = frame.is_err();
            let message = frame.map_err(SystemError::from);
            let sent = match &unread {
                Some(queue) => release(&frame_tx, queue, message, &tracking_alive, &mut dropped),
                None => frame_tx.send(message).is_ok(),
            };
            if !sent || failed {
                break;
            }
        }
        dropped
    })?;
    let tracking_config = config.clone();
    // The stereo-only baseline fixes its scale from the first keyframe's ground truth.
    let keyframes_need_depth = predictor.needs_depth() || !config.mapping.cnn;
    let tracking_events = event_tx.clone();
    let tracker = spawn("tracking", move || {
        // Dropped when tracking ends, however it ends (release).
        let _alive = tracking_token;
        let channels = TrackingChannels {
            frames: frame_rx,
            requests: request_tx,
            tracked: tracked_tx,
            keyframes: keyframe_rx,
            poses: graph_on.then_some(poses_rx),
            events: tracking_events,
        };
        tracking::run(
            &tracking_config,
            &calibration,
            match mode {
                Mode::Deterministic => Pacing::LockStep,
                Mode::Realtime => Pacing::Mapping,
                Mode::FreeRunning => Pacing::Nothing,
            },
            keyframes_need_depth,
            channels,
        )
    })?;
    let predicting = spawn("predictor", move || {
        let started = Instant::now();
        crate::predictor::run(predictor.as_ref(), &intrinsics, &request_rx, &prediction_tx);
        started.elapsed().as_secs_f64()
    })?;
    let graph_config = config.clone();
    let graph_events = event_tx.clone();
    let grapher = graph_on
        .then(|| {
            spawn_at_lowest_priority("graph", mode, move || {
                let channels = GraphChannels {
                    finished: finished_rx,
                    updates: poses_tx,
                    events: graph_events,
                };
                crate::graph::run(&graph_config, channels)
            })
        })
        .transpose()?;
    let mapping_config = config.clone();
    let mapper = spawn("mapping", move || {
        let channels = MappingChannels {
            predictions: prediction_rx,
            frames: tracked_rx,
            keyframes: keyframe_tx,
            events: event_tx,
            finished: graph_on.then_some(finished_tx),
        };
        crate::mapping::run(
            &mapping_config,
            &calibration,
            &channels,
            options.keyframe_updates,
        )
    })?;

    let (mut frames, mut keyframes, mut keyframe_depths) = (Vec::new(), Vec::new(), Vec::new());
    for event in &event_rx {
        on_event(&event);
        match event {
            Event::Frame(f) => frames.push(f),
            Event::Keyframe(k) => keyframes.push(k),
            Event::KeyframeDepth(d) => keyframe_depths.push(d.record()),
            Event::KeyframeUpdate(_)
            | Event::Refinement(_)
            | Event::KeyframeTiming(_)
            | Event::Graph(_) => {}
        }
    }
    // A thread that stopped with an error (or panicked) ends the run early; what was reported
    // up to then is kept. The mapping error is the cause when both fail (the tracker only saw
    // its message), and a panic outranks the errors it caused downstream.
    let tracked = tracker
        .join()
        .unwrap_or(Err(SystemError::Thread("tracking")));
    let mapped = mapper.join().unwrap_or(Err(SystemError::Thread("mapping")));
    let graph = grapher.map(|g| g.join().unwrap_or(Err(SystemError::Thread("graph"))));
    let mut errors = Vec::new();
    if predicting.join().is_err() {
        errors.push(SystemError::Thread("predictor"));
    }
    let dropped_frames = reader.join().unwrap_or_else(|_| {
        errors.push(SystemError::Thread("reader"));
        Vec::new()
    });
    let times = mapped.unwrap_or_else(|e| {
        errors.push(e);
        MappingTimes::default()
    });
    let tracking = tracked.unwrap_or_else(|e| {
        errors.push(e);
        TrackingCounts::default()
    });
    let graph = graph.and_then(|g| g.map_err(|e| errors.push(e)).ok());
    let stopped_by = errors.into_iter().next();
    if let Some(g) = &graph {
        place_finally(&mut frames, &mut keyframes, &g.poses);
    }

    let total_secs = started.elapsed().as_secs_f64();
    #[expect(clippy::cast_precision_loss)]
    let n = frames.len().max(1) as f64;
    #[expect(clippy::cast_precision_loss)]
    let mean_ms = |v: &[f64]| 1e3 * v.iter().sum::<f64>() / v.len().max(1) as f64;
    #[expect(clippy::cast_precision_loss)]
    let timings = Timings {
        total_secs,
        frames_per_sec: frames.len() as f64 / total_secs.max(1e-9),
        track_ms_mean: 1e3 * frames.iter().map(|f| f.track_secs).sum::<f64>() / n,
        track_ms_median: 1e3 * quantile(&frames, 0.5),
        track_ms_p99: 1e3 * quantile(&frames, 0.99),
        track_ms_max: 1e3 * frames.iter().map(|f| f.track_secs).fold(0.0, f64::max),
        graph_ms_mean: graph
            .as_ref()
            .map_or(0.0, |g| 1e3 * g.busy_secs / g.keyframes.max(1) as f64),
        graph_optimisations: graph.as_ref().map_or(0, |g| g.optimisations),
        keyframe_ms_mean: mean_ms(&times.keyframe),
        predict_ms_mean: mean_ms(&times.prediction),
        refine_ms_mean: mean_ms(&times.refinement),
        refinements: times.refinement.len(),
        skipped_refinements: tracking.skipped_refinements,
    };
    Ok(RunOutput {
        frames,
        keyframes,
        keyframe_depths,
        tracking,
        graph,
        timings,
        dropped_frames,
        stopped_by,
    })
}

/// Hands `message` to tracking as a camera's buffer takes a frame (`--mode realtime`): when
/// tracking is a whole queue behind, the oldest frame in the queue is dropped (its index into
/// `dropped`), so the frames it would reach latest go first and its latency stays within the
/// queue's length. False once tracking has ended (`tracking`: its token, which only the reader
/// holds then). A read error is the reader's last message, so what is dropped is a frame.
fn release(
    queue: &crossbeam_channel::Sender<Result<Frame, SystemError>>,
    unread: &crossbeam_channel::Receiver<Result<Frame, SystemError>>,
    message: Result<Frame, SystemError>,
    tracking: &Arc<()>,
    dropped: &mut Vec<usize>,
) -> bool {
    let mut message = message;
    loop {
        match queue.try_send(message) {
            Ok(()) => return true,
            Err(TrySendError::Disconnected(_)) => return false,
            Err(TrySendError::Full(m)) => {
                if Arc::strong_count(tracking) == 1 {
                    return false;
                }
                message = m;
                if let Ok(Ok(frame)) = unread.try_recv() {
                    dropped.push(frame.index);
                }
            }
        }
    }
}

/// Every keyframe at its final pose, and every frame at its keyframe's final pose composed with
/// its pose relative to that keyframe (the pose graph moved the keyframes after the frames
/// were tracked).
fn place_finally(
    frames: &mut [FrameResult],
    keyframes: &mut [KeyframeRecord],
    poses: &std::collections::BTreeMap<usize, cnnslam_core::Sim3>,
) {
    for k in keyframes.iter_mut() {
        if let Some(pose) = poses.get(&k.id) {
            k.world_from_keyframe = pose.rigid;
        }
    }
    for f in frames.iter_mut() {
        if let Some(pose) = poses.get(&f.keyframe) {
            // In Sim(3) the frame's offset is in its keyframe's depth units.
            f.world_from_camera = pose.place(&f.keyframe_from_frame);
        }
    }
}

/// The `q`-quantile of the frames' tracking times (nearest rank), seconds.
fn quantile(frames: &[FrameResult], q: f64) -> f64 {
    let mut secs: Vec<f64> = frames.iter().map(|f| f.track_secs).collect();
    secs.sort_by(f64::total_cmp);
    #[expect(
        clippy::cast_precision_loss,
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss
    )]
    let rank = ((q * secs.len() as f64).ceil() as usize).clamp(1, secs.len().max(1));
    secs.get(rank - 1).copied().unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The calling thread's nice value (`/proc/thread-self/stat`, field 19).
    #[cfg(target_os = "linux")]
    fn nice() -> i32 {
        let stat = std::fs::read_to_string("/proc/thread-self/stat").expect("stat");
        let after_name = &stat[stat.rfind(')').expect("name") + 2..];
        after_name
            .split_whitespace()
            .nth(16)
            .and_then(|n| n.parse().ok())
            .expect("nice")
    }

    /// Outside lock-step the graph's thread ends at the lowest priority (nice 19); in
    /// lock-step it keeps its creator's.
    #[cfg(target_os = "linux")]
    #[test]
    fn the_graph_yields_to_tracking_outside_lock_step() {
        let creator = nice();
        let after = |mode: Mode| {
            spawn_at_lowest_priority("graph", mode, nice)
                .expect("spawn")
                .join()
                .expect("thread")
        };
        assert_eq!(after(Mode::Deterministic), creator);
        assert_eq!(after(Mode::Realtime), 19);
        assert_eq!(after(Mode::FreeRunning), 19);
    }
}
