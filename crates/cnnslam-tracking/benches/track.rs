//! Tracker speed at 320×240 processing resolution, one core (`cargo bench -p cnnslam-tracking`).
//!
//! Frames of `office0` and `living0` (640×480 renders) are tracked against frame 0, each from
//! a constant-velocity guess made of the two previous results, as in a run. Reported: the tracker step (pyramid of the new frame +
//! alignment, finest level 320×240) in frames per second, and the keyframe set-up separately.

use std::time::Instant;

use cnnslam_core::Pose;
use cnnslam_synth::{preset, Synthesizer};
use cnnslam_tracking::{track, Brightness, KeyframeReference, Plane, Pyramid, TrackerConfig};

fn main() {
    let config = TrackerConfig::default();
    for name in ["office0", "living0"] {
        let mut c = preset(name).expect("preset");
        c.frames = 31;
        let s = Synthesizer::new(c, None).expect("synth");
        let k = s.intrinsics();
        let frames: Vec<_> = (0..31).map(|i| s.render_frame(i)).collect();
        let setup = Instant::now();
        let key = Pyramid::new(Plane::from_rgb(&frames[0].rgb), &k, config.pyramid_levels);
        let rho: Vec<f32> = frames[0]
            .depth
            .pixels()
            .map(|d| if d.0[0] > 0.0 { 1.0 / d.0[0] } else { 0.0 })
            .collect();
        let var = vec![1e-6f32; rho.len()];
        let reference = KeyframeReference::new(&key, &rho, &var, &config);
        let setup_ms = setup.elapsed().as_secs_f64() * 1e3;
        let greys: Vec<Plane> = frames.iter().map(|f| Plane::from_rgb(&f.rgb)).collect();
        let rounds = 5;
        let mut pose = Pose::identity();
        let started = Instant::now();
        let mut iterations = 0;
        let (mut evaluations, mut finest_evaluations) = (0, 0);
        for _ in 0..rounds {
            pose = Pose::identity();
            for g in &greys[1..] {
                let frame =
                    Pyramid::with_detail(g.clone(), &k, config.pyramid_levels, config.finest_width);
                let r = track(&reference, &frame, &pose, Brightness::default(), &config);
                iterations += r.iterations;
                evaluations += r.evaluations;
                finest_evaluations += r.finest_evaluations;
                pose = r.pose;
            }
        }
        let n = rounds * (greys.len() - 1);
        let pyramid_started = Instant::now();
        for g in &greys[1..] {
            std::hint::black_box(Pyramid::with_detail(
                g.clone(),
                &k,
                config.pyramid_levels,
                config.finest_width,
            ));
        }
        #[expect(clippy::cast_precision_loss)]
        let pyramid_ms = pyramid_started.elapsed().as_secs_f64() * 1e3 / (greys.len() - 1) as f64;
        #[expect(clippy::cast_precision_loss)]
        let per_frame = started.elapsed().as_secs_f64() / n as f64;
        let truth = s.poses()[30].inverse() * s.poses()[0];
        let error_mm = (pose.inverse() * truth).translation.vector.norm() * 1e3;
        #[expect(clippy::cast_precision_loss)]
        let mean_iterations = iterations as f64 / n as f64;
        #[expect(clippy::cast_precision_loss)]
        let (mean_evaluations, mean_finest) = (
            evaluations as f64 / n as f64,
            finest_evaluations as f64 / n as f64,
        );
        println!(
            "{name:8} track 320x240 (from 640x480 input): {:7.1} frames/s per core ({:.2} ms/frame, {mean_iterations:.1} iterations, {mean_evaluations:.1} evaluations ({mean_finest:.1} at 320x240), {} points at 320x240; keyframe set-up {setup_ms:.1} ms; frame 30 error {error_mm:.2} mm; of which pyramid {pyramid_ms:.2} ms)",
            1.0 / per_frame,
            per_frame * 1e3,
            reference.levels[1].len()
        );
    }
}
