//! The shipped network per keyframe (`cargo bench -p cnnslam-net`): the graph alone at its input
//! size, and the whole prediction of a 640×480 keyframe (resize, normalise, run, metres,
//! softmax, bilinear upsampling of depth and the four class planes). tract runs on one core.
//! Goal (issue 6): ≤ 60 ms per keyframe at the network's input size.

use std::time::Instant;

use cnnslam_core::Frame;
use cnnslam_net::OnnxNetwork;
use cnnslam_predict::DepthPredictor;
use cnnslam_synth::{preset, Synthesizer};

fn main() {
    let network = OnnxNetwork::shipped().expect("the shipped network loads");
    let mut config = preset("office0").expect("preset");
    config.frames = 1;
    let synth = Synthesizer::new(config, None).expect("room");
    let frame = Frame {
        index: 0,
        timestamp: 0.0,
        name: String::new(),
        rgb: synth.render_frame(0).rgb,
        depth: None,
        labels: None,
        world_from_camera: None,
    };
    let k = synth.intrinsics();
    let input = cnnslam_net::network_input(&network.card, &frame.rgb);
    let rounds = 20;
    // One warm-up run each, then the median of `rounds`.
    let median = |f: &mut dyn FnMut()| {
        f();
        let mut times: Vec<f64> = (0..rounds)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        times[rounds / 2]
    };
    let graph_ms = median(&mut || {
        std::hint::black_box(network.run(&input).expect("runs"));
    });
    let predict_ms = median(&mut || {
        std::hint::black_box(network.predict(&frame, &k).expect("predicts"));
    });
    let c = &network.card.input;
    println!(
        "shipped network ({}): graph at {}x{} {graph_ms:.1} ms, whole 640x480 keyframe prediction {predict_ms:.1} ms (median of {rounds})",
        network.name, c.width, c.height
    );
}
