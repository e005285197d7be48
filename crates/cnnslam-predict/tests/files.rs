//! The `files` predictor reads every format it claims, and says clearly what is wrong.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use std::path::Path;

use cnnslam_core::{Frame, Intrinsics};
use cnnslam_predict::{DepthPredictor, FilePredictor};
use image::{GrayImage, ImageBuffer, Luma, RgbImage};
use npyz::WriterBuilder;

const W: usize = 8;
const H: usize = 6;

fn k() -> Intrinsics {
    Intrinsics {
        fx: 500.0,
        fy: 500.0,
        cx: 3.5,
        cy: 2.5,
        width: 8,
        height: 6,
    }
}

fn frame(name: &str, timestamp: f64) -> Frame {
    Frame {
        index: 3,
        timestamp,
        name: name.into(),
        rgb: RgbImage::new(8, 6),
        depth: None,
        labels: None,
        world_from_camera: None,
    }
}

/// Depth 1 m + x/10 + y/100 at pixel (x, y).
fn truth(x: usize, y: usize) -> f32 {
    1.0 + x as f32 * 0.1 + y as f32 * 0.01
}

fn write_npy<T: npyz::AutoSerialize + Copy>(path: &Path, shape: &[u64], values: &[T]) {
    let file = std::fs::File::create(path).expect("create");
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(std::io::BufWriter::new(file))
        .begin_nd()
        .expect("npy header");
    w.extend(values.iter().copied()).expect("npy data");
    w.finish().expect("npy finish");
}

fn write_png16(path: &Path, w: usize, h: usize, f: impl Fn(usize, usize) -> u16) {
    ImageBuffer::<Luma<u16>, Vec<u16>>::from_fn(w as u32, h as u32, |x, y| {
        Luma([f(x as usize, y as usize)])
    })
    .save(path)
    .expect("png");
}

fn assert_depth(p: &[f32]) {
    for y in 0..H {
        for x in 0..W {
            let v = p[y * W + x];
            assert!((v - truth(x, y)).abs() < 2e-4, "({x}, {y}): {v}");
        }
    }
}

#[test]
fn every_format_by_name_and_by_timestamp() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    // 16-bit PNG named like the colour image, TUM scale.
    write_png16(&d.join("1305031102.175304.png"), W, H, |x, y| {
        (truth(x, y) * 5000.0).round() as u16
    });
    // float32 .npy with a _depth suffix, named by an index (ICL-NUIM names).
    let metres: Vec<f32> = (0..W * H).map(|i| truth(i % W, i / W)).collect();
    write_npy(&d.join("7_depth.npy"), &[H as u64, W as u64], &metres);
    // float64 .npy, H×W×1.
    let metres64: Vec<f64> = metres.iter().map(|&v| f64::from(v)).collect();
    write_npy(&d.join("8.npy"), &[H as u64, W as u64, 1], &metres64);
    // uint16 .npy with the scale.
    let raw: Vec<u16> = metres
        .iter()
        .map(|&v| (v * 5000.0).round() as u16)
        .collect();
    write_npy(&d.join("9.npy"), &[H as u64, W as u64], &raw);
    // 32-bit float TIFF.
    {
        let file = std::fs::File::create(d.join("10.tiff")).expect("tiff");
        let mut enc = tiff::encoder::TiffEncoder::new(file).expect("tiff encoder");
        enc.write_image::<tiff::encoder::colortype::Gray32Float>(W as u32, H as u32, &metres)
            .expect("tiff write");
    }
    // Half resolution: upsampled to the frame.
    write_png16(&d.join("11.png"), W / 2, H / 2, |_, _| 10000);
    // Labels and probabilities beside two of them.
    GrayImage::from_fn(8, 6, |x, _| Luma([if x < 4 { 0 } else { 2 }]))
        .save(d.join("7_labels.png"))
        .expect("labels");
    let mut probs = vec![0.0f32; W * H * 4];
    for i in 0..W * H {
        probs[i * 4 + 3] = 0.9;
        probs[i * 4 + 1] = 0.1;
    }
    write_npy(&d.join("8_probs.npy"), &[H as u64, W as u64, 4], &probs);

    let p = FilePredictor::open(d).expect("open");
    let k = k();
    // By name, then by timestamp when the name differs (the stamp within 0.5 ms).
    assert_depth(
        &p.predict(&frame("1305031102.175304", 0.0), &k)
            .expect("png")
            .depth,
    );
    assert_depth(
        &p.predict(&frame("other", 1305031102.1755), &k)
            .expect("by stamp")
            .depth,
    );
    let npy = p.predict(&frame("7", 7.0), &k).expect("npy");
    assert_depth(&npy.depth);
    let labels = npy.classes.expect("labels");
    assert_eq!(labels[0], [1.0, 0.0, 0.0, 0.0]);
    assert_eq!(labels[7], [0.0, 0.0, 1.0, 0.0]);
    let npy64 = p.predict(&frame("8", 8.0), &k).expect("npy f64");
    assert_depth(&npy64.depth);
    assert_eq!(npy64.classes.expect("probs")[5], [0.0, 0.1, 0.0, 0.9]);
    assert_depth(&p.predict(&frame("9", 9.0), &k).expect("npy u16").depth);
    assert_depth(&p.predict(&frame("10", 10.0), &k).expect("tiff").depth);
    let half = p.predict(&frame("11", 11.0), &k).expect("half size");
    assert!(half.depth.iter().all(|&v| (v - 2.0).abs() < 1e-6));
    // No prediction.toml: f_train is this camera's, so eq. 5.5 changes nothing.
    assert_eq!(half.f_train, 500.0);
}

