//! The system on in-memory rendered frames (`cnnslam-synth` preset `office1`, seed 1001): the
//! keyframe graph, shutdown while a keyframe is still being made, and lock-step determinism.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use cnnslam_core::{Calibration, Frame};
use cnnslam_dataset::{Format, Sequence, SequenceInfo};
use cnnslam_predict::{DegradedGroundTruth, GroundTruth};
use cnnslam_synth::{preset, Synthesizer};
use cnnslam_system::{run, Event, Mode, RunOptions, SlamConfig};

/// Rendered frames as a sequence.
struct Rendered {
    info: SequenceInfo,
    frames: std::vec::IntoIter<Frame>,
}

fn rendered(frames: usize) -> Rendered {
    let mut config = preset("office1").expect("preset");
    config.frames = frames;
    rendered_from(config, frames)
}

/// The first `frames` frames of `config`'s path, at 320×240.
fn rendered_from(mut config: cnnslam_synth::SynthConfig, frames: usize) -> Rendered {
    config.width = Some(320);
    config.height = Some(240);
    let s = Synthesizer::new(config, None).expect("synth");
    let list: Vec<Frame> = (0..frames)
        .map(|i| {
            let f = s.render_frame(i);
            Frame {
                index: i,
                timestamp: s.timestamp(i),
                name: i.to_string(),
                rgb: f.rgb,
                depth: Some(f.depth),
                labels: None,
                world_from_camera: Some(s.poses()[i]),
            }
        })
        .collect();
    let info = SequenceInfo {
        format: Format::Folder,
        root: "rendered".into(),
        frame_count: frames,
        duration_secs: s.timestamp(frames - 1),
        calibration: Calibration::pinhole(s.intrinsics()),
        calibration_source: "synth".into(),
        undistorting: false,
        has_depth: true,
        has_poses: true,
        has_labels: false,
        depth_frames: frames,
        pose_frames: frames,
        label_frames: 0,
        notes: Vec::new(),
    };
    Rendered {
        info,
        frames: list.into_iter(),
    }
}

impl Sequence for Rendered {
    fn info(&self) -> &SequenceInfo {
        &self.info
    }

    fn next_frame(&mut self) -> Option<cnnslam_dataset::Result<Frame>> {
        self.frames.next().map(Ok)
    }
}

/// A lock-step run of `seq` with ground-truth depth.
fn lock_step(seq: Rendered, config: &SlamConfig) -> cnnslam_system::RunOutput {
    let out = run(
        Box::new(seq),
        depth(),
        config,
        RunOptions::new(Mode::Deterministic),
        |_| {},
    )
    .expect("run");
    if let Some(e) = &out.stopped_by {
        panic!("the run stopped early: {e}");
    }
    out
}

/// `seq` made to deliver `frames`, numbered and stamped afresh at 30 frames/s (a sequence
/// with a cut in it); their true poses.
fn resequenced(seq: &mut Rendered, frames: Vec<Frame>) -> Vec<cnnslam_core::Pose> {
    let frames: Vec<Frame> = frames
        .into_iter()
        .enumerate()
        .map(|(i, mut f)| {
            f.index = i;
            f.timestamp = i as f64 / 30.0;
            f
        })
        .collect();
    let truth = frames
        .iter()
        .map(|f| f.world_from_camera.expect("pose"))
        .collect();
    seq.frames = frames.into_iter();
    truth
}

fn depth() -> Box<GroundTruth> {
    Box::new(GroundTruth {
        inverse_depth_sigma: 0.001,
    })
}

/// With a tiny threshold every frame asks for a keyframe, so the last one is still being made
/// when the frames run out: the run must end cleanly and record it.
#[test]
fn a_keyframe_pending_at_the_end_does_not_fail_the_run() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.exact_depth_threshold = 1e-9;
    for _ in 0..3 {
        let out = run(
            Box::new(rendered(12)),
            depth(),
            &config,
            RunOptions::new(Mode::FreeRunning),
            |_| {},
        )
        .expect("clean shutdown");
        assert_eq!(out.frames.len(), 12);
        // The first keyframe and at least the one asked for at frame 1, still being made while
        // the frames run out; how many more mapping makes in between depends on the machine's
        // load (CI once saw 2 where an idle machine makes 3 or more).
        assert!(
            out.keyframes.len() >= 2,
            "{} keyframes",
            out.keyframes.len()
        );
        for (i, k) in out.keyframes.iter().enumerate() {
            assert_eq!(k.id, i);
            assert_eq!(k.parent, i.checked_sub(1));
        }
    }
}

