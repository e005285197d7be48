//! `cnnslam run --rerun …` checked with the real Rerun client (rerun-sdk from PyPI in a
//! virtualenv, or `CNNSLAM_RERUN_PYTHON`): the `.rrd` recording's entity paths, component types
//! and row counts, and a live stream received by a `rerun --serve-grpc` process.

mod common;

use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{cnnslam, json, s, synth_small as synth};
use serde_json::Value;

const FRAMES: usize = 40;

use common::rerun_python as python;

/// The viewer / server executable that comes with rerun-sdk (the real one, not the Python
/// wrapper in `bin/`, which would leave its child running when killed).
fn rerun_binary(python: &Path) -> PathBuf {
    let code =
        "import os, rerun_cli; print(os.path.join(os.path.dirname(rerun_cli.__file__), 'rerun'))";
    let bin = PathBuf::from(common::run_python(python, &["-c", code]).trim());
    assert!(bin.exists(), "{} missing from rerun-sdk", bin.display());
    bin
}

fn summary(python: &Path, rrd: &Path) -> Value {
    common::python_summary(python, "rerun_summary.py", rrd)
}

fn rows(summary: &Value, entity: &str) -> u64 {
    summary[entity]["rows"]
        .as_u64()
        .unwrap_or_else(|| panic!("no entity {entity}"))
}

fn has(summary: &Value, entity: &str, component: &str) -> bool {
    summary[entity]["components"]
        .as_array()
        .is_some_and(|c| c.iter().any(|v| v == component))
}

fn run_args<'a>(seq: &'a Path, out: &'a Path) -> Vec<&'a str> {
    vec![
        "run",
        "--dataset",
        s(seq),
        "--out",
        s(out),
        "--depth",
        "degraded-gt",
        "--mode",
        "lock-step",
        "--quiet",
    ]
}

/// What every recording of the 40-frame run must hold.
fn check_recording(summary: &Value, run_dir: &Path) {
    let frames = FRAMES as u64;
    assert!(has(summary, "/world", "ViewCoordinates:xyz"), "{summary}");
    assert!(has(summary, "/world", "AnnotationContext:context"));
    assert_eq!(summary["/world"]["static_rows"], 2);
    assert_eq!(rows(summary, "/world/camera"), frames);
    assert!(has(summary, "/world/camera", "Transform3D:translation"));
    assert!(has(summary, "/world/camera", "Transform3D:quaternion"));
    // One static Pinhole, then every frame's JPEG (lock-step: nothing dropped).
    assert!(has(
        summary,
        "/world/camera/image",
        "Pinhole:image_from_camera"
    ));
    assert!(has(summary, "/world/camera/image", "EncodedImage:blob"));
    assert_eq!(rows(summary, "/world/camera/image"), frames + 1);
    let timelines = &summary["/world/camera"]["timelines"];
    for t in ["frame", "time"] {
        assert!(
            timelines
                .as_array()
                .is_some_and(|v| v.iter().any(|x| x == t)),
            "{timelines}"
        );
    }
    let run = json(&run_dir.join("run.json"));
    let keyframes = run["keyframes"].as_array().expect("keyframes").len();
    assert!(keyframes >= 2, "a 40-frame run makes several keyframes");
    let kf_entities: Vec<&String> = summary
        .as_object()
        .expect("object")
        .keys()
        .filter(|k| k.starts_with("/world/keyframes/kf_") && k.matches('/').count() == 3)
        .collect();
    assert_eq!(kf_entities.len(), keyframes, "{kf_entities:?}");
    for id in 0..keyframes {
        let base = format!("/world/keyframes/kf_{id:04}");
        assert!(has(summary, &base, "Transform3D:translation"));
        assert!(has(
            summary,
            &format!("{base}/frustum"),
            "Pinhole:image_from_camera"
        ));
        let points = &summary[format!("{base}/points")]["elements"];
        assert!(
            points["Points3D:positions"].as_u64() > Some(500),
            "{points}"
        );
        assert_eq!(points["Points3D:positions"], points["Points3D:colors"]);
        let classes = &summary[format!("{base}/classes")]["elements"];
        assert_eq!(classes["Points3D:class_ids"], points["Points3D:positions"]);
    }
    // The fused semantic map at the end: map.ply's points, by colour and by class.
    let map_points = &run["map"]["points"];
    assert!(map_points.as_u64() > Some(1000), "{map_points}");
    let map = &summary["/world/map/points"]["elements"];
    assert_eq!(&map["Points3D:positions"], map_points);
    assert_eq!(&map["Points3D:colors"], map_points);
    assert_eq!(
        &summary["/world/map/classes"]["elements"]["Points3D:class_ids"],
        map_points
    );
    for (entity, component) in [
        ("/world/keyframe/image/depth", "DepthImage:buffer"),
        ("/keyframe/uncertainty", "DepthImage:buffer"),
        (
            "/world/keyframe/image/segmentation",
            "SegmentationImage:buffer",
        ),
        ("/world/keyframe/image", "EncodedImage:blob"),
        ("/world/trajectory/estimated", "LineStrips3D:strips"),
        ("/world/trajectory/ground_truth", "LineStrips3D:strips"),
        ("/plots/ate/running_m", "Scalars:scalars"),
    ] {
        assert!(
            has(summary, entity, component),
            "{entity} lacks {component}"
        );
    }
    // The current keyframe's depth: once per keyframe made, each final one, and live updates.
    assert!(rows(summary, "/world/keyframe/image/depth") >= 2 * keyframes as u64);
    for plot in ["residual", "good_ratio", "good_share", "usage"] {
        assert_eq!(rows(summary, &format!("/plots/tracking/{plot}")), frames);
    }
    assert_eq!(rows(summary, "/plots/time/tracking_ms"), frames);
    assert_eq!(rows(summary, "/plots/time/prediction_ms"), keyframes as u64);
    assert_eq!(rows(summary, "/plots/time/keyframe_ms"), keyframes as u64);
    let timings = json(&run_dir.join("timings.json"));
    assert_eq!(
        rows(summary, "/plots/time/refinement_ms"),
        timings["refinements"].as_u64().expect("refinements")
    );
}