#[test]
fn settings_scale_and_focal_length() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    std::fs::write(
        d.join("prediction.toml"),
        "depth_scale = 1000\nf_train = 518.86\n",
    )
    .expect("toml");
    write_png16(&d.join("0.png"), W, H, |_, _| 1500);
    let p = FilePredictor::open(d).expect("open");
    let pred = p.predict(&frame("0", 0.0), &k()).expect("png");
    assert!(pred.depth.iter().all(|&v| (v - 1.5).abs() < 1e-6));
    assert_eq!(pred.f_train, 518.86);
}

fn error(dir: &Path, name: &str) -> String {
    match FilePredictor::open(dir) {
        Err(e) => e.to_string(),
        Ok(p) => p
            .predict(&frame(name, 1000.0), &k())
            .expect_err("must fail")
            .to_string(),
    }
}

#[test]
fn clear_errors_for_missing_and_mismatched_files() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let e = error(d, "42");
    assert!(
        e.contains("no prediction for frame 3 ('42'") && e.contains("42.png"),
        "{e}"
    );
    // Wrong aspect ratio.
    write_png16(&d.join("1.png"), 5, 5, |_, _| 1);
    let e = error(d, "1");
    assert!(
        e.contains("1.png") && e.contains("5×5") && e.contains("aspect"),
        "{e}"
    );
    // 8-bit PNG as depth.
    GrayImage::new(8, 6).save(d.join("2.png")).expect("png");
    let e = error(d, "2");
    assert!(e.contains("2.png") && e.contains("16-bit"), "{e}");
    // An integer dtype the reader does not take.
    write_npy(&d.join("3.npy"), &[6, 8], &[1i32; 48]);
    let e = error(d, "3");
    assert!(e.contains("3.npy") && e.contains("dtype"), "{e}");
    // Probabilities with the wrong channel count.
    write_npy(&d.join("4.npy"), &[6, 8], &[1.0f32; 48]);
    write_npy(&d.join("4_probs.npy"), &[6, 8, 3], &[0.3f32; 144]);
    let e = error(d, "4");
    assert!(e.contains("4_probs.npy") && e.contains("3 channels"), "{e}");
    // Not a .npy at all.
    std::fs::write(d.join("5.npy"), b"hello").expect("junk");
    let e = error(d, "5");
    assert!(e.contains("5.npy") && e.contains("NumPy"), "{e}");
    // A bad settings file.
    std::fs::write(d.join("prediction.toml"), "depth_scale = -1\n").expect("toml");
    let e = error(d, "1");
    assert!(
        e.contains("prediction.toml") && e.contains("positive"),
        "{e}"
    );
    std::fs::write(d.join("prediction.toml"), "depth_sclae = 1\n").expect("toml");
    let e = error(d, "1");
    assert!(
        e.contains("prediction.toml") && e.contains("depth_sclae"),
        "{e}"
    );
    // A folder that does not exist.
    let e = error(&d.join("nope"), "1");
    assert!(e.contains("nope") && e.contains("cannot read"), "{e}");
}

/// NaN, infinite, zero and negative depths are pixels without a prediction (ROS's REP 118
/// marks missing readings with NaN), not errors and not depths.
#[test]
fn non_finite_and_non_positive_depths_are_pixels_without_a_prediction() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path();
    let mut metres: Vec<f32> = (0..H * W).map(|i| truth(i % W, i / W)).collect();
    metres[3] = f32::NAN;
    metres[4] = f32::INFINITY;
    metres[5] = 0.0;
    metres[6] = -2.0;
    write_npy(&d.join("7.npy"), &[H as u64, W as u64], &metres);
    let p = FilePredictor::open(d).expect("open");
    let depth = p.predict(&frame("7", 7.0), &k()).expect("npy").depth;
    assert_eq!(depth[3..=6], [0.0; 4], "{:?}", &depth[..8]);
    assert!((depth[7] - truth(7, 0)).abs() < 1e-6);
}