/// Ground truth for the first `good` keyframes, then a file it cannot read.
struct FailsAfter {
    good: usize,
    calls: std::sync::atomic::AtomicUsize,
}

impl cnnslam_predict::DepthPredictor for FailsAfter {
    fn name(&self) -> &str {
        "fails-after"
    }

    fn predict(
        &self,
        frame: &Frame,
        k: &cnnslam_core::Intrinsics,
    ) -> Result<cnnslam_predict::Prediction, cnnslam_predict::PredictError> {
        if self.calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst) < self.good {
            return depth().predict(frame, k);
        }
        Err(cnnslam_predict::PredictError::File {
            path: format!("{}.npy", frame.index).into(),
            message: "a NaN at pixel (3, 4)".into(),
        })
    }

    fn needs_depth(&self) -> bool {
        true
    }
}

/// A keyframe that cannot be predicted ends the run with the cause, and what was done before
/// it is kept: the frames tracked, the keyframes made.
#[test]
fn a_failed_prediction_keeps_the_frames_before_it() {
    let out = run_until_the_third_keyframe_fails(Mode::Deterministic);
    let cause = out.stopped_by.as_ref().expect("stopped early").to_string();
    assert!(cause.contains("a NaN at pixel (3, 4)"), "{cause}");
    assert_eq!(out.keyframes.len(), 2, "the keyframes before the failure");
    assert!(
        (2..30).contains(&out.frames.len()),
        "{} frames kept",
        out.frames.len()
    );
    for (i, f) in out.frames.iter().enumerate() {
        assert_eq!(f.index, i, "every frame up to the failure");
    }
}

/// 30 frames, a keyframe every few frames, the depth source failing at the third keyframe.
fn run_until_the_third_keyframe_fails(mode: Mode) -> cnnslam_system::RunOutput {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.exact_depth_threshold = 0.02;
    run(
        Box::new(rendered(30)),
        Box::new(FailsAfter {
            good: 2,
            calls: 0.into(),
        }),
        &config,
        RunOptions::new(mode),
        |_| {},
    )
    .expect("the threads started")
}

/// In realtime too a failed prediction ends the run with what was done: the reader, which
/// holds the frame queue to drop the oldest frame, stops once tracking has (the run ends within
/// a minute, not never).
#[test]
fn a_failed_prediction_ends_a_realtime_run() {
    let (done_tx, done) = crossbeam_channel::bounded(1);
    let runner = std::thread::Builder::new()
        .name("run".into())
        .spawn(move || {
            let out = run_until_the_third_keyframe_fails(Mode::Realtime);
            let _ = done_tx.send(out.stopped_by.map(|e| e.to_string()));
        });
    assert!(runner.is_ok(), "thread");
    let cause = done
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("the realtime run ended")
        .expect("stopped early");
    assert!(cause.contains("a NaN at pixel (3, 4)"), "{cause}");
}

#[test]
fn lock_step_runs_repeat_exactly() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.exact_depth_threshold = 0.05;
    let lock_step = || {
        run(
            Box::new(rendered(20)),
            depth(),
            &config,
            RunOptions::new(Mode::Deterministic),
            |_| {},
        )
        .expect("run")
    };
    let (a, b) = (lock_step(), lock_step());
    assert!(a.keyframes.len() >= 2);
    assert_eq!(a.keyframes, b.keyframes);
    for (x, y) in a.frames.iter().zip(&b.frames) {
        assert_eq!(x.world_from_camera, y.world_from_camera);
        assert_eq!(x.keyframe, y.keyframe);
    }
}

/// With predicted depth the mapping thread refines every tracked frame: the predictor worker,
/// the refinement hand-shake and a keyframe pending at the end must all shut down cleanly, in
/// lock-step and at the camera's pace, and lock-step runs repeat exactly.
#[test]
fn refining_runs_end_cleanly_and_lock_step_repeats() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.threshold = 0.02;
    let predictor = || {
        Box::new(DegradedGroundTruth {
            config: SlamConfig::defaults().expect("defaults").degraded_gt,
        })
    };
    let mut runs = Vec::new();
    for mode in [Mode::Realtime, Mode::Deterministic, Mode::Deterministic] {
        let options = RunOptions::new(mode);
        let out = run(
            Box::new(rendered(16)),
            predictor(),
            &config,
            options,
            |_| {},
        )
        .expect("clean shutdown");
        assert_eq!(out.frames.len(), 16);
        assert!(out.keyframes.len() >= 2, "{}", out.keyframes.len());
        assert_eq!(out.keyframe_depths.len(), out.keyframes.len());
        runs.push(out);
    }
    assert!(runs[1].timings.refinements > 0);
    assert_eq!(runs[1].timings.skipped_refinements, 0);
    assert_eq!(runs[1].keyframes, runs[2].keyframes);
    assert_eq!(runs[1].keyframe_depths, runs[2].keyframe_depths);
    for (x, y) in runs[1].frames.iter().zip(&runs[2].frames) {
        assert_eq!(x.world_from_camera, y.world_from_camera);
    }
}

