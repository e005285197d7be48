//! `cnnslam eval` from the command line: a finished run scored against its synthetic sequence
//! (trajectory, keyframe depth, raw predictions, labels), the reports, and bad input.

mod common;

use common::{cnnslam, manifest_dir, s};

use std::fs;
use std::path::Path;

use cnnslam_dataset::{depth_from_metres, open, trajectory_line, OpenOptions};
use image::Luma;

fn number(json: &str, pointer: &str) -> f64 {
    let v: serde_json::Value = serde_json::from_str(json).expect("json");
    v.pointer(pointer)
        .and_then(serde_json::Value::as_f64)
        .unwrap_or_else(|| panic!("no {pointer}"))
}

/// A run made from the ground truth with known errors: every pose moved 1 cm along x (an SE(3)
/// alignment cannot remove it only because it alternates in sign), keyframe depth ×1.05
/// (all accurate), raw predictions ×1.2 (none accurate), labels with the floor called wall.
#[test]
fn scores_a_run_against_its_dataset() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    let (ok, _, err) = cnnslam(&[
        "synth",
        "--preset",
        "office0",
        "--frames",
        "12",
        "--width",
        "64",
        "--height",
        "48",
        "--out",
        s(&data),
    ]);
    assert!(ok, "{err}");
    let run = tmp.path().join("run");
    fs::create_dir_all(run.join("keyframes")).expect("mkdir");
    let seq = open(&data, &OpenOptions::default()).expect("sequence");
    let mut trajectory = String::new();
    let (mut floor, mut total) = (0u64, 0u64);
    for i in 0..seq.len() {
        let f = seq.frame(i).expect("frame");
        let mut pose = f.world_from_camera.expect("pose");
        pose.translation.x += if i % 2 == 0 { 0.01 } else { -0.01 };
        trajectory += &format!("{}\n", trajectory_line(f.timestamp, &pose));
        if i % 4 == 0 {
            let depth = f.depth.expect("depth");
            let scaled = |k: f32| {
                image::ImageBuffer::from_fn(depth.width(), depth.height(), |x, y| {
                    Luma([depth.get_pixel(x, y).0[0] * k])
                })
            };
            let name = format!("{:.6}", f.timestamp);
            depth_from_metres(&scaled(1.05), 5000.0)
                .save(run.join(format!("keyframes/{name}_depth.png")))
                .expect("png");
            depth_from_metres(&scaled(1.2), 5000.0)
                .save(run.join(format!("keyframes/{name}_pred.png")))
                .expect("png");
            let mut labels = f.labels.expect("labels");
            for p in labels.pixels_mut() {
                total += 1;
                if p.0[0] == 0 {
                    floor += 1;
                    p.0[0] = 1;
                }
            }
            labels
                .save(run.join(format!("keyframes/{name}_labels.png")))
                .expect("png");
        }
    }
    fs::write(run.join("trajectory.txt"), trajectory).expect("write");
    let json = tmp.path().join("report.json");
    let md = tmp.path().join("report.md");
    let (ok, stdout, err) = cnnslam(&[
        "eval",
        "run",
        "--dataset",
        s(&data),
        "--run",
        s(&run),
        "--json",
        s(&json),
        "--markdown",
        s(&md),
    ]);
    assert!(ok, "{err}");
    let report = fs::read_to_string(&json).expect("json");
    assert_eq!(number(&report, "/ate/pairs"), 12.0);
    assert!(
        (number(&report, "/ate/translation_error_m/rmse") - 0.01).abs() < 2e-3,
        "{stdout}"
    );
    assert!((number(&report, "/depth/accurate_percent") - 100.0).abs() < 1e-9);
    assert!((number(&report, "/depth/rel") - 0.05).abs() < 1e-3);
    assert_eq!(number(&report, "/depth/images"), 3.0);
    assert!(number(&report, "/prediction_depth/accurate_percent") < 1e-9);
    assert!(
        (number(&report, "/prediction_depth/delta1") - 1.0).abs() < 1e-9,
        "×1.2 is within 1.25"
    );
    #[expect(clippy::cast_precision_loss)]
    let want = 1.0 - floor as f64 / total as f64;
    assert!(
        floor > 0 && (number(&report, "/segmentation/metrics/pixel_accuracy") - want).abs() < 1e-9
    );
    let markdown = fs::read_to_string(&md).expect("markdown");
    assert!(
        markdown.starts_with("# cnnslam evaluation") && markdown.contains("| rmse"),
        "{markdown}"
    );
    assert!(
        stdout.contains("Depth (final keyframes): 3 images") && stdout.contains("Segmentation"),
        "{stdout}"
    );
    // Reports are never overwritten.
    let (ok, _, err) = cnnslam(&[
        "eval",
        "run",
        "--dataset",
        s(&data),
        "--run",
        s(&run),
        "--json",
        s(&json),
    ]);
    assert!(!ok && err.contains("exists"), "{err}");
}

