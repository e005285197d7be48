//! Keyframe depth end to end (issue 5): fused and refined keyframes beat the raw predictions,
//! the baselines and the ablation run, every keyframe's maps are written, deterministic runs
//! are byte-identical, and precomputed predictions are read from files.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

mod common;

use common::{
    assert_same_run_files, cnnslam, eval_json as scores, files, json, s, synth_small as synth,
};

use std::fs;
use std::path::Path;

fn run(data: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "run",
        "--dataset",
        s(data),
        "--out",
        s(out),
        "--mode",
        "lock-step",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let (ok, _, err) = cnnslam(&args);
    assert!(ok, "{err}");
    json(&out.join("run.json"))
}

/// The 16-bit values of a depth PNG.
fn units(path: &Path) -> Vec<u16> {
    match image::open(path).expect("png") {
        image::DynamicImage::ImageLuma16(d) => d.into_raw(),
        _ => panic!("{}: not 16-bit", path.display()),
    }
}

#[test]
fn refined_keyframes_beat_the_predictions_and_runs_repeat_exactly() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth("office1", "60", &data);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let report = run(&data, &a, &["--depth", "degraded-gt"]);
    let depths = report["keyframe_depths"]
        .as_array()
        .expect("keyframe depths");
    let keyframes = report["keyframes"].as_array().expect("keyframes").len();
    assert_eq!(
        depths.len(),
        keyframes,
        "every keyframe's depth is reported"
    );
    assert!(depths.iter().any(|d| d["refinements"].as_u64() > Some(10)));
    let kf = a.join("keyframes");
    for suffix in ["_depth.png", "_pred.png", "_uncertainty.png", "_labels.png"] {
        assert_eq!(files(&kf, suffix).len(), keyframes, "{suffix}");
    }
    let e = scores(&data, &a);
    let (final_acc, raw_acc) = (
        e["depth"]["accurate_percent"].as_f64().expect("final"),
        e["prediction_depth"]["accurate_percent"]
            .as_f64()
            .expect("raw"),
    );
    eprintln!("accurate depth: final {final_acc:.1} %, raw predictions {raw_acc:.1} %");
    assert!(final_acc > raw_acc + 5.0, "{final_acc} vs {raw_acc}");
    assert!(e["segmentation"]["metrics"]["pixel_accuracy"].as_f64() > Some(0.6));
    // Without carrying stereo's corrections into the pixels it did not observe, the maps are
    // less accurate.
    let uncorrected = tmp.path().join("uncorrected");
    let config = tmp.path().join("no-correction.toml");
    fs::write(&config, "[correction]\ncells_across = 0\n").expect("config");
    run(
        &data,
        &uncorrected,
        &["--depth", "degraded-gt", "--config", s(&config)],
    );
    let plain_acc = scores(&data, &uncorrected)["depth"]["accurate_percent"]
        .as_f64()
        .expect("uncorrected");
    eprintln!("without carried corrections {plain_acc:.1} %");
    assert!(final_acc > plain_acc + 2.0, "{final_acc} vs {plain_acc}");
    // The same run again: the same bytes, keyframe maps included.
    run(&data, &b, &["--depth", "degraded-gt"]);
    assert_same_run_files(&a, &b);
    for (x, y) in files(&kf, ".png")
        .iter()
        .zip(files(&b.join("keyframes"), ".png"))
    {
        assert_eq!(fs::read(x).ok(), fs::read(&y).ok(), "{}", x.display());
    }
}