/// Live reports for viewers: every refinement is reported, and the current keyframe's depth
/// when it is made and every `keyframe_updates` refinements; none of it without asking.
#[test]
fn live_reports_come_when_asked_for() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.threshold = 0.02;
    let predictor = || {
        Box::new(DegradedGroundTruth {
            config: SlamConfig::defaults().expect("defaults").degraded_gt,
        })
    };
    let count = |updates_every: usize| {
        let (mut refinements, mut updates, mut made) = (0, Vec::new(), 0);
        let options = RunOptions {
            mode: Mode::Deterministic,
            keyframe_updates: updates_every,
        };
        let out = run(
            Box::new(rendered(16)),
            predictor(),
            &config,
            options,
            |e| match e {
                Event::Refinement(_) => refinements += 1,
                Event::KeyframeUpdate(d) => updates.push((d.id, d.refinements, d.frame_index)),
                Event::Keyframe(_) => made += 1,
                _ => {}
            },
        )
        .expect("run");
        assert_eq!(refinements, out.timings.refinements);
        (made, updates)
    };
    let (made, updates) = count(2);
    assert!(made >= 2);
    // One when each keyframe is made (0 refinements), then every second refinement.
    assert_eq!(updates.iter().filter(|u| u.1 == 0).count(), made);
    assert!(updates.iter().all(|u| u.1 % 2 == 0), "{updates:?}");
    assert!(updates.iter().any(|u| u.1 > 0), "{updates:?}");
    // Frames only move forward.
    assert!(updates.windows(2).all(|w| w[0].2 <= w[1].2), "{updates:?}");
    let (_, none) = count(0);
    assert!(none.is_empty());
}

/// Frames without a depth image (ground-truth depth): the run neither aborts nor makes such a
/// frame a keyframe, the frames before the first one with depth are not tracked, and all of
/// them are counted.
#[test]
fn frames_without_depth_never_become_keyframes() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.exact_depth_threshold = 1e-9;
    let mut seq = rendered(14);
    let mut frames: Vec<Frame> = seq.frames.by_ref().collect();
    for f in &mut frames {
        if f.index < 2 || f.index % 3 == 0 {
            f.depth = None;
        }
    }
    let without: Vec<usize> = frames
        .iter()
        .filter(|f| f.depth.is_none())
        .map(|f| f.index)
        .collect();
    seq.frames = frames.into_iter();
    let out = lock_step(seq, &config);
    assert_eq!(out.tracking.frames_without_depth, without.len());
    assert_eq!(out.tracking.untracked_before_first_keyframe, 2);
    assert_eq!(out.frames.len(), 12);
    assert_eq!(out.frames[0].index, 2);
    assert!(out.keyframes.len() >= 4, "{}", out.keyframes.len());
    for k in &out.keyframes {
        assert!(!without.contains(&k.frame_index), "keyframe {k:?}");
    }
}

/// Grey noise growing from frame to frame, deterministic: the frames match their keyframe
/// worse and worse though the camera barely moves.
fn with_growing_noise(seq: Rendered) -> Rendered {
    with_noise_growing_by(seq, 3.0)
}

