//! The shipped network per keyframe (`cargo bench -p cnnslam-net`; another one with `cargo
//! bench -p cnnslam-net -- NET.onnx`, its card beside it): the graph alone at its input size,
//! and the whole prediction of a 640×480 keyframe (resize, normalise, run, metres, softmax,
//! bilinear upsampling of depth and the four class planes). tract runs on one core.
//! Goal (issue 6): ≤ 60 ms per keyframe at the network's input size.

use std::time::Instant;

use cnnslam_core::Frame;
use cnnslam_net::OnnxNetwork;
use cnnslam_predict::DepthPredictor;
use cnnslam_synth::{preset, Synthesizer};

fn main() {
    // Cargo hands a bench `--bench`; a path is the network to measure.
    let chosen = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let network = match &chosen {
        Some(path) => OnnxNetwork::open(std::path::Path::new(path)).unwrap_or_else(|e| {
            eprintln!("error: {e}");
            std::process::exit(1)
        }),
        None => OnnxNetwork::shipped().expect("the shipped network loads"),
    };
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
    let input_ms = median(&mut || {
        std::hint::black_box(cnnslam_net::network_input(&network.card, &frame.rgb));
    });
    let graph_ms = median(&mut || {
        std::hint::black_box(network.run(&input).expect("runs"));
    });
    let predict_ms = median(&mut || {
        std::hint::black_box(network.predict(&frame, &k).expect("predicts"));
    });
    let c = &network.card.input;
    println!(
        "{} network ({}): input (resize, normalise) {input_ms:.1} ms, graph at {}x{} {graph_ms:.1} ms, whole 640x480 keyframe prediction {predict_ms:.1} ms (median of {rounds})",
        if chosen.is_some() { "chosen" } else { "shipped" },
        network.name,
        c.width,
        c.height
    );
}
