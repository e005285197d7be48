//! The exported ONNX graph, run by tract (as the SLAM binary runs it), computes what burn
//! computes: same input, outputs within 1e-4; and its weights, read back into burn
//! (`--resume NET.onnx`), are the network's.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use burn::prelude::*;
use cnnslam_net::OnnxNetwork;
use cnnslam_predict::model_card::ModelCard;
use cnnslam_train::checkpoint;
use cnnslam_train::evaluate::inference_forward;
use cnnslam_train::export::{model_card, onnx_graph};
use cnnslam_train::model::{EncoderKind, Fcrn, FcrnConfig, TrainedNetwork};
use cnnslam_train::train::{Batch, Trainer, Weights};

/// Deterministic pseudo-random values in −2..2.
fn values(n: usize, seed: u32) -> Vec<f32> {
    (0..n)
        .map(|i| {
            let x = (i as u32)
                .wrapping_mul(2_654_435_761)
                .wrapping_add(seed.wrapping_mul(40_503));
            (x >> 8) as f32 / (1u32 << 24) as f32 * 4.0 - 2.0
        })
        .collect()
}

/// A network of `config` after two training steps, so that batch norm's running statistics
/// are not the initial ones.
fn trained_network(config: &FcrnConfig) -> Fcrn {
    let device = Device::flex().autodiff();
    device.seed(3);
    let weights = Weights {
        depth: 1.0,
        classes: 0.5,
        gradient: 0.0,
    };
    let mut trainer = Trainer::new(config.init(&device), weights);
    let batch = Batch {
        images: Tensor::from_data(
            TensorData::new(values(2 * 3 * 64 * 64, 1), [2, 3, 64, 64]),
            &device,
        ),
        depth: Tensor::from_data(
            TensorData::new(
                values(2 * 32 * 32, 2)
                    .iter()
                    .map(|v| v.abs() + 0.5)
                    .collect(),
                [2, 1, 32, 32],
            ),
            &device,
        ),
        valid: Tensor::ones([2, 1, 32, 32], &device),
        labels: Tensor::from_data(
            TensorData::new(
                (0..2 * 32 * 32).map(|i| (i % 4) as i64).collect(),
                [2, 32, 32],
            ),
            &device,
        ),
        label_weight: Tensor::ones([2, 32, 32], &device),
    };
    for _ in 0..2 {
        trainer.step(&batch, 1e-2);
    }
    trainer.model.valid()
}

/// Small networks with each encoder.
fn configs() -> [FcrnConfig; 2] {
    [EncoderKind::Resnet, EncoderKind::EfficientLite0].map(|encoder| {
        FcrnConfig::new()
            .with_encoder(encoder)
            .with_base_channels(8)
    })
}

#[test]
fn tract_runs_the_exported_graph_as_burn_runs_the_network() {
    for config in configs() {
        tract_runs_as_burn(config);
    }
}

fn tract_runs_as_burn(config: FcrnConfig) {
    let (w, h) = (64, 48); // 48 is not a multiple of 32: the graph pads and crops
    let model = trained_network(&config);

    // burn's outputs first: exporting moves the model to the capture device.
    let input = values(3 * w * h, 9);
    let image = Tensor::<4>::from_data(
        TensorData::new(input.clone(), [1, 3, h, w]),
        &Device::flex(),
    );
    let (depth, logits) = inference_forward(&model, image);

    let trained = TrainedNetwork {
        network: config.clone(),
        f_train: 50.0,
        width: w,
        height: h,
    };
    let graph = onnx_graph(model, w, h).expect("export");
    let card = ModelCard::parse(&model_card(&trained, "net.onnx", "test")).expect("card");
    let network = OnnxNetwork::from_bytes(card, &graph, std::path::Path::new("net.onnx"))
        .expect("tract loads the graph");
    let outputs = network.run(&input).expect("tract runs");
    for (k, (name, burn)) in [("depth", depth), ("logits", logits)]
        .into_iter()
        .enumerate()
    {
        assert_eq!(outputs[k].shape, burn.dims().to_vec(), "{name} shape");
        let burn = burn.into_data().try_to_vec::<f32>().expect("f32");
        let largest = burn
            .iter()
            .zip(&outputs[k].values)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        let scale = burn.iter().map(|v| v.abs()).fold(0.0f32, f32::max);
        eprintln!(
            "{:?} {name}: largest difference {largest:e} (values up to {scale})",
            config.encoder
        );
        assert!(scale > 1e-3, "{name}: the network gives something");
        assert!(
            largest <= 1e-4,
            "{name}: tract and burn differ by {largest}"
        );
    }
}