/// Grey noise of standard deviation `per_frame` × the frame's index.
fn with_noise_growing_by(mut seq: Rendered, per_frame: f32) -> Rendered {
    let mut state = 12_345u32;
    let frames: Vec<Frame> = seq
        .frames
        .by_ref()
        .map(|mut f| {
            let sigma = per_frame * f.index as f32;
            for p in f.rgb.pixels_mut() {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let uniform = (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5;
                // A uniform variable of standard deviation sigma.
                let n = uniform * sigma * 12f32.sqrt();
                for c in &mut p.0 {
                    *c = (f32::from(*c) + n).clamp(0.0, 255.0) as u8;
                }
            }
            f
        })
        .collect();
    seq.frames = frames.into_iter();
    seq
}

/// `seq` with every frame from `from` on brightened by `gain` (an exposure step, clipped).
fn with_exposure_step(mut seq: Rendered, from: usize, gain: f32) -> Rendered {
    let frames: Vec<Frame> = seq
        .frames
        .by_ref()
        .map(|mut f| {
            if f.index >= from {
                for c in f.rgb.iter_mut() {
                    *c = (f32::from(*c) * gain).round().min(255.0) as u8;
                }
            }
            f
        })
        .collect();
    seq.frames = frames.into_iter();
    seq
}

/// `tracking.auto_exposure`: a 25 % exposure step at frame 6 loses every frame after it with
/// the shipped plain brightness model (the plain tracker keeps ±15 % steps of this render and
/// loses frames from 20 % on); with the switch at 7 % affine brightness comes on at the first
/// frame that shows the step, whose mean intensity ratio is the step's, and the frames after
/// it are tracked, with a gain near the step's. The same frames without the step, or with a
/// 4 % step, never switch it on, and are tracked exactly as with the switch off.
#[test]
fn an_exposure_step_switches_affine_brightness_on() {
    let mut config = SlamConfig::defaults().expect("defaults");
    assert_eq!(config.tracking.auto_exposure, 0.0, "off as shipped");
    let plain_model = lock_step(with_exposure_step(rendered(12), 6, 1.25), &config);
    assert!(plain_model.frames[6..].iter().all(|f| f.lost));
    config.tracking.auto_exposure = 0.07;
    let stepped = lock_step(with_exposure_step(rendered(12), 6, 1.25), &config);
    assert_eq!(stepped.tracking.auto_exposure_from, Some(6));
    let at_step = &stepped.frames[6];
    assert!(
        (at_step.intensity_ratio - 1.25).abs() < 0.05,
        "{}",
        at_step.intensity_ratio
    );
    assert!(stepped.frames.iter().all(|f| !f.lost));
    for f in stepped.frames.iter().skip(7).filter(|f| f.keyframe == 0) {
        assert!(
            (f.brightness_gain - 1.25).abs() < 0.08,
            "frame {} gain {}",
            f.index,
            f.brightness_gain
        );
    }
    let small = lock_step(with_exposure_step(rendered(12), 6, 1.04), &config);
    assert_eq!(small.tracking.auto_exposure_from, None);
    let plain = lock_step(rendered(12), &config);
    assert_eq!(plain.tracking.auto_exposure_from, None);
    config.tracking.auto_exposure = 0.0;
    let off = lock_step(rendered(12), &config);
    let poses = |o: &cnnslam_system::RunOutput| -> Vec<_> {
        o.frames.iter().map(|f| f.world_from_camera).collect()
    };
    assert_eq!(poses(&plain), poses(&off));
}

/// The keyframe rule on a sequence whose quality falls: with the score never reaching its
/// threshold, a new keyframe still comes once the inlier ratio falls below `quality_ratio` of
/// the first frame's; without that rule the first keyframe stays.
#[test]
fn a_fading_match_makes_a_keyframe() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.exact_depth_threshold = 1e9;
    let keyframes = |config: &SlamConfig| {
        let out = lock_step(with_growing_noise(rendered(10)), config);
        assert!(
            out.frames.iter().all(|f| f.ok),
            "noise alone loses no frame"
        );
        out.keyframes.len()
    };
    assert!(keyframes(&config) >= 2);
    config.keyframes.quality_ratio = 0.0;
    assert_eq!(keyframes(&config), 1);
}

/// Recovery after a jump: frames 10–16 of the `rotation` preset (its 300-frame path, turning
/// at about 1° per frame there) are missing but the stamps run on at 30 Hz, so the camera
/// turns seven frames' worth in one frame interval and the motion model's guess is degrees
/// off. The frame after the gap is found again (from the recovery's starts or a keyframe of
/// the last trusted frame) and every frame tracks.
#[test]
fn a_jump_in_the_sequence_is_recovered() {
    let mut seq = rendered_from(preset("rotation").expect("preset"), 30);
    let kept: Vec<Frame> = seq
        .frames
        .by_ref()
        .filter(|f| !(10..17).contains(&f.index))
        .collect();
    let truth = resequenced(&mut seq, kept);
    let out = lock_step(seq, &SlamConfig::defaults().expect("defaults"));
    let t = out.tracking;
    eprintln!("{t:?}");
    assert!(t.recovered + t.recovered_by_fallback >= 1, "{t:?}");
    assert!(out.frames.iter().all(|f| f.ok), "every frame tracks");
    // Rotation error of each frame against the truth, from the first.
    let first = truth[0].rotation * out.frames[0].world_from_camera.rotation.inverse();
    for (f, g) in out.frames.iter().zip(&truth) {
        let error = (g.rotation.inverse() * first * f.world_from_camera.rotation).angle();
        assert!(
            error.to_degrees() < 0.5,
            "frame {}: {:.2}°",
            f.index,
            error.to_degrees()
        );
    }
}

