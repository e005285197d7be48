//! The sink thread: takes frames and events from the run without ever making it wait, and
//! hands them to every backend in order.
//!
//! Drop policy: frame images and live keyframe-depth updates go through a short bounded queue
//! and are dropped (counted) when the sink is behind; poses, keyframes, final keyframe depth
//! and every other event go through a longer bounded queue and are never dropped: when that
//! one is full the run waits for the sink (counted too), so that a viewer or disk that cannot
//! keep up slows the run instead of filling the memory with keyframe maps. In lock-step
//! (deterministic) runs nothing is dropped: the run waits for the sink instead, so that the
//! recording's content repeats.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use cnnslam_system::Event;
use crossbeam_channel::{bounded, never, select, Receiver, Sender, TrySendError};
use image::RgbImage;

use crate::backend::{Backend, RunStart};
use crate::error::VizError;
use crate::points::MapPoints;

/// Frames and live updates the sink may fall behind by before it drops them.
const LOSSY_CAPACITY: usize = 4;

/// Events the sink may fall behind by before the run waits for it: about two seconds of a
/// 30 Hz camera, with a few keyframe maps among them (a 640×480 keyframe's maps are ~10 MB).
const LOSSLESS_CAPACITY: usize = 64;

enum Message {
    Image {
        index: usize,
        timestamp: f64,
        rgb: Arc<RgbImage>,
    },
    // Boxed: a frame result is several times the size of an image handle.
    Event(Box<Event>),
    Map(Arc<MapPoints>),
}

/// How many messages the sink dropped or handled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SinkReport {
    pub images: usize,
    pub dropped_images: usize,
    pub dropped_updates: usize,
    pub events: usize,
    /// Events the run had to wait to hand over (the never-dropped queue was full).
    pub waits: usize,
}

/// The caller's end of the sink: cheap to clone (the reader thread hands it frame images, the
/// main thread events).
#[derive(Clone)]
pub struct Visualiser {
    lossless: Sender<Message>,
    lossy: Sender<Message>,
    /// Wait for the sink instead of dropping (deterministic runs).
    wait: bool,
    dropped_images: Arc<AtomicUsize>,
    dropped_updates: Arc<AtomicUsize>,
    waits: Arc<AtomicUsize>,
}

/// Owns the sink thread; [`SinkThread::finish`] waits for it to write everything.
pub struct SinkThread {
    handle: JoinHandle<Result<SinkReport, VizError>>,
    dropped_images: Arc<AtomicUsize>,
    dropped_updates: Arc<AtomicUsize>,
    waits: Arc<AtomicUsize>,
}

impl Visualiser {
    /// Starts every backend (errors surface here, before the run) and the sink thread.
    /// `wait`: never drop, make the run wait instead.
    pub fn start(
        mut backends: Vec<Box<dyn Backend>>,
        run: &RunStart,
        wait: bool,
    ) -> Result<(Self, SinkThread), VizError> {
        for b in &mut backends {
            b.start(run)?;
        }
        let (lossless, lossless_rx) = bounded(LOSSLESS_CAPACITY);
        let (lossy, lossy_rx) = bounded(LOSSY_CAPACITY);
        let handle = std::thread::Builder::new()
            .name("visualisation".into())
            .spawn(move || drain(backends, &lossless_rx, &lossy_rx))
            .map_err(|_| VizError::Thread)?;
        let dropped_images = Arc::new(AtomicUsize::new(0));
        let dropped_updates = Arc::new(AtomicUsize::new(0));
        let waits = Arc::new(AtomicUsize::new(0));
        Ok((
            Self {
                lossless,
                lossy,
                wait,
                dropped_images: Arc::clone(&dropped_images),
                dropped_updates: Arc::clone(&dropped_updates),
                waits: Arc::clone(&waits),
            },
            SinkThread {
                handle,
                dropped_images,
                dropped_updates,
                waits,
            },
        ))
    }