#[test]
fn bad_trajectories_get_clear_errors() {
    let tmp = tempfile::tempdir().expect("tmp");
    let write = |name: &str, text: &str| {
        let p = tmp.path().join(name);
        fs::write(&p, text).expect("write");
        p
    };
    let gt = write(
        "gt.txt",
        &(0..50)
            .map(|i| {
                format!(
                    "{} {} 0 0 0 0 0 1\n",
                    f64::from(i) * 0.1,
                    f64::from(i) * 0.01
                )
            })
            .collect::<String>(),
    );
    let eval = |est: &Path| cnnslam(&["eval", "trajectory", "--gt", s(&gt), "--est", s(est)]);

    let (ok, _, err) = eval(&write("empty.txt", "# nothing\n"));
    assert!(!ok && err.contains("empty.txt: no poses"), "{err}");
    let (ok, _, err) = eval(&write("two.txt", "0.0 0 0 0 0 0 0 1\n0.1 0 0 0 0 0 0 1\n"));
    assert!(
        !ok && err.contains("only 2 pose pairs matched within 0.02 s"),
        "{err}"
    );
    let (ok, _, err) = eval(&write(
        "nan.txt",
        "0.0 0 0 0 0 0 0 1\n0.1 inf 0 0 0 0 0 1\n",
    ));
    assert!(
        !ok && err.contains("nan.txt:2: expected a finite number, found `inf`"),
        "{err}"
    );
    let (ok, _, err) = eval(&write(
        "order.txt",
        "0.2 0 0 0 0 0 0 1\n0.1 0 0 0 0 0 0 1\n",
    ));
    assert!(
        !ok && err.contains("order.txt:2: timestamps out of order"),
        "{err}"
    );
    let (ok, _, err) = eval(&write("short.txt", "0.0 0 0 0\n"));
    assert!(
        !ok && err.contains("short.txt:1: expected 8 values"),
        "{err}"
    );
    let unnormalised: String = (0..10)
        .map(|i| {
            format!(
                "{} {} 0 0 0 0 0 2\n",
                f64::from(i) * 0.1,
                f64::from(i) * 0.01
            )
        })
        .collect();
    let (ok, stdout, err) = eval(&write("q.txt", &unnormalised));
    assert!(ok, "{err}");
    assert!(
        err.contains("warning: ") && err.contains("q.txt:1: quaternion norm 2.000000, normalised"),
        "{err}"
    );
    assert!(stdout.contains("ATE"), "{stdout}");
    let (ok, _, err) = cnnslam(&["eval", "trajectory", "--gt", s(&gt)]);
    assert!(!ok && err.contains("--est"), "{err}");
}

/// Plots are written as real PNGs of the documented sizes, and never over existing files.
#[test]
fn plots_are_written_and_never_overwrite() {
    let tmp = tempfile::tempdir().expect("tmp");
    let root = Path::new(&manifest_dir()).join("../..");
    let gt = root.join("configs/trajectories/freiburg1_xyz-groundtruth.txt");
    let est = root.join("tests/data/trajectories/freiburg1_xyz-ORB_kf_mono.txt");
    let plots = tmp.path().join("plots");
    let (ok, _, err) = cnnslam(&[
        "eval",
        "trajectory",
        "--gt",
        s(&gt),
        "--est",
        s(&est),
        "--align",
        "sim3",
        "--plots",
        s(&plots),
    ]);
    assert!(ok, "{err}");
    for (name, size) in [
        ("ate_trajectory.png", (800, 760)),
        ("ate_error.png", (900, 420)),
    ] {
        let img = image::open(plots.join(name)).expect("a PNG").to_rgb8();
        assert_eq!(img.dimensions(), size);
        let dark = img.pixels().filter(|p| p.0.iter().all(|&c| c < 80)).count();
        assert!(
            dark > 1000,
            "{name}: the plot has lines and text ({dark} dark pixels)"
        );
    }
    let (ok, _, err) = cnnslam(&[
        "eval",
        "trajectory",
        "--gt",
        s(&gt),
        "--est",
        s(&est),
        "--plots",
        s(&plots),
    ]);
    assert!(!ok && err.contains("ate_trajectory.png exists"), "{err}");
}