/// With the pose graph, every frame ends on its keyframe's final pose composed with its pose
/// relative to that keyframe, every keyframe on the graph's final pose, and the last keyframe
/// (finished when the frames ran out) is in the graph; the graph moved the keyframes (the
/// first estimate, `odometry`, differs) and lock-step runs with it repeat exactly.
#[test]
fn frames_end_on_their_keyframes_final_poses() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.threshold = 0.05;
    let predictor = || {
        Box::new(DegradedGroundTruth {
            config: SlamConfig::defaults().expect("defaults").degraded_gt,
        })
    };
    let once = || {
        run(
            Box::new(rendered(24)),
            predictor(),
            &config,
            RunOptions::new(Mode::Deterministic),
            |_| {},
        )
        .expect("run")
    };
    let (a, b) = (once(), once());
    let graph = a.graph.as_ref().expect("the graph is on by default");
    assert!(a.keyframes.len() >= 3, "{} keyframes", a.keyframes.len());
    assert_eq!(graph.keyframes, a.keyframes.len());
    assert_eq!(graph.poses.len(), a.keyframes.len());
    for k in &a.keyframes {
        assert_eq!(
            Some(&k.world_from_keyframe),
            graph.poses.get(&k.id).map(|p| &p.rigid)
        );
    }
    let mut moved = 0;
    for f in &a.frames {
        let expected = graph.poses[&f.keyframe].place(&f.keyframe_from_frame);
        assert_eq!(f.world_from_camera, expected, "frame {}", f.index);
        if (f.world_from_camera.translation.vector - f.odometry.translation.vector).norm() > 1e-6 {
            moved += 1;
        }
    }
    assert!(moved > 0, "the graph moved nothing");
    assert_eq!(a.keyframes, b.keyframes);
    for (x, y) in a.frames.iter().zip(&b.frames) {
        assert_eq!(x.world_from_camera, y.world_from_camera);
        assert_eq!(x.odometry, y.odometry);
    }

    // Without the graph the poses are the first estimates.
    let mut off = config.clone();
    off.graph.enabled = false;
    let plain = run(
        Box::new(rendered(24)),
        predictor(),
        &off,
        RunOptions::new(Mode::Deterministic),
        |_| {},
    )
    .expect("run");
    assert!(plain.graph.is_none());
    for f in &plain.frames {
        assert_eq!(f.world_from_camera, f.odometry);
    }
}

/// The stereo-only baseline (`--no-cnn`) gets a Sim(3) graph: every keyframe has a scale
/// (the first's fixed at 1), edges measure it, every frame ends on its keyframe's final
/// similarity applied to its offset in that keyframe's units, and lock-step runs repeat.
#[test]
fn the_stereo_only_baseline_has_a_similarity_graph() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.mapping.cnn = false;
    config.keyframes.threshold = 0.05;
    let once = || {
        run(
            Box::new(rendered(40)),
            Box::new(DegradedGroundTruth {
                config: SlamConfig::defaults().expect("defaults").degraded_gt,
            }),
            &config,
            RunOptions::new(Mode::Deterministic),
            |_| {},
        )
        .expect("run")
    };
    let (a, b) = (once(), once());
    let graph = a.graph.as_ref().expect("graph");
    assert_eq!(graph.group, "Sim(3)");
    let scales = graph.scales();
    assert!(a.keyframes.len() >= 3, "{} keyframes", a.keyframes.len());
    assert_eq!(scales.len(), a.keyframes.len());
    assert_eq!(scales[&0], 1.0);
    assert!(
        scales.values().all(|s| (0.5..2.0).contains(s)),
        "{:?}",
        scales
    );
    assert!(
        scales.values().any(|&s| s != 1.0),
        "no keyframe's scale moved: {:?}",
        scales
    );
    for f in &a.frames {
        let expected = graph.poses[&f.keyframe].place(&f.keyframe_from_frame);
        assert_eq!(f.world_from_camera, expected, "frame {}", f.index);
    }
    for (x, y) in a.frames.iter().zip(&b.frames) {
        assert_eq!(x.world_from_camera, y.world_from_camera);
    }
    // The metric modes keep SE(3).
    let metric = lock_step(rendered(12), &SlamConfig::defaults().expect("defaults"));
    let graph = metric.graph.expect("graph");
    assert_eq!(graph.group, "SE(3)");
    assert!(graph.scales().is_empty());
}

