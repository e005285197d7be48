//! The mapping thread's work per tracked frame (`cargo bench -p cnnslam-mapping`), on frames
//! 1–11 of `office0` at 640×480 refining the depth of frame 0 (a prior 10 % off with a 15 %
//! standard deviation, as a CNN's): stereo, hole filling, regularisation
//! and the new tracking points — everything between two keyframe hand-overs — with rayon on
//! all cores, as in a run. At 30 frames/s input the budget is 33 ms per frame. Also timed: what
//! is done once per keyframe when it is finished, carrying the corrections.

use std::time::Instant;

use cnnslam_mapping::correction::{carry_correction, CorrectionConfig};
use cnnslam_mapping::regularise::{fill_holes, smooth};
use cnnslam_mapping::stereo::{refine, StereoConfig, StereoKeyframe};
use cnnslam_mapping::InverseDepthMap;
use cnnslam_synth::{preset, Synthesizer};
use cnnslam_tracking::{KeyframeReference, Plane, Pyramid, TrackerConfig};

fn ms(started: Instant, n: usize) -> f64 {
    #[expect(clippy::cast_precision_loss)]
    let per = started.elapsed().as_secs_f64() * 1e3 / n as f64;
    per
}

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
            prior.validity[i] = 5;
        }
    }
    let tracker = TrackerConfig::default();
    let grey = Plane::from_rgb(&key.rgb);
    let pyramid = Pyramid::with_detail(
        grey.clone(),
        &k,
        tracker.pyramid_levels,
        tracker.finest_width,
    );
    let key = StereoKeyframe::new(grey);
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
    let n = rounds * frames.len();
    let (mut stereo_ms, mut fill_ms, mut smooth_ms, mut points_ms) = (0.0, 0.0, 0.0, 0.0);
    let mut searched = 0;
    let correction = CorrectionConfig {
        cells_across: 8,
        min_samples: 50,
        max_spread: 0.05,
    };
    let mut carry_ms = 0.0;
    for _ in 0..rounds {
        let mut map = prior.clone();
        for (frame, pose) in &frames {
            let t = Instant::now();
            searched += refine(&mut map, &key, frame, &k, pose, None, &config).searched;
            stereo_ms += ms(t, n);
            let t = Instant::now();
            fill_holes(&mut map, 8);
            fill_ms += ms(t, n);
            let t = Instant::now();
            let smoothed = smooth(&map);
            smooth_ms += ms(t, n);
            let t = Instant::now();
            std::hint::black_box(KeyframeReference::new(
                &pyramid,
                &smoothed.inverse_depth,
                &smoothed.variance,
                &tracker,
            ));
            points_ms += ms(t, n);
        }
        let t = Instant::now();
        carry_correction(&prior, &mut map, &correction);
        carry_ms += ms(t, rounds);
    }
    let all_ms = stereo_ms + fill_ms + smooth_ms + points_ms;
    println!(
        "office0 mapping step 640x480: {all_ms:.1} ms/frame (stereo {stereo_ms:.1} with {} pixels searched, hole filling {fill_ms:.1}, smoothing {smooth_ms:.1}, tracking points {points_ms:.1}); once per keyframe, carrying corrections {carry_ms:.1} ms; {} threads",
        searched / n,
        rayon::current_num_threads()
    );
}
