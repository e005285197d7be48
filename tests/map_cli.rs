//! The global semantic map end to end (issue 20): fused keyframe labels beat the raw
//! predictions of the same keyframes, `map.ply` is written and scored against the truth,
//! `cnnslam map` writes it again with other settings, and bad input is a clear error.

mod common;

use common::{cnnslam, eval_json as eval, files, json, s, synth_small as synth};

use std::fs;
use std::path::Path;

use cnnslam_dataset::read_ply;

#[test]
fn fused_labels_beat_the_predictions_and_the_map_is_written_and_scored() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth("office1", "60", &data);
    let run = tmp.path().join("run");
    let (ok, out, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&run),
        "--depth",
        "degraded-gt",
        "--quiet",
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("map: "), "{out}");
    let report = json(&run.join("run.json"));
    let keyframes = report["keyframes"].as_array().expect("keyframes").len();
    let kf = run.join("keyframes");
    for suffix in [
        "_labels.png",
        "_labels_pred.png",
        "_evidence.png",
        "_oldest.png",
        "_rgb.jpg",
    ] {
        assert_eq!(files(&kf, suffix).len(), keyframes, "{suffix}");
    }

    // The labels fused over keyframes are better than each keyframe's own prediction.
    let e = eval(&data, &run);
    let metric = |which: &str, m: &str| e[which]["metrics"][m].as_f64().expect(m);
    let (fused, raw) = (
        metric("segmentation", "pixel_accuracy"),
        metric("prediction_segmentation", "pixel_accuracy"),
    );
    let (fused_iou, raw_iou) = (
        metric("segmentation", "mean_iou"),
        metric("prediction_segmentation", "mean_iou"),
    );
    eprintln!("pixel accuracy fused {fused:.3} raw {raw:.3}; mean IoU fused {fused_iou:.3} raw {raw_iou:.3}");
    assert!(fused > raw + 0.02, "{fused} vs {raw}");
    assert!(fused_iou > raw_iou + 0.02, "{fused_iou} vs {raw_iou}");

    // The map file: what run.json says, labelled, near the true surfaces.
    let map = read_ply(&run.join("map.ply")).expect("map.ply");
    assert_eq!(
        Some(map.len() as u64),
        report["map"]["points"].as_u64(),
        "run.json's map"
    );
    assert!(map.len() > 5_000, "{} points", map.len());
    // A standard reader (plyfile, in the test's own venv) sees the same vertices, and the
    // points per class that run.json reports.
    let python = common::python_with(
        "ply-venv",
        &["plyfile==1.1.5"],
        "plyfile",
        "CNNSLAM_PLY_PYTHON",
    );
    let ply = common::python_summary(&python, "ply_summary.py", &run.join("map.ply"));
    assert_eq!(ply["format"], "format binary_little_endian 1.0");
    assert_eq!(ply["vertices"], report["map"]["points"], "{ply}");
    let names: Vec<&str> = ply["properties"]
        .as_array()
        .expect("properties")
        .iter()
        .filter_map(|p| p[0].as_str())
        .collect();
    assert_eq!(
        names,
        ["x", "y", "z", "red", "green", "blue", "label", "confidence"]
    );
    for (class, count) in report["map"]["class_points"]
        .as_array()
        .expect("class points")
        .iter()
        .enumerate()
    {
        let read = ply["labels"][class.to_string()].as_u64().unwrap_or(0);
        assert_eq!(Some(read), count.as_u64(), "class {class}: {ply}");
    }
    let labels = map.labels.as_ref().expect("a labelled map");
    assert!(labels
        .iter()
        .all(|&(c, p)| c < 4 && (0.25..=1.0).contains(&p)));
    let m = &e["map"];
    eprintln!("map: {m}");
    assert!(m["median_error_m"].as_f64() < Some(0.1), "{m}");
    assert!(
        m["label_accuracy_percent"].as_f64() > Some(100.0 * raw),
        "{m}"
    );
    assert!(m["completeness_percent"].as_f64() > Some(10.0), "{m}");
    // Seen from the other keyframe, the points' labels are mostly right too (with the two
    // keyframes' poses swapped: 13 % of 256 points).
    assert!(m["other_view_labels"].as_u64() > Some(1000), "{m}");
    assert!(
        m["other_view_label_accuracy_percent"].as_f64() > Some(75.0),
        "{m}"
    );

    // Written again without SLAM: every point, class colours; never over an existing file.
    let every = tmp.path().join("every.ply");
    let map_args = |out: &Path, extra: &[&str]| {
        let mut a = vec!["map", "--run", s(&run), "--out", s(out)];
        a.extend_from_slice(extra);
        cnnslam(&a)
    };
    let (ok, _, err) = map_args(&every, &["--voxel", "0", "--colour", "class"]);
    assert!(ok, "{err}");
    let all = read_ply(&every).expect("every.ply");
    assert!(all.len() > map.len(), "{} vs {}", all.len(), map.len());
    let wall = cnnslam_core::SemanticClass::Wall;
    assert!(all
        .colours
        .iter()
        .zip(all.labels.as_ref().expect("labels"))
        .all(|(c, &(l, _))| l != wall.id() || *c == wall.color()));
    let before = fs::read(&every).expect("read");
    let (ok, _, err) = map_args(&every, &[]);
    assert!(!ok && err.contains("--force"), "{err}");
    assert_eq!(
        fs::read(&every).expect("read"),
        before,
        "nothing overwritten"
    );
    let (ok, _, _) = map_args(&every, &["--force", "--min-confidence", "0.9"]);
    assert!(ok);
    assert!(read_ply(&every).expect("read").len() < map.len());
    let (ok, _, err) = map_args(&tmp.path().join("x.ply"), &["--min-confidence", "2"]);
    assert!(!ok && err.contains("--min-confidence"), "{err}");
    let (ok, _, err) = map_args(&tmp.path().join("x.ply"), &["--voxel", "-0.01"]);
    assert!(!ok && err.contains("--voxel"), "{err}");
    // A bad --map-voxel stops `run` before it starts, not after the whole sequence.
    let bad = tmp.path().join("bad");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&bad),
        "--map-voxel",
        "-1",
    ]);
    assert!(!ok && err.contains("--map-voxel"), "{err}");
    assert!(!bad.exists());

    // A damaged run folder: the file at fault is named.
    fs::write(kf.join("index.json"), "{\"camera\": 3}").expect("write");
    let (ok, _, err) = map_args(&tmp.path().join("y.ply"), &[]);
    assert!(!ok && err.contains("index.json"), "{err}");
}