/// The camera is carried back to where the run began (the `loop` path's frames 0–64, then its
/// frames 0–24 again): the motion model points the wrong way, the frames after the jump are
/// lost (flagged, with no trusted pose) until relocalisation finds the first keyframe by
/// appearance at the first frame it is tried (no bound on how far the camera jumped), and from
/// there every frame is tracked and placed within 1 cm and 0.5° of the truth.
#[test]
fn a_lost_track_is_found_again_by_relocalisation() {
    let mut seq = rendered_from(preset("loop").expect("preset"), 65);
    let path: Vec<Frame> = seq.frames.by_ref().collect();
    let again = path.iter().take(25).cloned();
    let frames: Vec<Frame> = path.iter().cloned().chain(again).collect();
    let truth = resequenced(&mut seq, frames);
    let out = lock_step(seq, &SlamConfig::defaults().expect("defaults"));
    let t = out.tracking;
    eprintln!("{t:?}");
    assert!(t.relocalisations >= 1, "{t:?}");
    let lost: Vec<usize> = out
        .frames
        .iter()
        .filter(|f| f.lost)
        .map(|f| f.index)
        .collect();
    assert!(
        !lost.is_empty() && lost.iter().all(|&i| i >= 65),
        "lost: {lost:?}"
    );
    assert_eq!(t.lost_frames, lost.len());
    let found = lost.last().copied().unwrap_or(0) + 1;
    // Relocalisation is tried once `relocalise_after` frames in a row are lost, and then it
    // finds the camera at once (measured: frames 65–67 lost, found at 68), wherever the jump
    // took it.
    let after = SlamConfig::defaults()
        .expect("defaults")
        .tracking
        .relocalise_after;
    assert!(found <= 65 + after + 1, "found again only at frame {found}");
    let origin = truth[0] * out.frames[0].world_from_camera.inverse();
    for f in out.frames.iter().filter(|f| !f.lost) {
        let error = truth[f.index].inverse() * origin * f.world_from_camera;
        assert!(
            error.translation.vector.norm() < 0.01 && error.rotation.angle().to_degrees() < 0.5,
            "frame {}: {:.1} mm, {:.2}°",
            f.index,
            1e3 * error.translation.vector.norm(),
            error.rotation.angle().to_degrees()
        );
    }
}

/// The camera goes out and comes back (`office1`'s frames 0–79, then 79–0 backwards; keyframes
/// every few frames) with noise growing along the way, so old keyframes made from cleaner frames
/// are taken up again by noisier ones. Every frame trusted against a keyframe whose inlier ratio fell
/// below `quality_ratio` × that keyframe's own first trusted frame's (its fading reference, also
/// after it is taken up again) hands over: it becomes a keyframe, or the next frame is tracked
/// against another keyframe. (With the reference reset to the frame that took a keyframe up
/// again, as before session 11, frame 104 stayed on keyframe 4 at 0.377 against its first 0.558.)
#[test]
fn a_keyframe_is_judged_against_its_own_first_match() {
    let mut seq = rendered(80);
    let path: Vec<Frame> = seq.frames.by_ref().collect();
    let back = path.iter().rev().cloned();
    let frames: Vec<Frame> = path.iter().cloned().chain(back).collect();
    resequenced(&mut seq, frames);
    let seq = with_noise_growing_by(seq, 0.15);
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.threshold = 0.3;
    let out = run(
        Box::new(seq),
        Box::new(DegradedGroundTruth {
            config: config.degraded_gt.clone(),
        }),
        &config,
        RunOptions::new(Mode::Deterministic),
        |_| {},
    )
    .expect("run");
    assert!(out.tracking.reused_keyframes >= 1, "{:?}", out.tracking);
    let made: std::collections::BTreeSet<usize> =
        out.keyframes.iter().map(|k| k.frame_index).collect();
    let mut first = std::collections::BTreeMap::new();
    let q = config.keyframes.quality_ratio;
    for (i, f) in out.frames.iter().enumerate() {
        if f.lost {
            continue;
        }
        let reference = *first.entry(f.keyframe).or_insert(f.inlier_ratio);
        if f.ok && f.inlier_ratio < q * reference {
            let hands_over = made.contains(&f.index)
                || out
                    .frames
                    .get(i + 1)
                    .is_none_or(|n| n.keyframe != f.keyframe);
            assert!(
                hands_over,
                "frame {} stays on keyframe {} at inlier ratio {:.3} (its first {:.3})",
                f.index, f.keyframe, f.inlier_ratio, reference
            );
        }
    }
}

