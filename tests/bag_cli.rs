//! ROS 2 bags (MCAP) in and Foxglove MCAP out, checked with the Python `mcap` and
//! `mcap-ros2-support` packages (in a virtualenv the test makes, or `CNNSLAM_MCAP_PYTHON`):
//! fixture bags are made from synthetic TUM sequences by `datasets-scripts/tum_to_bag.py`.

mod common;

use std::path::{Path, PathBuf};

use common::{cnnslam, json, manifest_dir, s, synth_small as synth};
use serde_json::Value;

const FRAMES: usize = 40;

use common::mcap_python as python;

fn repo() -> PathBuf {
    Path::new(&manifest_dir()).join("../..")
}

use common::run_python as py;

/// The intrinsics `cnnslam info` reports, as the script's flags.
fn intrinsics(seq: &Path) -> Vec<String> {
    let (ok, out, err) = cnnslam(&["info", "--dataset", s(seq)]);
    assert!(ok, "{err}");
    let line = out
        .lines()
        .find(|l| l.starts_with("intrinsics"))
        .expect("intrinsics line");
    let words: Vec<&str> = line.split_whitespace().collect();
    // intrinsics fx V fy V cx V cy V
    (1..words.len())
        .step_by(2)
        .flat_map(|i| [format!("--{}", words[i]), words[i + 1].to_owned()])
        .collect()
}

fn make_bag(python: &Path, seq: &Path, bag: &Path, extra: &[&str]) {
    let script = repo().join("datasets-scripts/tum_to_bag.py");
    let k = intrinsics(seq);
    let mut args = vec![s(&script), s(seq), s(bag)];
    args.extend(k.iter().map(String::as_str));
    args.extend(extra);
    py(python, &args);
}

fn run_bag<'a>(bag: &'a Path, out: &'a Path, extra: &[&'a str]) -> (bool, String, String) {
    run_bag_topic(bag, "/camera/color/image_raw", out, extra)
}

/// `cnnslam run --mcap-in BAG --image-topic TOPIC --out OUT …`, lock-step and quiet.
fn run_bag_topic<'a>(
    bag: &'a Path,
    image_topic: &'a str,
    out: &'a Path,
    extra: &[&'a str],
) -> (bool, String, String) {
    let mut args = vec![
        "run",
        "--mcap-in",
        s(bag),
        "--image-topic",
        image_topic,
        "--out",
        s(out),
        "--mode",
        "lock-step",
        "--quiet",
    ];
    args.extend(extra);
    cnnslam(&args)
}

fn ate(run: &Path) -> f64 {
    json(&run.join("run.json"))["ate_se3_rmse_m"]
        .as_f64()
        .expect("an ATE")
}