#[test]
fn an_exported_graph_gives_its_weights_back_to_training() {
    for config in configs() {
        gives_its_weights_back(&config);
    }
}

fn gives_its_weights_back(config: &FcrnConfig) {
    let (w, h) = (64, 64);
    let model = trained_network(config);
    let input = values(3 * w * h, 5);
    let image = || {
        Tensor::<4>::from_data(
            TensorData::new(input.clone(), [1, 3, h, w]),
            &Device::flex(),
        )
    };
    let (depth, logits) = inference_forward(&model, image());
    let folder = tempfile::tempdir().expect("temporary folder");
    let path = folder.path().join("net.onnx");
    std::fs::write(&path, onnx_graph(model, w, h).expect("export")).expect("write the graph");

    let mut fresh = config.init(&Device::flex());
    checkpoint::load(&mut fresh, &path).expect("the graph's weights load");
    let (depth_again, logits_again) = inference_forward(&fresh, image());
    for (name, a, b) in [
        ("depth", depth, depth_again),
        ("logits", logits, logits_again),
    ] {
        let a = a.into_data().try_to_vec::<f32>().expect("f32");
        let b = b.into_data().try_to_vec::<f32>().expect("f32");
        let largest = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max);
        assert!(
            largest <= 1e-6,
            "{name}: the reloaded network differs by {largest}"
        );
    }

    // A network of another width is refused, naming the file.
    let mut wider = config.clone().with_base_channels(16).init(&Device::flex());
    let error = checkpoint::load(&mut wider, &path).expect_err("another width");
    assert!(
        error.contains("net.onnx") && error.contains("not a checkpoint of this network"),
        "{error}"
    );
    // So is a file that is no ONNX graph.
    std::fs::write(&path, b"not protobuf at all").expect("write");
    let error = checkpoint::load(&mut fresh, &path).expect_err("garbage");
    assert!(error.contains("net.onnx"), "{error}");
}

#[test]
fn the_shipped_graph_from_before_the_encoder_choice_loads_into_training() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/fcrn-small.onnx");
    let mut net = FcrnConfig::new().init(&Device::flex());
    checkpoint::load(&mut net, &path).expect("every weight of the shipped network");
    let mut lite = FcrnConfig::new()
        .with_encoder(EncoderKind::EfficientLite0)
        .init(&Device::flex());
    let error = checkpoint::load(&mut lite, &path).expect_err("another encoder");
    assert!(error.contains("fcrn-small.onnx"), "{error}");
}

#[test]
fn cnnslam_export_writes_a_graph_and_card_at_the_size_asked_for() {
    let folder = tempfile::tempdir().expect("temporary folder");
    let run = folder.path().join("run");
    std::fs::create_dir(&run).expect("run folder");
    let config = FcrnConfig::new().with_base_channels(8);
    let trained = TrainedNetwork {
        network: config.clone(),
        f_train: 50.0,
        width: 64,
        height: 48,
    };
    trained
        .save(run.join("network.json"))
        .expect("network.json");
    let checkpoint = run.join("model-epoch-001.bpk");
    checkpoint::save(&config.init(&Device::flex()), &checkpoint).expect("checkpoint");
    let export = |out: &std::path::Path, size: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_cnnslam-export"))
            .arg("--checkpoint")
            .arg(&checkpoint)
            .arg("--out")
            .arg(out)
            .args(size)
            .output()
            .expect("runs cnnslam-export");
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    for (name, size, (w, h)) in [
        ("default.onnx", &[][..], (64, 48)),
        (
            "smaller.onnx",
            &["--width", "32", "--height", "24"][..],
            (32, 24),
        ),
    ] {
        let out = folder.path().join(name);
        let (ok, err) = export(&out, size);
        assert!(ok, "{err}");
        let network = OnnxNetwork::open(&out).expect("tract opens the export");
        let card = &network.card;
        assert_eq!((card.input.width, card.input.height), (w, h));
        assert_eq!((card.depth.width, card.depth.height), (w / 2, h / 2));
        assert!(
            (card.depth.f_train - 50.0).abs() < 1e-9,
            "f_train stays the training focal"
        );
        let outputs = network.run(&values(3 * w * h, 4)).expect("runs");
        assert_eq!(outputs[0].shape, vec![1, 1, h / 2, w / 2]);
        // Nothing is overwritten.
        let (ok, err) = export(&out, size);
        assert!(!ok && err.contains("exists"), "{err}");
    }
    let (ok, err) = export(
        &folder.path().join("odd.onnx"),
        &["--width", "33", "--height", "24"],
    );
    assert!(!ok && err.contains("even"), "{err}");
    assert!(!folder.path().join("odd.onnx").exists());
}