/// A relative network (here degraded ground truth as inverse depth with a random scale and
/// shift per keyframe) gets metric keyframes: the first is aligned to the frame's ground
/// truth, every later one to the depth propagated from the one before, so each keyframe's
/// initial depth has the true scale within a tenth (measured: 0.91–0.98; the stand-in's
/// degraded truth has scale errors of its own) although the raw values' scale varies a
/// hundredfold.
#[test]
fn relative_predictions_are_aligned_to_the_map() {
    let seq = rendered(60);
    let truth: std::collections::HashMap<usize, Vec<f32>> = seq
        .frames
        .as_slice()
        .iter()
        .map(|f| {
            let depth = f.depth.as_ref().expect("depth");
            (f.index, depth.as_raw().clone())
        })
        .collect();
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.threshold = 0.1;
    let stand_in = cnnslam_predict::AffineStandIn {
        inner: Box::new(DegradedGroundTruth {
            config: config.degraded_gt.clone(),
        }),
        seed: 5,
    };
    let mut depths = Vec::new();
    let out = run(
        Box::new(seq),
        Box::new(stand_in),
        &config,
        RunOptions::new(Mode::Deterministic),
        |event| {
            if let Event::KeyframeDepth(kd) = event {
                depths.push((kd.id, kd.prediction.clone()));
            }
        },
    )
    .expect("run");
    assert!(depths.len() >= 3, "{} keyframes", depths.len());
    let frame_of: std::collections::HashMap<usize, usize> = out
        .keyframes
        .iter()
        .map(|k| (k.id, k.frame_index))
        .collect();
    let mut medians = Vec::new();
    for (id, prediction) in &depths {
        let gt = &truth[&frame_of[id]];
        let mut ratios: Vec<f32> = prediction
            .iter()
            .zip(gt)
            .filter(|(p, g)| **p > 0.0 && **g > 0.0)
            .map(|(p, g)| p / g)
            .collect();
        assert!(ratios.len() > gt.len() / 2, "keyframe {id}");
        let mid = ratios.len() / 2;
        medians.push((*id, *ratios.select_nth_unstable_by(mid, f32::total_cmp).1));
    }
    assert!(
        medians.iter().all(|(_, m)| (m - 1.0).abs() < 0.1),
        "initial depth / truth per keyframe: {medians:?}"
    );
    assert!(out.frames.iter().all(|f| !f.lost));
}

/// Degraded ground truth that takes `delay` for every keyframe after the first: a network on
/// a busy machine.
struct Slow {
    delay: std::time::Duration,
    calls: std::sync::atomic::AtomicUsize,
}

impl cnnslam_predict::DepthPredictor for Slow {
    fn name(&self) -> &str {
        "slow"
    }

    fn predict(
        &self,
        frame: &Frame,
        k: &cnnslam_core::Intrinsics,
    ) -> Result<cnnslam_predict::Prediction, cnnslam_predict::PredictError> {
        if self.calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst) > 0 {
            std::thread::sleep(self.delay);
        }
        DegradedGroundTruth {
            config: SlamConfig::defaults().expect("defaults").degraded_gt,
        }
        .predict(frame, k)
    }

    fn needs_depth(&self) -> bool {
        true
    }
}

/// 40 frames in realtime, each keyframe's depth `delay` in coming: the run and its
/// refinements in the order mapping made them.
fn realtime_with_slow_keyframes(
    config: &SlamConfig,
    delay: std::time::Duration,
) -> (cnnslam_system::RunOutput, Vec<cnnslam_system::Refinement>) {
    let predictor = Box::new(Slow {
        delay,
        calls: 0.into(),
    });
    let mut refinements = Vec::new();
    let out = run(
        Box::new(rendered(40)),
        predictor,
        config,
        RunOptions::new(Mode::Realtime),
        |e| {
            if let Event::Refinement(r) = e {
                refinements.push(*r);
            }
        },
    )
    .expect("run");
    assert!(out.stopped_by.is_none());
    (out, refinements)
}

/// Outside lock-step the tracker goes on against the keyframe before while a new one is being
/// predicted (here 150 ms, ~5 frames at the camera's pace); those frames refine the new keyframe
/// once it is made, tracked against it, as they would have in lock-step, instead of refining
/// nothing.
#[test]
fn frames_tracked_while_a_keyframe_is_made_refine_it() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.threshold = 0.02;
    let (out, refinements) =
        realtime_with_slow_keyframes(&config, std::time::Duration::from_millis(150));
    assert!(out.keyframes.len() >= 2, "{}", out.keyframes.len());
    let made_at: std::collections::BTreeMap<usize, usize> = out
        .keyframes
        .iter()
        .map(|k| (k.id, k.frame_index))
        .collect();
    for r in &refinements {
        assert!(made_at[&r.keyframe] < r.frame_index, "{r:?}: a later frame");
    }
    let while_made = refinements
        .iter()
        .filter(|r| out.frames[r.frame_index].keyframe < r.keyframe)
        .count();
    assert!(
        while_made > 0,
        "no frame tracked while its keyframe was made refined it ({} refinements)",
        refinements.len()
    );
    assert_eq!(out.timings.refinements, refinements.len());
}