#[test]
fn runs_on_converted_bags_as_on_the_folder() {
    let python = python();
    let tmp = tempfile::tempdir().expect("tmp");
    let seq = tmp.path().join("seq");
    synth("tum-desk", &FRAMES.to_string(), &seq);
    let bag = tmp.path().join("desk.mcap");
    make_bag(&python, &seq, &bag, &["--depth", "32FC1", "--poses"]);

    let (ok, out, err) = cnnslam(&["info", "--mcap-in", s(&bag)]);
    assert!(ok, "{err}");
    for line in [
        "/camera/color/image_raw  sensor_msgs/msg/Image  40 messages",
        "/camera/color/camera_info  sensor_msgs/msg/CameraInfo  40 messages",
        "/camera/depth/image_raw  sensor_msgs/msg/Image  40 messages",
        "/ground_truth/pose  geometry_msgs/msg/PoseStamped  40 messages",
    ] {
        assert!(out.contains(line), "{line} not in\n{out}");
    }

    let folder = tmp.path().join("folder");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&seq),
        "--out",
        s(&folder),
        "--depth",
        "gt",
        "--mode",
        "lock-step",
        "--quiet",
    ]);
    assert!(ok, "{err}");
    let from_bag = tmp.path().join("bag");
    let (ok, stdout, err) = run_bag(
        &bag,
        &from_bag,
        &[
            "--depth-topic",
            "/camera/depth/image_raw",
            "--pose-topic",
            "/ground_truth/pose",
            "--depth",
            "gt",
        ],
    );
    assert!(ok, "{err}");
    assert!(stdout.contains("tracked 40 frames"), "{stdout}");
    let (a, b) = (ate(&folder), ate(&from_bag));
    assert!((a - b).abs() < 2e-3, "folder ATE {a}, bag ATE {b}");
    assert!(b < 0.05, "{b}");

    // `cnnslam eval` scores the bag's run against the bag as against the folder it came from.
    let eval = |truth: &[&str], name: &str| {
        let report = tmp.path().join(name);
        let mut args = vec!["eval", "run", "--run", s(&from_bag), "--json", s(&report)];
        args.extend(truth);
        let (ok, _, err) = cnnslam(&args);
        assert!(ok, "{err}");
        json(&report)
    };
    let against_folder = eval(&["--dataset", s(&seq)], "folder.json");
    let against_bag = eval(
        &[
            "--mcap-in",
            s(&bag),
            "--image-topic",
            "/camera/color/image_raw",
            "--depth-topic",
            "/camera/depth/image_raw",
            "--pose-topic",
            "/ground_truth/pose",
        ],
        "bag.json",
    );
    let rmse = |r: &Value| {
        r["ate"]["translation_error_m"]["rmse"]
            .as_f64()
            .expect("ATE")
    };
    assert!((rmse(&against_bag) - b).abs() < 1e-9, "{against_bag}");
    assert!((rmse(&against_folder) - b).abs() < 1e-9, "{against_folder}");
    for key in ["depth", "prediction_depth"] {
        let (f, g) = (&against_folder[key], &against_bag[key]);
        assert!(f["images"].as_u64().is_some_and(|n| n > 0), "{f}");
        assert_eq!(f["images"], g["images"]);
        assert_eq!(f["gt_pixels"], g["gt_pixels"]);
        let rel = |m: &Value| m["rel"].as_f64().expect("rel");
        assert!((rel(f) - rel(g)).abs() < 1e-4, "{f} against {g}");
    }
    assert!(against_bag["segmentation"].is_null(), "a bag has no labels");

    // Compressed and other raw encodings decode to the same sequence (JPEG approximately).
    for (name, extra) in [
        ("bgr8", &["--encoding", "bgr8"][..]),
        ("png", &["--compressed", "png"][..]),
    ] {
        let variant = tmp.path().join(format!("{name}.mcap"));
        let mut args = extra.to_vec();
        args.push("--poses");
        make_bag(&python, &seq, &variant, &args);
        let topic = if name == "png" {
            "/camera/color/image_raw/compressed"
        } else {
            "/camera/color/image_raw"
        };
        let out = tmp.path().join(format!("run-{name}"));
        let (ok, _, err) = cnnslam(&[
            "run",
            "--mcap-in",
            s(&variant),
            "--image-topic",
            topic,
            "--pose-topic",
            "/ground_truth/pose",
            "--out",
            s(&out),
            "--mode",
            "lock-step",
            "--quiet",
            "--depth",
            "cnn",
        ]);
        assert!(ok, "{name}: {err}");
        let reference = tmp.path().join(format!("ref-{name}"));
        if !reference.exists() {
            let (ok, _, err) = run_bag(
                &bag,
                &reference,
                &["--pose-topic", "/ground_truth/pose", "--depth", "cnn"],
            );
            assert!(ok, "{err}");
        }
        // Lossless encodings give the very same run as the rgb8 bag.
        // (The header names the input; the poses must be the same.)
        let read = |dir: &Path| {
            let text = std::fs::read_to_string(dir.join("trajectory.txt")).expect("trajectory");
            text.lines()
                .filter(|l| !l.starts_with('#'))
                .map(str::to_owned)
                .collect::<Vec<_>>()
        };
        assert!(read(&out) == read(&reference), "{name} differs from rgb8");
    }
}

