//! The prediction readers fed random bytes and mutations of real fixtures (issue 23): model
//! cards, `prediction.toml`, depth as `.npy`, float TIFF and 16-bit PNG, class probabilities as
//! `.npy`. Every input must give a prediction or an error: no panic, no hang, no allocation
//! over the cap (`cnnslam-fuzz`). The long run:
//! `CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p cnnslam-predict --test fuzz -- --ignored`.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use std::path::Path;

use cnnslam_core::{Frame, Intrinsics};
use cnnslam_fuzz::{check, file, manifest_dir, mutations};
use cnnslam_predict::model_card::ModelCard;
use cnnslam_predict::{DepthPredictor, FilePredictor};
use npyz::WriterBuilder;

const W: u32 = 8;
const H: u32 = 6;

fn metres() -> Vec<f32> {
    (0..W * H).map(|i| 1.0 + (i % W) as f32 * 0.1).collect()
}

fn npy<T: npyz::AutoSerialize + Copy>(shape: &[u64], values: &[T]) -> Vec<u8> {
    let mut bytes = Vec::new();
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(&mut bytes)
        .begin_nd()
        .expect("npy header");
    w.extend(values.iter().copied()).expect("npy data");
    w.finish().expect("npy finish");
    bytes
}

fn tiff() -> Vec<u8> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    let mut enc = tiff::encoder::TiffEncoder::new(&mut bytes).expect("tiff encoder");
    enc.write_image::<tiff::encoder::colortype::Gray32Float>(W, H, &metres())
        .expect("tiff write");
    bytes.into_inner()
}

fn png16() -> Vec<u8> {
    let image = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(W, H, |x, _| {
        image::Luma([5000 + 100 * x as u16])
    });
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, image::ImageFormat::Png)
        .expect("png");
    bytes.into_inner()
}

/// Predicts frame `7` from a folder holding `files`.
fn predict(files: &[(&str, &[u8])]) {
    let dir = tempfile::tempdir().expect("tmp");
    for (name, bytes) in files {
        file(dir.path(), name, bytes);
    }
    let Ok(p) = FilePredictor::open(dir.path()) else {
        return;
    };
    let k = Intrinsics {
        fx: 6.0,
        fy: 6.0,
        cx: 3.5,
        cy: 2.5,
        width: W,
        height: H,
    };
    let frame = Frame {
        index: 0,
        timestamp: 7.0,
        name: "7".into(),
        rgb: image::RgbImage::new(W, H),
        depth: None,
        labels: None,
        world_from_camera: None,
    };
    let _ = p.predict(&frame, &k);
}

fn card(bytes: &[u8]) {
    let _ = ModelCard::parse(&String::from_utf8_lossy(bytes));
}

fn all() {
    let shipped = Path::new(&manifest_dir()).join("../../models/fcrn-small.toml");
    let shipped = std::fs::read(&shipped).expect("the shipped card");
    let settings = b"depth_scale = 5000\nf_train = 525.0\n".to_vec();
    let depth = npy(&[u64::from(H), u64::from(W)], &metres());
    let probs = npy(
        &[u64::from(H), u64::from(W), 4],
        &vec![0.25f32; (W * H * 4) as usize],
    );
    check("model card", mutations(shipped), |b| card(b));
    check("prediction.toml", mutations(settings), |b| {
        predict(&[("prediction.toml", b), ("7.png", &png16())]);
    });
    check("depth .npy", mutations(depth.clone()), |b| {
        predict(&[("7.npy", b)]);
    });
    check("depth TIFF", mutations(tiff()), |b| {
        predict(&[("7.tiff", b)])
    });
    check("depth PNG", mutations(png16()), |b| {
        predict(&[("7.png", b)])
    });
    check("class probabilities .npy", mutations(probs), |b| {
        predict(&[("7.npy", &depth), ("7_probs.npy", b)]);
    });
}

#[test]
fn prediction_readers_survive_random_and_mutated_input() {
    all();
}

/// `CNNSLAM_FUZZ_SECONDS` per parser.
#[test]
#[ignore = "long: CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p cnnslam-predict --test fuzz -- --ignored"]
fn prediction_readers_survive_a_long_run() {
    cnnslam_fuzz::require_long_run();
    all();
}
