//! Rendering speed of the synthetic suite: frames per second at 640×480 with 2×2 supersampling
//! and shadows, on all cores (`cargo bench -p cnnslam-synth`).
//!
//! Set `CNNSLAM_BENCH_PNG=DIR` to also write the first frame of each preset for inspection.

use std::time::Instant;

use cnnslam_synth::{preset, Synthesizer};

fn main() {
    let frames = std::env::var("CNNSLAM_BENCH_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10usize);
    let png_dir = std::env::var("CNNSLAM_BENCH_PNG").ok();
    println!("threads: {}", rayon::current_num_threads());
    let names = std::env::var("CNNSLAM_BENCH_PRESETS")
        .unwrap_or_else(|_| "office0,living0,rotation".into());
    for name in names.split(',') {
        let mut config = preset(name).expect("embedded preset");
        config.frames = frames.max(1);
        if std::env::var("CNNSLAM_BENCH_NOSHADOW").is_ok() {
            config.render.shadows = false;
        }
        if std::env::var("CNNSLAM_BENCH_NOSS").is_ok() {
            config.render.supersample = false;
        }
        let build = Instant::now();
        let synth = Synthesizer::new(config, None).expect("synthesizer");
        let build_secs = build.elapsed().as_secs_f64();
        let start = Instant::now();
        for i in 0..frames {
            let f = synth.render_frame(i);
            if i == 0 {
                if let Some(dir) = &png_dir {
                    f.rgb
                        .save(format!("{dir}/{name}_rgb.png"))
                        .expect("write png");
                }
            }
        }
        let secs = start.elapsed().as_secs_f64();
        #[expect(clippy::cast_precision_loss)]
        let fps = frames as f64 / secs;
        println!(
            "{name:10} 640x480 ss2x2+shadows: {fps:6.2} frames/s ({:.1} ms/frame, {} objects, scene built in {:.1} ms)",
            1000.0 / fps,
            synth.scene().objects.len(),
            build_secs * 1000.0
        );
    }
}