#[test]
fn bad_bags_and_topics_fail_clearly() {
    let python = python();
    let tmp = tempfile::tempdir().expect("tmp");
    let seq = tmp.path().join("seq");
    synth("tum-desk", "6", &seq);
    let bag = tmp.path().join("desk.mcap");
    make_bag(&python, &seq, &bag, &["--poses"]);

    let (ok, _, err) = run_bag_topic(&bag, "/camera/rgb", &tmp.path().join("a"), &[]);
    assert!(!ok);
    assert!(
        err.contains("--image-topic /camera/rgb: no such topic"),
        "{err}"
    );
    assert!(
        err.contains("/camera/color/image_raw (sensor_msgs/msg/Image, 6 messages)"),
        "{err}"
    );

    let (ok, _, err) = run_bag_topic(&bag, "/ground_truth/pose", &tmp.path().join("b"), &[]);
    assert!(!ok);
    assert!(
        err.contains("carries geometry_msgs/msg/PoseStamped"),
        "{err}"
    );

    // Truncated in the middle: the error says after how many messages.
    let bytes = std::fs::read(&bag).expect("bag");
    let cut = tmp.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
    let (ok, _, err) = run_bag(&cut, &tmp.path().join("c"), &[]);
    assert!(!ok);
    assert!(
        err.contains("cut.mcap: corrupt or truncated MCAP after"),
        "{err}"
    );

    // An encoding cnnslam does not read, named with its topic and message index.
    let odd = tmp.path().join("yuv.mcap");
    py(
        &python,
        &[
            "-c",
            r#"
import sys
from mcap_ros2.writer import Writer
T = "int32 sec\nuint32 nanosec"
H = "builtin_interfaces/Time stamp\nstring frame_id"
S = "=" * 80
I = "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n" + S + "\nMSG: std_msgs/Header\n" + H + "\n" + S + "\nMSG: builtin_interfaces/Time\n" + T
with open(sys.argv[1], "wb") as f:
    w = Writer(f)
    s = w.register_msgdef("sensor_msgs/msg/Image", I)
    for i in range(2):
        w.write_message("/cam", s, {"header": {"stamp": {"sec": 1, "nanosec": i}, "frame_id": ""},
            "height": 2, "width": 2, "encoding": "yuv422", "is_bigendian": 0, "step": 4,
            "data": bytes(8)}, log_time=i)
    w.finish()
"#,
            s(&odd),
        ],
    );
    let calib = tmp.path().join("cam.yaml");
    std::fs::write(&calib, "fx: 2\nfy: 2\ncx: 1\ncy: 1\nwidth: 2\nheight: 2\n").expect("calib");
    let (ok, _, err) = run_bag_topic(
        &odd,
        "/cam",
        &tmp.path().join("d"),
        &["--calib", s(&calib), "--depth", "cnn"],
    );
    assert!(!ok);
    assert!(
        err.contains("topic /cam, message 0: unsupported image encoding `yuv422`"),
        "{err}"
    );
}

fn summary(python: &Path, mcap: &Path) -> Value {
    common::python_summary(python, "mcap_summary.py", mcap)
}

#[test]
fn mcap_output_is_foxglove_ready() {
    let python = python();
    let tmp = tempfile::tempdir().expect("tmp");
    let seq = tmp.path().join("seq");
    synth("tum-desk", &FRAMES.to_string(), &seq);
    let run = tmp.path().join("run");
    let file = tmp.path().join("run.mcap");
    let (ok, stdout, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&seq),
        "--out",
        s(&run),
        "--depth",
        "degraded-gt",
        "--mode",
        "lock-step",
        "--quiet",
        "--mcap",
        s(&file),
    ]);
    assert!(ok, "{err}");
    assert!(
        stdout.contains(&format!("wrote MCAP {}", file.display())),
        "{stdout}"
    );
    let m = summary(&python, &file);
    assert!(m["chunk_indexes"].as_u64() > Some(0), "{m}");
    assert_eq!(m["chunk_compression"], serde_json::json!(["lz4"]));
    for (topic, schema) in [
        ("/camera/pose", "foxglove.PoseInFrame"),
        ("/tf", "foxglove.FrameTransform"),
        ("/camera/calibration", "foxglove.CameraCalibration"),
        ("/map", "foxglove.PointCloud"),
        ("/map/fused", "foxglove.PointCloud"),
        ("/keyframe/image", "foxglove.CompressedImage"),
    ] {
        let c = &m["channels"][topic];
        assert_eq!(c["schema"], schema, "{topic}");
        assert_eq!(c["schema_encoding"], "jsonschema");
        assert_eq!(c["message_encoding"], "json");
    }
    let keyframes = json(&run.join("run.json"))["keyframes"]
        .as_array()
        .expect("keyframes")
        .len() as u64;
    assert!(keyframes >= 2);
    let stats = &m["statistics"];
    assert_eq!(stats["/camera/pose"], FRAMES as u64);
    // One transform per frame and per new keyframe, and after each of the pose graph's k
    // updates (one per finished keyframe) one for every keyframe it holds: k (k + 1) / 2.
    let graph_updates = keyframes * (keyframes + 1) / 2;
    assert_eq!(stats["/tf"], FRAMES as u64 + keyframes + graph_updates);
    assert_eq!(stats["/map"], keyframes);
    assert_eq!(stats["/keyframe/image"], keyframes);
    assert_eq!(stats["/camera/calibration"], 1);
    let topics = &m["topics"];
    assert_eq!(topics["/keyframe/image"]["jpeg"], true);
    let points = topics["/map"]["points"].as_array().expect("points");
    assert!(points.iter().all(|n| n.as_u64() > Some(100)), "{points:?}");
    assert_eq!(
        topics["/map"]["fields"][3],
        serde_json::json!(["red", 12, 1])
    );
    assert_eq!(topics["/map"]["frames"][0], "keyframe_0");
    // The fused semantic map once at the end, in the world frame: map.ply's points.
    assert_eq!(stats["/map/fused"], 1);
    assert_eq!(topics["/map/fused"]["frames"][0], "world");
    assert_eq!(
        topics["/map/fused"]["points"][0],
        json(&run.join("run.json"))["map"]["points"]
    );
    let k = &topics["/camera/calibration"]["K"];
    let flags = intrinsics(&seq);
    assert_eq!(k[0].as_f64(), flags[1].parse().ok());
    // The poses are the trajectory's as streamed: the tracker's first estimates (the pose
    // graph moves the keyframes afterwards, on /tf).
    let trajectory =
        std::fs::read_to_string(run.join("trajectory_odometry.txt")).expect("trajectory");
    let rows: Vec<Vec<f64>> = trajectory
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            l.split_whitespace()
                .map(|v| v.parse().expect("number"))
                .collect()
        })
        .collect();
    let positions = topics["/camera/pose"]["positions"]
        .as_array()
        .expect("positions");
    assert_eq!(positions.len(), rows.len());
    for (p, r) in positions.iter().zip(&rows) {
        for i in 0..3 {
            let got = p[i].as_f64().expect("coordinate");
            assert!((got - r[i + 1]).abs() < 1e-6, "{p} vs {r:?}");
        }
        assert!((p[3].as_f64().expect("stamp") - r[0]).abs() < 1e-6);
    }
    assert!(topics["/tf"]["children"]
        .as_array()
        .is_some_and(|c| c.iter().any(|x| x == "camera") && c.iter().any(|x| x == "keyframe_1")));

    // Never overwritten.
    let before = std::fs::read(&file).expect("mcap");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&seq),
        "--out",
        s(&tmp.path().join("again")),
        "--quiet",
        "--mcap",
        s(&file),
    ]);
    assert!(!ok);
    assert!(err.contains("exists") && err.contains("--force"), "{err}");
    assert!(std::fs::read(&file).expect("mcap") == before);
}