/// In realtime a keyframe that takes a second to predict (30 frames of the camera) holds
/// tracking back once as many frames wait for it as the tracker keeps (16), instead of their
/// refinements being skipped; the camera's frames that meanwhile find the reader's queue full
/// are dropped, oldest first, and listed. Every frame is tracked or dropped, never both.
#[test]
fn realtime_drops_camera_frames_rather_than_refinements() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.threshold = 0.02;
    let (out, refinements) =
        realtime_with_slow_keyframes(&config, std::time::Duration::from_secs(1));
    assert!(out.keyframes.len() >= 2, "{}", out.keyframes.len());
    assert_eq!(out.timings.skipped_refinements, 0);
    assert!(!out.dropped_frames.is_empty(), "no frame dropped");
    let tracked: std::collections::BTreeSet<usize> = out.frames.iter().map(|f| f.index).collect();
    let dropped: std::collections::BTreeSet<usize> = out.dropped_frames.iter().copied().collect();
    assert_eq!(dropped.len(), out.dropped_frames.len(), "dropped twice");
    assert!(tracked.is_disjoint(&dropped), "{dropped:?}");
    assert_eq!(tracked.len() + dropped.len(), 40);
    assert!(!refinements.is_empty());
}

/// At the end of the input the last trusted frame becomes a keyframe when it has come at
/// least `keyframes.final_ratio` of the way to the next one: with the ratio under the last
/// frame's score it is made (one keyframe more, from the last frame, its parent the keyframe
/// that frame was tracked against, in the graph too); with the ratio above it, or 0, not.
/// Free-running, where the last frames may still wait for a keyframe, the run ends cleanly.
#[test]
fn the_last_frame_becomes_a_keyframe_at_the_end() {
    let config = SlamConfig::defaults().expect("defaults");
    let run_with = |ratio: f64, mode: Mode| {
        let mut c = config.clone();
        c.keyframes.final_ratio = ratio;
        let out = run(
            Box::new(rendered(20)),
            depth(),
            &c,
            RunOptions::new(mode),
            |_| {},
        )
        .expect("run");
        assert!(out.stopped_by.is_none(), "{:?}", out.stopped_by);
        out
    };
    let without = run_with(0.0, Mode::Deterministic);
    assert_eq!(without.tracking.final_keyframes, 0);
    let last = without.frames.last().expect("frames");
    let ratio = last.keyframe_score / config.keyframes.exact_depth_threshold;
    assert!(
        (0.05..0.6).contains(&ratio),
        "the last frame's score ratio {ratio}"
    );
    let with = run_with(ratio / 2.0, Mode::Deterministic);
    assert_eq!(with.tracking.final_keyframes, 1);
    assert_eq!(with.frames.len(), without.frames.len());
    assert_eq!(with.keyframes.len(), without.keyframes.len() + 1);
    let made = with.keyframes.last().expect("keyframes");
    assert_eq!(made.frame_index, last.index);
    assert_eq!(made.parent, Some(last.keyframe));
    assert_eq!(
        with.graph.as_ref().expect("graph").keyframes,
        with.keyframes.len()
    );
    let above = run_with((ratio * 1.5).min(1.0), Mode::Deterministic);
    assert_eq!(above.tracking.final_keyframes, 0);
    assert_eq!(above.keyframes.len(), without.keyframes.len());
    let free = run_with(ratio / 2.0, Mode::FreeRunning);
    assert!(free.tracking.final_keyframes <= 1);
    for (i, k) in free.keyframes.iter().enumerate() {
        assert_eq!(k.id, i);
    }
}

/// The frames that waited for a keyframe are tracked against it two per frame processed once
/// it has arrived, so the frame it arrives with does not take all of that work: some of them
/// refine it after newer frames have (a keyframe threshold at which frames after a new
/// keyframe refine it instead of asking for the next at once).
#[test]
fn waiting_frames_are_tracked_two_per_frame() {
    let mut config = SlamConfig::defaults().expect("defaults");
    config.keyframes.threshold = 0.3;
    let (out, refinements) =
        realtime_with_slow_keyframes(&config, std::time::Duration::from_millis(150));
    let order: Vec<(usize, usize, usize)> = refinements
        .iter()
        .map(|r| {
            (
                r.frame_index,
                r.keyframe,
                out.frames[r.frame_index].keyframe,
            )
        })
        .collect();
    let spread = order.windows(2).any(|p| p[1].2 < p[1].1 && p[1].0 < p[0].0);
    assert!(spread, "the waiting frames all refined at once: {order:?}");
}
