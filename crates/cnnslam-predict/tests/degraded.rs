//! The degraded ground truth: seeded, its error model switches off to the truth, and with the
//! shipped constants its errors have a CNN's size.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use cnnslam_core::{DepthImage, Frame, Intrinsics, LabelImage};
use cnnslam_predict::{most_probable, DegradedConfig, DegradedGroundTruth, DepthPredictor};
use image::{Luma, RgbImage};

const W: u32 = 160;
const H: u32 = 120;

fn k() -> Intrinsics {
    Intrinsics {
        fx: 120.3,
        fy: 120.0,
        cx: 79.5,
        cy: 59.5,
        width: W,
        height: H,
    }
}

/// A slanted wall (2–3.6 m) with a box in front (1.2 m), labels to match.
fn frame(index: usize) -> Frame {
    let depth = DepthImage::from_fn(W, H, |x, y| {
        let boxed = (50..90).contains(&x) && (60..100).contains(&y);
        Luma([if boxed { 1.2 } else { 2.0 + 0.01 * x as f32 }])
    });
    let labels = LabelImage::from_fn(W, H, |x, y| {
        Luma([if (50..90).contains(&x) && (60..100).contains(&y) {
            2
        } else if y > 100 {
            0
        } else {
            1
        }])
    });
    Frame {
        index,
        timestamp: index as f64 / 30.0,
        name: index.to_string(),
        rgb: RgbImage::new(W, H),
        depth: Some(depth),
        labels: Some(labels),
        world_from_camera: None,
    }
}

fn shipped() -> DegradedConfig {
    // The values of configs/slam.toml's [degraded_gt].
    DegradedConfig {
        seed: 7,
        f_train: 518.8579,
        blur_sigma: 0.02,
        scale_field_sigma: 0.14,
        scale_field_cells: 6,
        scale_bias: 1.03,
        scale_jitter: 0.05,
        noise_sigma: 0.02,
        label_blur_sigma: 0.012,
        wrong_regions: 7,
        wrong_region_radius: 0.13,
    }
}

fn truth(f: &Frame) -> Vec<f32> {
    f.depth
        .as_ref()
        .expect("depth")
        .pixels()
        .map(|p| p.0[0])
        .collect()
}

#[test]
fn seeded_per_frame() {
    let p = DegradedGroundTruth { config: shipped() };
    let a = p.predict(&frame(3), &k()).expect("a");
    assert_eq!(a, p.predict(&frame(3), &k()).expect("again"));
    assert_ne!(a.depth, p.predict(&frame(4), &k()).expect("next").depth);
    let other = DegradedGroundTruth {
        config: DegradedConfig {
            seed: 8,
            ..shipped()
        },
    };
    assert_ne!(
        a.depth,
        other.predict(&frame(3), &k()).expect("seed 8").depth
    );
}

#[test]
fn without_errors_it_is_the_truth_at_the_training_focal_length() {
    let exact = DegradedGroundTruth {
        config: DegradedConfig {
            blur_sigma: 0.0,
            scale_field_sigma: 0.0,
            scale_bias: 1.0,
            scale_jitter: 0.0,
            noise_sigma: 0.0,
            label_blur_sigma: 0.0,
            wrong_regions: 0,
            ..shipped()
        },
    };
    let f = frame(0);
    let p = exact.predict(&f, &k()).expect("predict");
    // f_train is given at 640 px: 518.8579 / 4 at 160 px, and the depth comes out
    // f_train / f_cur times the truth (eq. 5.5 undoes it).
    assert!((p.f_train - 518.8579 / 4.0).abs() < 1e-9);
    let ratio = (p.f_train / k().fx) as f32;
    for (d, t) in p.depth.iter().zip(truth(&f)) {
        assert!((d / (t * ratio) - 1.0).abs() < 1e-4, "{d} vs {t}");
    }
    let labels = most_probable(p.classes.as_ref().expect("labels"));
    let expected: Vec<u8> = f
        .labels
        .as_ref()
        .expect("labels")
        .pixels()
        .map(|l| l.0[0])
        .collect();
    assert_eq!(labels, expected);
}

#[test]
fn the_shipped_errors_have_a_cnns_size() {
    let p = DegradedGroundTruth { config: shipped() };
    let (mut rel, mut delta1, mut n) = (0.0f64, 0usize, 0usize);
    let (mut right, mut pixels) = (0usize, 0usize);
    for i in 0..20 {
        let f = frame(i);
        let pred = p.predict(&f, &k()).expect("predict");
        let ratio = (pred.f_train / k().fx) as f32;
        for (d, t) in pred.depth.iter().zip(truth(&f)) {
            let d = d / ratio; // after eq. 5.5
            rel += f64::from((d - t).abs() / t);
            delta1 += usize::from((d / t).max(t / d) < 1.25);
            n += 1;
        }
        let labels = most_probable(pred.classes.as_ref().expect("labels"));
        for (l, t) in labels
            .iter()
            .zip(f.labels.as_ref().expect("labels").pixels())
        {
            right += usize::from(*l == t.0[0]);
            pixels += 1;
        }
    }
    let (rel, delta1) = (rel / n as f64, delta1 as f64 / n as f64);
    let accuracy = right as f64 / pixels as f64;
    eprintln!("rel {rel:.3}, δ1 {delta1:.3}, label accuracy {accuracy:.3}");
    assert!((0.08..0.2).contains(&rel), "rel {rel}");
    assert!((0.7..0.95).contains(&delta1), "δ1 {delta1}");
    assert!((0.6..0.97).contains(&accuracy), "labels {accuracy}");
}