#[test]
fn rrd_recording_holds_the_run() {
    let python = python();
    let tmp = tempfile::tempdir().expect("tmp");
    let seq = tmp.path().join("seq");
    synth("tum-desk", &FRAMES.to_string(), &seq);
    let out = tmp.path().join("run");
    let rrd = tmp.path().join("run.rrd");
    let save = format!("save={}", s(&rrd));
    let mut args = run_args(&seq, &out);
    args.extend(["--rerun", &save]);
    let (ok, stdout, err) = cnnslam(&args);
    assert!(ok, "{err}");
    assert!(stdout.contains("dropped 0 images"), "{stdout}");
    // The normal outputs are all there too.
    assert!(out.join("trajectory.txt").exists());
    check_recording(&summary(&python, &rrd), &out);

    // An existing recording is never overwritten.
    let before = std::fs::read(&rrd).expect("rrd");
    let (run2, run3) = (tmp.path().join("run2"), tmp.path().join("run3"));
    let (ok, _, err) = cnnslam(&{
        let mut a = run_args(&seq, &run2);
        a.extend(["--rerun", &save]);
        a
    });
    assert!(!ok);
    assert!(err.contains("exists") && err.contains("--force"), "{err}");
    assert!(std::fs::read(&rrd).expect("rrd") == before);
    let (ok, _, err) = cnnslam(&{
        let mut a = run_args(&seq, &run3);
        a.extend(["--rerun", "save"]);
        a
    });
    assert!(!ok);
    assert!(err.contains("save=FILE.rrd"), "{err}");
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// Kills the child process when dropped (a failing test leaves no server behind).
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn wait_for_port(port: u16) {
    let started = Instant::now();
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "nothing listens on {port}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// What a Rerun server received, saved by a second client that connects to it (the server
/// keeps the stream for late viewers); done when the file has stopped growing for 2 s.
fn received(rerun: &Path, port: u16, got: &Path) {
    let client_port = free_port();
    let client = Killed(
        Command::new(rerun)
            .arg("--connect")
            .arg(format!("rerun+http://127.0.0.1:{port}/proxy"))
            .arg("--save")
            .arg(got)
            .args(["--bind", "127.0.0.1", "--port"])
            .arg(client_port.to_string())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("starts rerun --connect --save"),
    );
    let (started, mut last, mut stable_since) = (Instant::now(), 0, Instant::now());
    loop {
        let len = std::fs::metadata(got).map_or(0, |m| m.len());
        if len != last {
            (last, stable_since) = (len, Instant::now());
        } else if len > 0 && stable_since.elapsed() > Duration::from_secs(2) {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(90),
            "received only {len} bytes"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    drop(client);
}

/// `--rerun spawn` starts `rerun` from the PATH (here a stand-in that starts the real one as a
/// headless gRPC server, as there is no display) and streams to it.
#[test]
fn spawns_a_viewer_and_streams_to_it() {
    let _port = DEFAULT_PORT_USERS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let python = python();
    let rerun = rerun_binary(&python);
    assert!(
        TcpStream::connect(("127.0.0.1", cnnslam_viz::DEFAULT_PORT)).is_err(),
        "something listens on Rerun's default port already"
    );
    let tmp = tempfile::tempdir().expect("tmp");
    let seq = tmp.path().join("seq");
    synth("tum-desk", &FRAMES.to_string(), &seq);
    let bin = tmp.path().join("bin");
    std::fs::create_dir_all(&bin).expect("bin");
    let pid = tmp.path().join("viewer.pid");
    let args = tmp.path().join("viewer.args");
    // The SDK asks for `--version` first; then the server runs detached, so it must not hold
    // cnnslam's output pipes open.
    let script = format!(
        "#!/bin/sh\nif [ \"$1\" = --version ]; then exec '{real}' --version; fi\n\
         echo \"$@\" > '{}'\necho $$ > '{}'\n\
         exec '{real}' --serve-grpc --bind 127.0.0.1 --port {} > /dev/null 2>&1 < /dev/null\n",
        args.display(),
        pid.display(),
        cnnslam_viz::DEFAULT_PORT,
        real = rerun.display(),
    );
    let stand_in = bin.join("rerun");
    std::fs::write(&stand_in, script).expect("stand-in");
    Command::new("chmod")
        .arg("+x")
        .arg(&stand_in)
        .status()
        .expect("chmod");
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = tmp.path().join("run");
    let mut run = run_args(&seq, &out);
    run.extend(["--rerun", "spawn"]);
    let o = Command::new(env!("CARGO_BIN_EXE_cnnslam"))
        .args(&run)
        .env("PATH", path)
        .output()
        .expect("runs cnnslam");
    let server_pid = std::fs::read_to_string(&pid).unwrap_or_default();
    let _server = KilledPid(server_pid.trim().to_owned());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let spawned_with = std::fs::read_to_string(&args).expect("the stand-in was started");
    assert!(spawned_with.contains("--port"), "{spawned_with}");
    let got = tmp.path().join("received.rrd");
    received(&rerun, cnnslam_viz::DEFAULT_PORT, &got);
    check_recording(&summary(&python, &got), &out);
}

/// Kills a process by id when dropped.
struct KilledPid(String);

impl Drop for KilledPid {
    fn drop(&mut self) {
        if !self.0.is_empty() {
            let _ = Command::new("kill").arg(&self.0).status();
        }
    }
}

#[test]
fn streams_live_to_a_running_server() {
    let python = python();
    let rerun = rerun_binary(&python);
    let tmp = tempfile::tempdir().expect("tmp");
    let seq = tmp.path().join("seq");
    synth("tum-desk", &FRAMES.to_string(), &seq);
    let port = free_port();
    let _server = Killed(
        Command::new(&rerun)
            .args(["--serve-grpc", "--bind", "127.0.0.1", "--port"])
            .arg(port.to_string())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("starts rerun --serve-grpc"),
    );
    wait_for_port(port);
    let url = format!("connect=rerun+http://127.0.0.1:{port}/proxy");
    let out = tmp.path().join("run");
    let mut args = run_args(&seq, &out);
    args.extend(["--rerun", &url]);
    let (ok, _, err) = cnnslam(&args);
    assert!(ok, "{err}");

    let got = tmp.path().join("received.rrd");
    received(&rerun, port, &got);
    check_recording(&summary(&python, &got), &out);
}

/// The tests that use Rerun's default port (the demo looks for a viewer there, `spawn` starts
/// one there) run one at a time.
static DEFAULT_PORT_USERS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The main job: `cnnslam demo` renders, runs with the shipped network, scores and records.
#[test]
fn demo_records_its_run() {
    let _port = DEFAULT_PORT_USERS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let python = python();
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("demo");
    let (ok, stdout, err) = cnnslam(&["demo", "--frames", "20", "--out", s(&out)]);
    assert!(ok, "{err}");
    assert!(err.contains("keyframe depth: cnn"), "{err}");
    assert!(stdout.contains("ATE:"), "{stdout}");
    assert!(stdout.contains("demo: keyframe depth"), "{stdout}");
    let summary = summary(&python, &out.join("run.rrd"));
    assert_eq!(rows(&summary, "/world/camera"), 20);
    assert!(rows(&summary, "/world/trajectory/ground_truth") > 0);
    assert!(out.join("run/trajectory.txt").exists());
}

/// No viewer at the address: the run is complete all the same, with a warning.
#[test]
fn an_absent_viewer_loses_only_the_live_view() {
    let tmp = tempfile::tempdir().expect("tmp");
    let seq = tmp.path().join("seq");
    synth("tum-desk", "10", &seq);
    let url = format!("connect=rerun+http://127.0.0.1:{}/proxy", free_port());
    let out = tmp.path().join("run");
    let mut args = run_args(&seq, &out);
    args.extend(["--rerun", &url]);
    let (ok, stdout, err) = cnnslam(&args);
    assert!(ok, "{err}");
    assert!(err.contains("warning: Rerun"), "{err}");
    assert!(stdout.contains("tracked 10 frames"), "{stdout}");
    for file in ["trajectory.txt", "run.json", "keyframes.txt"] {
        assert!(out.join(file).exists(), "{file}");
    }
}