    /// A frame's colour image (dropped when the sink is behind).
    pub fn image(&self, index: usize, timestamp: f64, rgb: Arc<RgbImage>) {
        let message = Message::Image {
            index,
            timestamp,
            rgb,
        };
        self.send_lossy(message, &self.dropped_images);
    }

    /// An event of the run; only live keyframe updates may be dropped.
    pub fn event(&self, event: &Event) {
        if matches!(event, Event::KeyframeUpdate(_)) {
            self.send_lossy(
                Message::Event(Box::new(event.clone())),
                &self.dropped_updates,
            );
        } else {
            self.send_lossless(Message::Event(Box::new(event.clone())));
        }
    }

    /// The run's fused map in the world frame (never dropped).
    pub fn map(&self, map: MapPoints) {
        self.send_lossless(Message::Map(Arc::new(map)));
    }

    /// Never drops: waits (counted) while the queue is full. A stopped sink has its error in
    /// finish().
    fn send_lossless(&self, message: Message) {
        if let Err(TrySendError::Full(message)) = self.lossless.try_send(message) {
            self.waits.fetch_add(1, Ordering::Relaxed);
            let _ = self.lossless.send(message);
        }
    }

    fn send_lossy(&self, message: Message, dropped: &AtomicUsize) {
        if self.wait {
            let _ = self.lossy.send(message);
        } else if let Err(TrySendError::Full(_)) = self.lossy.try_send(message) {
            dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl SinkThread {
    /// Waits until the sink has handed everything to the backends and they have closed.
    /// Every [`Visualiser`] handle must have been dropped before (or this waits for them).
    pub fn finish(self) -> Result<SinkReport, VizError> {
        let mut report = self.handle.join().map_err(|_| VizError::Thread)??;
        report.dropped_images = self.dropped_images.load(Ordering::Relaxed);
        report.dropped_updates = self.dropped_updates.load(Ordering::Relaxed);
        report.waits = self.waits.load(Ordering::Relaxed);
        Ok(report)
    }
}

/// The sink thread's loop: until both queues are closed, each message to every backend; the
/// first backend error ends that backend's part (the queues are still drained, so that the
/// run never waits on a failed sink) and is returned at the end.
fn drain(
    mut backends: Vec<Box<dyn Backend>>,
    lossless: &Receiver<Message>,
    lossy: &Receiver<Message>,
) -> Result<SinkReport, VizError> {
    let mut report = SinkReport::default();
    let mut failed: Option<VizError> = None;
    let closed = never();
    let (mut lossless_open, mut lossy_open) = (true, true);
    while lossless_open || lossy_open {
        let a = if lossless_open { lossless } else { &closed };
        let b = if lossy_open { lossy } else { &closed };
        let message = select! {
            recv(a) -> m => m.map_err(|_| lossless_open = false),
            recv(b) -> m => m.map_err(|_| lossy_open = false),
        };
        let Ok(message) = message else { continue };
        if failed.is_some() {
            continue;
        }
        let result = match &message {
            Message::Image {
                index,
                timestamp,
                rgb,
            } => {
                report.images += 1;
                backends
                    .iter_mut()
                    .try_for_each(|b| b.image(*index, *timestamp, rgb))
            }
            Message::Event(e) => {
                report.events += 1;
                backends.iter_mut().try_for_each(|b| b.event(e))
            }
            Message::Map(m) => backends.iter_mut().try_for_each(|b| b.map(m)),
        };
        failed = result.err();
    }
    for b in &mut backends {
        let finished = b.finish();
        if failed.is_none() {
            failed = finished.err();
        }
    }
    failed.map_or(Ok(report), Err)
}

#[cfg(test)]
mod tests {
    use std::sync::Mutex;
    use std::time::Duration;

    use cnnslam_core::Intrinsics;
    use cnnslam_system::FrameResult;

    use super::*;

    /// Records what it was given; slow on images, like a viewer that cannot keep up.
    struct Slow {
        seen: Arc<Mutex<Vec<String>>>,
        image_delay: Duration,
        event_delay: Duration,
    }

    impl Backend for Slow {
        fn start(&mut self, _: &RunStart) -> Result<(), VizError> {
            Ok(())
        }
        fn image(&mut self, index: usize, _: f64, _: &Arc<RgbImage>) -> Result<(), VizError> {
            std::thread::sleep(self.image_delay);
            self.seen
                .lock()
                .expect("lock")
                .push(format!("image {index}"));
            Ok(())
        }
        fn event(&mut self, event: &Event) -> Result<(), VizError> {
            std::thread::sleep(self.event_delay);
            if let Event::Frame(f) = event {
                self.seen
                    .lock()
                    .expect("lock")
                    .push(format!("pose {}", f.index));
            }
            Ok(())
        }
        fn map(&mut self, _: &MapPoints) -> Result<(), VizError> {
            self.seen.lock().expect("lock").push("map".into());
            Ok(())
        }
        fn finish(&mut self) -> Result<(), VizError> {
            self.seen.lock().expect("lock").push("finished".into());
            Ok(())
        }
    }

    fn frame(index: usize) -> Event {
        Event::Frame(FrameResult::keyframe(index, 0.0, 0, 0.0))
    }

    fn run(wait: bool) -> (SinkReport, Vec<String>) {
        run_slow(wait, Duration::from_millis(5), Duration::ZERO, 40)
    }

    fn run_slow(
        wait: bool,
        image_delay: Duration,
        event_delay: Duration,
        frames: usize,
    ) -> (SinkReport, Vec<String>) {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let backend = Slow {
            seen: Arc::clone(&seen),
            image_delay,
            event_delay,
        };
        let start = RunStart {
            name: "test".into(),
            intrinsics: Intrinsics {
                fx: 1.0,
                fy: 1.0,
                cx: 0.5,
                cy: 0.5,
                width: 1,
                height: 1,
            },
            ground_truth: Vec::new(),
        };
        let (viz, sink) = Visualiser::start(vec![Box::new(backend)], &start, wait).expect("start");
        let rgb = Arc::new(RgbImage::new(1, 1));
        for i in 0..frames {
            viz.image(i, 0.0, Arc::clone(&rgb));
            viz.event(&frame(i));
        }
        viz.map(MapPoints::default());
        drop(viz);
        let report = sink.finish().expect("finish");
        let seen = seen.lock().expect("lock").clone();
        (report, seen)
    }

    #[test]
    fn a_slow_sink_drops_images_but_never_poses() {
        let (report, seen) = run(false);
        let poses: Vec<&String> = seen.iter().filter(|s| s.starts_with("pose")).collect();
        assert_eq!(poses.len(), 40, "every pose reaches the backend");
        assert_eq!(report.events, 40);
        assert!(report.dropped_images > 0, "{report:?}");
        assert_eq!(report.images + report.dropped_images, 40);
        assert_eq!(seen.last().map(String::as_str), Some("finished"));
    }

    #[test]
    fn a_sink_slow_on_events_makes_the_run_wait_instead_of_queueing_without_bound() {
        let frames = 3 * LOSSLESS_CAPACITY;
        let (report, seen) = run_slow(false, Duration::ZERO, Duration::from_millis(1), frames);
        assert_eq!(report.events, frames, "{report:?}");
        assert_eq!(
            seen.iter().filter(|s| s.starts_with("pose")).count(),
            frames
        );
        assert!(
            report.waits > 0,
            "the full queue made the run wait: {report:?}"
        );
    }

    #[test]
    fn a_lock_step_run_waits_for_the_sink_and_drops_nothing() {
        let (report, seen) = run(true);
        assert_eq!(report.dropped_images, 0);
        assert_eq!(report.images, 40);
        assert_eq!(seen.iter().filter(|s| s.starts_with("image")).count(), 40);
        // The map, sent after the last event, reaches the backend after every pose.
        let map = seen.iter().position(|s| s == "map").expect("the map");
        assert!(
            seen[map..].iter().all(|s| !s.starts_with("pose")),
            "{seen:?}"
        );
        assert_eq!(seen.last().map(String::as_str), Some("finished"));
    }
}
