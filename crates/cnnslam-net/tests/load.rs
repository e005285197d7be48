//! What is wrong with a network or its card is said when it is loaded, naming the file.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use std::path::Path;

use cnnslam_net::{shipped, OnnxNetwork};
use cnnslam_predict::model_card::ModelCard;
use prost::Message;
use tract_onnx::pb::ModelProto;

fn card() -> ModelCard {
    ModelCard::parse(shipped::CARD).expect("the shipped card parses")
}

#[test]
fn the_shipped_network_loads_and_gives_depth_and_labels_at_its_card_size() {
    let network = OnnxNetwork::shipped().expect("loads");
    let c = &network.card;
    let outputs = network
        .run(&vec![0.0; 3 * c.input.width * c.input.height])
        .expect("runs");
    assert_eq!(outputs[0].map_size(), Some((c.depth.height, c.depth.width)));
    assert_eq!(outputs[1].channels(), 4);
}

#[test]
fn a_card_with_another_input_size_fails_at_load() {
    let mut wrong = card();
    wrong.input.width = 256;
    let e = OnnxNetwork::from_bytes(wrong, shipped::ONNX, Path::new("models/net.onnx"))
        .expect_err("wrong input size");
    let message = e.to_string();
    assert!(message.contains("models/net.onnx"), "{message}");
    assert!(message.contains("256×240"), "{message}");
}

#[test]
fn a_card_with_another_output_size_fails_at_load() {
    let mut wrong = card();
    wrong.depth.width = 320;
    let e = OnnxNetwork::from_bytes(wrong, shipped::ONNX, Path::new("net.onnx"))
        .expect_err("wrong output size");
    assert!(e.to_string().contains("depth output"), "{e}");
    let mut wrong = card();
    if let Some(l) = wrong.labels.as_mut() {
        l.classes.push(255);
    }
    let e = OnnxNetwork::from_bytes(wrong, shipped::ONNX, Path::new("net.onnx"))
        .expect_err("wrong class count");
    assert!(e.to_string().contains("5 classes"), "{e}");
}

#[test]
fn an_unsupported_operator_fails_at_load() {
    let mut model = ModelProto::decode(shipped::ONNX).expect("protobuf");
    let graph = model.graph.as_mut().expect("graph");
    graph.node[0].op_type = "NoSuchOperator".into();
    let bytes = model.encode_to_vec();
    let e = OnnxNetwork::from_bytes(card(), &bytes, Path::new("custom.onnx"))
        .expect_err("unsupported operator");
    let message = e.to_string();
    assert!(message.contains("custom.onnx"), "{message}");
    assert!(message.contains("NoSuchOperator"), "{message}");
}

#[test]
fn a_missing_card_or_graph_names_the_file() {
    let tmp = tempfile::tempdir().expect("tmp");
    let onnx = tmp.path().join("net.onnx");
    std::fs::write(&onnx, shipped::ONNX).expect("write");
    let e = OnnxNetwork::open(&onnx).expect_err("no card");
    assert!(e.to_string().contains("net.toml"), "{e}");
    std::fs::write(
        tmp.path().join("net.toml"),
        shipped::CARD.replace("fcrn-small.onnx", "elsewhere.onnx"),
    )
    .expect("write");
    let e = OnnxNetwork::open(&onnx).expect_err("no graph");
    assert!(e.to_string().contains("elsewhere.onnx"), "{e}");
    std::fs::write(
        tmp.path().join("net.toml"),
        shipped::CARD.replace("fcrn-small.onnx", "net.onnx"),
    )
    .expect("write");
    let network = OnnxNetwork::open(&onnx).expect("card beside the graph");
    assert_eq!(network.name, "net.onnx");
}

/// A relative network's card (`kind = "affine-inverse"`, no focal length): its outputs reach
/// the keyframe as they are, marked for the mapping thread's alignment, and not clamped to
/// positive metres.
#[test]
fn an_affine_inverse_card_passes_the_values_on_for_alignment() {
    use cnnslam_core::{Frame, Intrinsics};
    use cnnslam_predict::{DepthPredictor, DepthValues};
    let metric = OnnxNetwork::shipped().expect("loads");
    let mut relative_card = card();
    relative_card.depth.kind = cnnslam_predict::model_card::DepthKind::AffineInverse;
    relative_card.depth.f_train = 0.0;
    let relative = OnnxNetwork::from_bytes(relative_card, shipped::ONNX, Path::new("net.onnx"))
        .expect("loads");
    let frame = Frame {
        index: 0,
        timestamp: 0.0,
        name: String::new(),
        rgb: image::RgbImage::from_fn(320, 240, |x, y| {
            image::Rgb([(x % 256) as u8, (y % 256) as u8, 90])
        }),
        depth: None,
        labels: None,
        world_from_camera: None,
    };
    let k = Intrinsics {
        fx: 240.0,
        fy: 240.0,
        cx: 160.0,
        cy: 120.0,
        width: 320,
        height: 240,
    };
    let m = metric.predict(&frame, &k).expect("metric");
    let r = relative.predict(&frame, &k).expect("relative");
    assert_eq!(m.values, DepthValues::Metric);
    assert_eq!(r.values, DepthValues::AffineInverse);
    // The shipped network gives positive metres, so the two agree value for value.
    assert_eq!(m.depth, r.depth);
}