/// Rewrites BAG into OUT message for message, the `k`-th message of `topic` cut to its first
/// 40 bytes (a CDR payload whose lengths point past its end).
const CUT_ONE_MESSAGE: &str = r"
import sys
from mcap.reader import make_reader
from mcap.writer import Writer
src, dst, topic, k = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
with open(src, 'rb') as f, open(dst, 'wb') as g:
    w = Writer(g)
    w.start()
    schemas, channels, n = {}, {}, 0
    for schema, channel, m in make_reader(f).iter_messages(log_time_order=True):
        if schema.id not in schemas:
            schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
        if channel.id not in channels:
            channels[channel.id] = w.register_channel(
                channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata)
        data = m.data
        if channel.topic == topic:
            data = data[:40] if n == k else data
            n += 1
        w.add_message(channels[channel.id], m.log_time, data, m.publish_time, m.sequence)
    w.finish()
";

/// A corrupt image message stops the run there, naming topic and message, with the frames
/// before it kept; `--skip-bad-frames` loses that frame only.
#[test]
fn a_corrupt_image_message_costs_its_frame() {
    let python = python();
    let tmp = tempfile::tempdir().expect("tmp");
    let seq = tmp.path().join("seq");
    synth("office0", "16", &seq);
    let (bag, bad) = (tmp.path().join("ok.mcap"), tmp.path().join("bad.mcap"));
    make_bag(&python, &seq, &bag, &["--poses"]);
    py(
        &python,
        &[
            "-c",
            CUT_ONE_MESSAGE,
            s(&bag),
            s(&bad),
            "/camera/color/image_raw",
            "7",
        ],
    );
    let stopped = tmp.path().join("stopped");
    let (ok, _, err) = run_bag(&bad, &stopped, &["--depth", "cnn"]);
    assert!(!ok);
    assert!(
        err.contains("frame 7") && err.contains("topic /camera/color/image_raw, message 7"),
        "{err}"
    );
    let report = json(&stopped.join("run.json"));
    assert_eq!(report["last_frame"], 6);
    assert_eq!(report["frames"], 7);

    let skipped = tmp.path().join("skipped");
    let (ok, _, err) = run_bag(&bad, &skipped, &["--depth", "cnn", "--skip-bad-frames"]);
    assert!(ok, "{err}");
    let report = json(&skipped.join("run.json"));
    assert_eq!(report["frames"], 15);
    assert_eq!(report["skipped_frames"][0]["index"], 7);
    assert_eq!(report["last_frame"], 15);
}