#[test]
fn baselines_and_the_focal_ablation() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth("living0", "30", &data);
    // No refinement: each keyframe's depth is its prediction.
    let plain = tmp.path().join("plain");
    run(&data, &plain, &["--depth", "degraded-gt", "--no-refine"]);
    let kf = plain.join("keyframes");
    for (d, p) in files(&kf, "_depth.png").iter().zip(files(&kf, "_pred.png")) {
        // Equal up to the rounding of 1/(1/d) to the 16-bit unit.
        let largest = units(d)
            .iter()
            .zip(units(&p))
            .map(|(a, b)| a.abs_diff(b))
            .max();
        assert!(largest <= Some(1), "{}: {largest:?}", d.display());
    }
    // Without the focal-length rescale the predictions keep the training camera's scale:
    // f_train / f_cur times larger (518.8579 at 640 px; the preset's fx at 320 px).
    let unscaled = tmp.path().join("unscaled");
    run(
        &data,
        &unscaled,
        &[
            "--depth",
            "degraded-gt",
            "--no-refine",
            "--no-focal-rescale",
        ],
    );
    let first = |dir: &Path| units(&files(&dir.join("keyframes"), "_pred.png")[0]);
    let (scaled, raw) = (first(&plain), first(&unscaled));
    let ratio: f64 = raw
        .iter()
        .zip(&scaled)
        .filter(|(r, s)| **r > 0 && **s > 0)
        .map(|(r, s)| f64::from(*r) / f64::from(*s))
        .sum::<f64>()
        / raw.len() as f64;
    let (ok, info, err) = cnnslam(&["info", "--dataset", s(&data)]);
    assert!(ok, "{err}");
    let fx: f64 = info
        .split("fx ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|t| t.trim_end_matches(',').parse().ok())
        .unwrap_or_else(|| panic!("fx in `cnnslam info`: {info}"));
    let expected = 518.8579 * 0.5 / fx;
    assert!(
        (ratio - expected).abs() < 0.01,
        "ratio {ratio}, expected {expected}"
    );
    // Stereo only, from a random start.
    let lsd = tmp.path().join("lsd");
    let report = run(&data, &lsd, &["--no-cnn"]);
    assert_eq!(report["config"]["mapping"]["cnn"].as_bool(), Some(false));
    assert_eq!(report["depth_source"], "none");
    assert!(!files(&lsd.join("keyframes"), "_depth.png").is_empty());
    // No predictor ran: no prediction, no labels, and the depth is not the ground truth.
    assert!(files(&lsd.join("keyframes"), "_pred.png").is_empty());
    assert!(files(&lsd.join("keyframes"), "_labels.png").is_empty());
    let scores = common::eval_json(&data, &lsd);
    let depth_error = scores["depth"]["rel"].as_f64().expect("rel");
    assert!(
        depth_error > 0.01,
        "stereo from a random start: {depth_error}"
    );
    assert!(scores["prediction_depth"].is_null(), "{scores}");
    // A depth source with no predictor to use it is refused, naming what conflicts.
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&tmp.path().join("x")),
        "--no-cnn",
        "--depth",
        "gt",
    ]);
    assert!(
        !ok && err.contains("--no-cnn") && err.contains("--depth"),
        "{err}"
    );
    assert!(!tmp.path().join("x").exists());
}

#[test]
fn predictions_from_files() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth("office0", "20", &data);
    // The ground truth as "network output": named like the colour images, with a scale.
    let predictions = tmp.path().join("pred");
    fs::create_dir_all(&predictions).expect("mkdir");
    for f in files(&data.join("depth"), ".png") {
        fs::copy(&f, predictions.join(f.file_name().expect("name"))).expect("copy");
    }
    fs::write(predictions.join("prediction.toml"), "depth_scale = 5000\n").expect("toml");
    let out = tmp.path().join("run");
    let spec = format!("files:{}", s(&predictions));
    run(&data, &out, &["--depth", &spec, "--no-refine"]);
    let e = scores(&data, &out);
    let acc = e["prediction_depth"]["accurate_percent"]
        .as_f64()
        .expect("acc");
    assert!(acc > 99.0, "the files were the ground truth: {acc}");
    // Without them: a clear error naming the frame and the folder, and no panic.
    let empty = tmp.path().join("none");
    fs::create_dir_all(&empty).expect("mkdir");
    let spec = format!("files:{}", s(&empty));
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&tmp.path().join("r2")),
        "--depth",
        &spec,
        "--quiet",
    ]);
    assert!(!ok, "must fail");
    assert!(
        err.contains("no prediction for frame 0") && err.contains("none"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

/// A relative network's stand-in (`affine:degraded-gt`: inverse depth with a random scale and
/// shift per keyframe) is aligned to the map and tracks to about a centimetre (measured here
/// 9.5 mm against 1.2 mm for the metric predictions it hides, 1.1 mm for both after a Sim(3)
/// alignment: the one keyframe's fit to the first frame's depth leaves the map 13 % too
/// large); `predict` refuses it, since its values have no metres to write.
#[test]
fn relative_depth_is_aligned_to_the_map_and_never_written_as_metres() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth("living0", "30", &data);
    let metric = run(
        &data,
        &tmp.path().join("metric"),
        &["--depth", "degraded-gt"],
    );
    let relative = run(
        &data,
        &tmp.path().join("relative"),
        &["--depth", "affine:degraded-gt"],
    );
    let ate = |r: &serde_json::Value| r["ate_se3_rmse_m"].as_f64().expect("ATE");
    assert!(
        ate(&relative) < 0.02 && ate(&metric) < 0.01,
        "relative {} m against metric {} m",
        ate(&relative),
        ate(&metric)
    );
    let (ok, _, err) = cnnslam(&[
        "predict",
        "--dataset",
        s(&data),
        "--out",
        s(&tmp.path().join("pred")),
        "--depth",
        "affine:gt",
    ]);
    assert!(!ok);
    assert!(err.contains("relative depth"), "{err}");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&tmp.path().join("bad")),
        "--depth",
        "affine:affine:gt",
    ]);
    assert!(!ok && err.contains("metric source"), "{err}");
}
