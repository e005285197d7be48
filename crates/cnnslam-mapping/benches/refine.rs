//! Stereo refinement speed (`cargo bench -p cnnslam-mapping`): one tracked 640×480 frame of
//! `office0` refining the keyframe's depth (a wrong prior, as a CNN gives), on both cores, as
//! the mapping thread runs it; then the regularisation that follows each refinement.

use std::time::Instant;

use cnnslam_mapping::stereo::{refine, StereoConfig, StereoKeyframe};
use cnnslam_mapping::{regularise, InverseDepthMap};
use cnnslam_synth::{preset, Synthesizer};
use cnnslam_tracking::Plane;

fn main() {
    let mut c = preset("office0").expect("preset");
    c.frames = 12;
    let s = Synthesizer::new(c, None).expect("synth");
    let k = s.intrinsics();
    let key = s.render_frame(0);
    let (w, h) = (key.rgb.width() as usize, key.rgb.height() as usize);
    let mut prior = InverseDepthMap::empty(w, h);
    for (i, d) in key.depth.pixels().enumerate() {
        if d.0[0] > 0.0 {
            prior.inverse_depth[i] = 1.1 / d.0[0];
            prior.variance[i] = (0.15 / d.0[0]).powi(2);
            prior.validity[i] = 1;
        }
    }
    let key = StereoKeyframe::new(Plane::from_rgb(&key.rgb));
    let frames: Vec<_> = (1..12)
        .map(|i| {
            (
                Plane::from_rgb(&s.render_frame(i).rgb),
                s.poses()[i].inverse() * s.poses()[0],
            )
        })
        .collect();
    let config = StereoConfig::default();
    let rounds = 3;
    let mut searched = 0;
    let started = Instant::now();
    for _ in 0..rounds {
        let mut map = prior.clone();
        for (frame, pose) in &frames {
            searched += refine(&mut map, &key, frame, &k, pose, &config).searched;
        }
    }
    let n = rounds * frames.len();
    #[allow(clippy::cast_precision_loss)]
    let refine_ms = started.elapsed().as_secs_f64() * 1e3 / n as f64;
    let smooth_started = Instant::now();
    for _ in 0..n {
        std::hint::black_box(regularise::smooth(&prior));
    }
    #[allow(clippy::cast_precision_loss)]
    let smooth_ms = smooth_started.elapsed().as_secs_f64() * 1e3 / n as f64;
    println!(
        "office0 refine 640x480: {refine_ms:.2} ms/frame ({} pixels searched per frame), smooth {smooth_ms:.2} ms, threads {}",
        searched / n,
        rayon::current_num_threads()
    );
}
