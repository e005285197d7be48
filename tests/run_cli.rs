//! `cnnslam run` end to end on short synthetic sequences: accuracy with ground-truth depth,
//! byte-identical deterministic runs, the keyframe graph, and clear errors for bad input.

mod common;

use common::{assert_same_run_files, cnnslam, json, s, synth_small as synth};

use std::fs;

/// `office1` (seed 1001), 90 frames at 320×240: every frame tracked, ATE under 1 cm.
#[test]
fn tracks_a_synthetic_sequence_within_a_centimetre() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth("office1", "90", &data);
    let out = tmp.path().join("run");
    let (ok, stdout, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&out),
        "--depth",
        "gt",
        "--quiet",
    ]);
    assert!(ok, "{err}");
    let report = json(&out.join("run.json"));
    let ate = report["ate_se3_rmse_m"].as_f64().expect("ate");
    eprintln!("{stdout}");
    assert!(ate < 0.01, "ATE {ate} m");
    assert_eq!(report["tracking_failures"].as_u64(), Some(0));
    assert_eq!(report["frames"].as_u64(), Some(90));
    let trajectory = fs::read_to_string(out.join("trajectory.txt")).expect("trajectory");
    assert_eq!(
        trajectory.lines().filter(|l| !l.starts_with('#')).count(),
        90
    );
    // The keyframe graph: each keyframe's parent is the one before it.
    let keyframes = report["keyframes"].as_array().expect("keyframes");
    assert!(
        keyframes.len() >= 2,
        "the camera moves far enough for new keyframes"
    );
    for (i, k) in keyframes.iter().enumerate() {
        assert_eq!(k["id"].as_u64(), Some(i as u64));
        assert_eq!(k["parent"].as_u64(), i.checked_sub(1).map(|p| p as u64));
    }
    let tracking = fs::read_to_string(out.join("tracking.txt")).expect("tracking.txt");
    assert_eq!(tracking.lines().filter(|l| !l.starts_with('#')).count(), 90);
    // The pose graph holds every keyframe with an edge to its parent; the first estimates are
    // kept beside the final trajectory, frame for frame.
    let graph = &report["graph"];
    assert_eq!(graph["keyframes"].as_u64(), Some(keyframes.len() as u64));
    assert!(
        graph["edges"].as_u64() >= Some(keyframes.len() as u64 - 1),
        "{graph}"
    );
    assert_eq!(report["tracking"]["lost_frames"].as_u64(), Some(0));
    let odometry = fs::read_to_string(out.join("trajectory_odometry.txt")).expect("odometry");
    assert_eq!(odometry.lines().filter(|l| !l.starts_with('#')).count(), 90);
    // Evaluating the run folder gives the same ATE.
    let (ok, stdout, err) = cnnslam(&["eval", "run", "--dataset", s(&data), "--run", s(&out)]);
    assert!(ok, "{err}");
    assert!(stdout.contains(&format!("rmse      {ate:.6}")), "{stdout}");
    // Without the graph: no graph in run.json, no second trajectory.
    let plain = tmp.path().join("plain");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&plain),
        "--depth",
        "gt",
        "--quiet",
        "--no-graph",
    ]);
    assert!(ok, "{err}");
    assert!(json(&plain.join("run.json")).get("graph").is_none());
    assert!(!plain.join("trajectory_odometry.txt").exists());
}

/// Lock-step is the default: a run with `--deterministic` and one without any mode flag write
/// the same bytes; `--free-running` is the mode that does not wait for mapping.
#[test]
fn deterministic_runs_are_byte_identical() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth("living1", "40", &data);
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    for (out, mode) in [
        (&a, Some("lock-step")),
        (&b, None),
        (&c, Some("free-running")),
    ] {
        let mut args = vec!["run", "--dataset", s(&data), "--out", s(out), "--quiet"];
        args.extend(["--depth", "gt"]);
        if let Some(mode) = mode {
            args.extend(["--mode", mode]);
        }
        let (ok, _, err) = cnnslam(&args);
        assert!(ok, "{err}");
    }
    assert_same_run_files(&a, &b);
    assert!(
        a.join("timings.json").is_file(),
        "wall-clock timings are kept apart in deterministic mode"
    );
    assert!(json(&a.join("run.json")).get("timings").is_none());
    let free = json(&c.join("run.json"));
    assert_eq!(free["mode"], "free-running");
    assert_eq!(json(&a.join("run.json"))["mode"], "lock-step");
    assert!(free["timings"]["refinements"].is_u64(), "{free}");
    assert!(!c.join("timings.json").exists());
}

#[test]
fn bad_input_is_refused_clearly() {
    let tmp = tempfile::tempdir().expect("tmp");
    // No ground-truth depth: an image folder.
    let folder = tmp.path().join("images");
    fs::create_dir_all(&folder).expect("mkdir");
    image::RgbImage::new(32, 24)
        .save(folder.join("0.png"))
        .expect("png");
    fs::write(
        folder.join("calibration.yaml"),
        "fx: 30\nfy: 30\ncx: 15.5\ncy: 11.5\nwidth: 32\nheight: 24\n",
    )
    .expect("w");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&folder),
        "--out",
        s(&tmp.path().join("r1")),
        "--depth",
        "gt",
        "--quiet",
    ]);
    assert!(
        !ok && err.contains("needs ground-truth depth") && err.contains("images"),
        "{err}"
    );
    // An unknown depth source.
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&folder),
        "--out",
        s(&tmp.path().join("r0")),
        "--depth",
        "cnn2",
    ]);
    assert!(
        !ok && err
            .contains("expected gt, degraded-gt, cnn, onnx:MODEL.onnx, files:DIR or affine:SOURCE"),
        "{err}"
    );
    // An output folder with files in it.
    let used = tmp.path().join("used");
    fs::create_dir_all(&used).expect("mkdir");
    fs::write(used.join("keep.txt"), "mine").expect("w");
    let (ok, _, err) = cnnslam(&["run", "--dataset", s(&folder), "--out", s(&used), "--quiet"]);
    assert!(!ok && err.contains("not empty"), "{err}");
    assert_eq!(
        fs::read_to_string(used.join("keep.txt")).expect("kept"),
        "mine"
    );
    // A bad config key names the file.
    let cfg = tmp.path().join("bad.toml");
    fs::write(&cfg, "[tracker]\nlevels = 3\n").expect("w");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&folder),
        "--out",
        s(&tmp.path().join("r2")),
        "--config",
        s(&cfg),
    ]);
    assert!(
        !ok && err.contains("bad.toml") && err.contains("levels"),
        "{err}"
    );
}
