//! The network in the binary (issue 6): `cnnslam predict` on a dataset and on an image folder,
//! `cnnslam run --depth cnn|onnx:FILE --labels …`, and clear errors for a missing card.

mod common;

use common::{cnnslam, files, json, manifest_dir, s, synth_small as synth};

use std::fs;
use std::path::{Path, PathBuf};

fn models() -> PathBuf {
    Path::new(&manifest_dir()).join("../../models")
}

#[test]
fn predict_writes_depth_and_labels_named_like_the_input() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth("office0", "6", &data);
    let out = tmp.path().join("pred");
    let (ok, stdout, err) = cnnslam(&[
        "predict",
        "--dataset",
        s(&data),
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert!(ok, "{err}");
    assert!(
        stdout.contains("wrote 6 depth maps (6 with labels)"),
        "{stdout}"
    );
    let rgb = files(&data.join("rgb"), ".png");
    let depth: Vec<PathBuf> = files(&out, ".png")
        .into_iter()
        .filter(|p| !p.to_string_lossy().ends_with("_labels.png"))
        .collect();
    assert_eq!(depth.len(), rgb.len());
    for (d, r) in depth.iter().zip(&rgb) {
        assert_eq!(d.file_name(), r.file_name(), "named like the colour image");
        let image::DynamicImage::ImageLuma16(map) = image::open(d).expect("png") else {
            panic!("{}: not a 16-bit depth PNG", d.display());
        };
        assert_eq!(map.dimensions(), (320, 240));
        let mut metres: Vec<f64> = map.pixels().map(|p| f64::from(p.0[0]) / 5000.0).collect();
        metres.sort_by(f64::total_cmp);
        let median = metres[metres.len() / 2];
        assert!((0.5..8.0).contains(&median), "an indoor depth: {median} m");
    }
    assert_eq!(files(&out, "_labels.png").len(), 6);
    let settings = fs::read_to_string(out.join("prediction.toml")).expect("prediction.toml");
    assert!(settings.contains("f_train = 240.6"), "{settings}");

    // Scored alone against the dataset's ground truth.
    let report = tmp.path().join("scores.json");
    let (ok, _, err) = cnnslam(&[
        "eval",
        "--dataset",
        s(&data),
        "--predictions",
        s(&out),
        "--json",
        s(&report),
    ]);
    assert!(ok, "{err}");
    let scores = json(&report);
    let rel = scores["prediction_depth"]["rel"].as_f64().expect("rel");
    let pixels = scores["prediction_depth"]["gt_pixels"]
        .as_u64()
        .expect("pixels");
    assert_eq!(pixels, 6 * 320 * 240, "every frame scored");
    assert!(rel.is_finite() && rel > 0.0, "{rel}");
    assert!(scores["segmentation"]["metrics"]["pixel_accuracy"]
        .as_f64()
        .is_some());

    // The same images as a plain folder: the same predictions, byte for byte.
    let folder = tmp.path().join("pred-images");
    let (ok, _, err) = cnnslam(&[
        "predict",
        "--images",
        s(&data.join("rgb")),
        "--out",
        s(&folder),
        "--quiet",
    ]);
    assert!(ok, "{err}");
    for d in &depth {
        let name = d.file_name().expect("name");
        assert_eq!(
            fs::read(d).expect("a"),
            fs::read(folder.join(name)).expect("b"),
            "{name:?}"
        );
    }
    // Nothing is overwritten.
    let (ok, _, err) = cnnslam(&["predict", "--dataset", s(&data), "--out", s(&out)]);
    assert!(!ok && err.contains("not empty"), "{err}");
    // An image folder has no ground truth.
    let (ok, _, err) = cnnslam(&[
        "predict",
        "--images",
        s(&data.join("rgb")),
        "--out",
        s(&tmp.path().join("x")),
        "--depth",
        "gt",
    ]);
    assert!(!ok && err.contains("--images has no ground truth"), "{err}");
}

#[test]
fn run_takes_an_onnx_network_and_its_labels_or_none() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth("office0", "12", &data);
    // The shipped network copied elsewhere, its card beside it: `--depth onnx:FILE`.
    let net = tmp.path().join("mine.onnx");
    fs::copy(models().join("fcrn-small.onnx"), &net).expect("copy");
    let card = fs::read_to_string(models().join("fcrn-small.toml")).expect("card");
    fs::write(
        tmp.path().join("mine.toml"),
        card.replace("fcrn-small.onnx", "mine.onnx"),
    )
    .expect("card");
    let spec = format!("onnx:{}", s(&net));
    let out = tmp.path().join("run");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&out),
        "--depth",
        &spec,
        "--mode",
        "lock-step",
        "--quiet",
    ]);
    assert!(ok, "{err}");
    let report = json(&out.join("run.json"));
    assert_eq!(report["depth_source"], "onnx");
    let keyframes = out.join("keyframes");
    assert!(!files(&keyframes, "_pred.png").is_empty());
    assert_eq!(
        files(&keyframes, "_labels.png").len(),
        files(&keyframes, "_pred.png").len(),
        "the network's labels for every keyframe"
    );

    let plain = tmp.path().join("run-no-labels");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&plain),
        "--depth",
        "cnn",
        "--labels",
        "none",
        "--mode",
        "lock-step",
        "--quiet",
        "--max-frames",
        "4",
    ]);
    assert!(ok, "{err}");
    assert!(files(&plain.join("keyframes"), "_labels.png").is_empty());

    // No card beside the network: an error naming it, before anything is written.
    fs::remove_file(tmp.path().join("mine.toml")).expect("rm");
    let never = tmp.path().join("never");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&never),
        "--depth",
        &spec,
    ]);
    assert!(!ok && err.contains("mine.toml"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !never.exists(),
        "nothing written for a run that cannot start"
    );
}
