//! The shipped network on views it never saw (a room of a seed no training run used), scored
//! with the project's own metrics. The bounds are loose (a network that learnt nothing fails
//! them; docs/model.md has the measured figures over the held-out set).

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use cnnslam_core::Frame;
use cnnslam_eval::{ConfusionMatrix, DepthAccumulator};
use cnnslam_net::OnnxNetwork;
use cnnslam_predict::{most_probable, DepthPredictor};
use cnnslam_synth::{preset, Synthesizer, ViewSpread};
use image::{GrayImage, ImageBuffer, Luma};

#[test]
fn the_shipped_network_predicts_fresh_held_out_views() {
    let network = OnnxNetwork::shipped().expect("loads");
    let (mut depth, mut confusion) = (DepthAccumulator::default(), ConfusionMatrix::default());
    for (name, seed) in [("living0", 900_001), ("office0", 900_002)] {
        let mut config = preset(name).expect("preset");
        config.seed = seed;
        let synth = Synthesizer::new(config, None)
            .expect("room")
            .with_random_views(2, seed, &ViewSpread::default());
        let k = synth.intrinsics();
        for i in 0..synth.poses().len() {
            let r = synth.render_frame(i);
            let frame = Frame {
                index: i,
                timestamp: synth.timestamp(i),
                name: String::new(),
                rgb: r.rgb,
                depth: None,
                labels: None,
                world_from_camera: None,
            };
            let p = network.predict(&frame, &k).expect("predicts");
            let (w, h) = (p.width as u32, p.height as u32);
            let predicted =
                ImageBuffer::<Luma<f32>, Vec<f32>>::from_raw(w, h, p.depth).expect("size");
            let what = format!("{name} view {i}");
            depth.add(&predicted, &r.depth, &what).expect("depth");
            let labels = GrayImage::from_raw(w, h, most_probable(&p.classes.expect("labels")))
                .expect("size");
            confusion.add(&labels, &r.labels, &what).expect("labels");
        }
    }
    let (d, s) = (depth.metrics(), confusion.metrics());
    eprintln!(
        "rel {:.3}, δ1 {:.3}, rmse {:.3} m; pixel accuracy {:.3}, mean IoU {:.3}",
        d.rel, d.delta1, d.rmse, s.pixel_accuracy, s.mean_iou
    );
    assert!(d.rel < REL_BOUND, "rel {}", d.rel);
    assert!(d.delta1 > DELTA1_BOUND, "δ1 {}", d.delta1);
    assert!(
        s.pixel_accuracy > PIXEL_BOUND,
        "pixel accuracy {}",
        s.pixel_accuracy
    );
}

/// Loose bounds, well inside what the shipped network measures on the held-out set.
const REL_BOUND: f64 = 0.5;
const DELTA1_BOUND: f64 = 0.3;
const PIXEL_BOUND: f64 = 0.5;
