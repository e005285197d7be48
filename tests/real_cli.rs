//! `cnnslam run` on real frames: the first 16 frames of TUM RGB-D fr1/rpy (`tests/data/real/`,
//! CC BY 4.0, attribution in its README), a fast hand-held rotation with motion blur and auto
//! exposure, lock-step. Before session 9 the tracker lost 11 of these 16 frames with the
//! Kinect's own depth (ATE 11.8 cm).

mod common;

use std::path::{Path, PathBuf};

use common::{cnnslam, json, manifest_dir, s};

fn clip() -> PathBuf {
    Path::new(&manifest_dir()).join("../../tests/data/real/rgbd_dataset_freiburg1_rpy_first16")
}

/// Runs the clip with `depth`: (failed frames, keyframes, ATE SE(3) m, rotation ATE deg).
fn run(depth: &str) -> (u64, usize, f64, f64) {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("run");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&clip()),
        "--out",
        s(&out),
        "--depth",
        depth,
        "--quiet",
    ]);
    assert!(ok, "{err}");
    let report = json(&out.join("run.json"));
    let number = |key: &str| {
        report[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} in run.json"))
    };
    let failures = report["tracking_failures"].as_u64().expect("failures");
    let keyframes = report["keyframes"].as_array().expect("keyframes").len();
    (
        failures,
        keyframes,
        number("ate_se3_rmse_m"),
        number("ate_rotation_rmse_deg"),
    )
}

/// With the Kinect's depth (the upper bound), each row tracked at its own pose (TUM's cameras
/// are read out over 25 ms; the frame's velocity that of the pose being estimated, each
/// keyframe's settled by the frame after it): measured 0 failed frames, 4 keyframes, ATE
/// 0.68 cm, rotation 0.88°. One pose per image gave 1.18 cm, 1.10°; rows moved at the motion
/// model's velocity (session 21) 3.73 cm, 3.57°.
#[test]
fn real_frames_track_with_their_own_depth() {
    let (failures, keyframes, ate, rotation) = run("gt");
    eprintln!(
        "gt: {failures} failed, {keyframes} keyframes, ATE {ate:.4} m, rotation {rotation:.2}°"
    );
    assert!(failures <= 1, "{failures} of 16 frames failed");
    assert!(
        keyframes >= 2,
        "the camera turns 30°: one keyframe cannot hold"
    );
    assert!(
        ate < 0.01 && rotation < 1.05,
        "ATE {ate} m, rotation {rotation}°"
    );
}

/// With the shipped network's depth: measured 0 failed frames, ATE 2.01 cm, rotation 2.48°
/// (one pose per image 1.69 cm, 1.97°: over these 16 frames the rows cost the network's depth
/// half a degree; over the clip's 300 they gain it 1.7°, docs/real-data.md).
#[test]
fn real_frames_track_with_the_networks_depth() {
    let (failures, _, ate, rotation) = run("cnn");
    eprintln!("cnn: {failures} failed, ATE {ate:.4} m, rotation {rotation:.2}°");
    assert!(failures <= 1, "{failures} of 16 frames failed");
    assert!(
        ate < 0.025 && rotation < 3.0,
        "ATE {ate} m, rotation {rotation}°"
    );
}

/// A copy of the clip under a name that names no TUM camera loses the fr1 calibration and its
/// undistortion: the run says so (and with the dataset's own name it does not).
#[test]
fn a_renamed_tum_folder_is_warned_about() {
    let tmp = tempfile::tempdir().expect("tmp");
    let copy = tmp.path().join("clip");
    for sub in ["rgb", "depth"] {
        std::fs::create_dir_all(copy.join(sub)).expect("dir");
        for entry in std::fs::read_dir(clip().join(sub)).expect("clip") {
            let entry = entry.expect("entry");
            std::fs::copy(entry.path(), copy.join(sub).join(entry.file_name())).expect("copy");
        }
    }
    for list in ["rgb.txt", "depth.txt", "groundtruth.txt"] {
        std::fs::copy(clip().join(list), copy.join(list)).expect("copy");
    }
    let warned = |dataset: &Path| {
        let out = tmp.path().join(format!(
            "run-{}",
            dataset.file_name().and_then(|n| n.to_str()).unwrap_or("x")
        ));
        let (ok, _, err) = cnnslam(&[
            "run",
            "--dataset",
            s(dataset),
            "--out",
            s(&out),
            "--depth",
            "gt",
            "--quiet",
            "--max-frames",
            "2",
        ]);
        assert!(ok, "{err}");
        err.contains("names no TUM camera")
    };
    assert!(warned(&copy));
    assert!(!warned(&clip()));
}
