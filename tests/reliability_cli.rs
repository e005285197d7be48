//! What a run does when it is interrupted or meets bad data part-way (issue 23): Ctrl-C keeps
//! every frame up to the interrupt in outputs that evo, rerun-sdk and the Python `mcap` reader
//! load; a second Ctrl-C ends at once; an unreadable frame stops the run with its file named
//! and the frames before it kept, or is skipped and listed with `--skip-bad-frames`; an
//! interrupted `synth` leaves a shorter sequence that reads back.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Output};
use std::time::{Duration, Instant};

use common::{cnnslam, json, manifest_dir, s, signal, spawn, synth_small as synth, wait_until};

fn finish(child: Child) -> (Option<i32>, String) {
    let Output { status, stderr, .. } = child.wait_with_output().expect("wait");
    (status.code(), String::from_utf8_lossy(&stderr).into_owned())
}

/// The lines of a text file that are not comments.
fn data_lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(str::to_owned)
        .collect()
}

/// Every file under `dir` whose name says it was left half-written.
fn partial_files(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir)
        .expect("ls")
        .map(|e| e.expect("entry"))
    {
        let path = entry.path();
        if path.is_dir() {
            found.extend(partial_files(&path));
        } else if path.to_string_lossy().contains(".partial-") {
            found.push(path);
        }
    }
    found
}

/// The first keyframe's maps are on disk: the run is well under way.
fn first_keyframe_written(run: &Path) -> bool {
    run.join("keyframes").is_dir()
        && !common::files(&run.join("keyframes"), "_depth.png").is_empty()
}

/// `cnnslam run` on `seq` with its frames released at their stamps (so that an interrupt comes
/// part-way), once its first keyframe is written.
fn started_run(seq: &Path, run: &Path, extra: &[&str]) -> Child {
    let mut args = vec![
        "run",
        "--dataset",
        s(seq),
        "--out",
        s(run),
        "--depth",
        "degraded-gt",
        "--mode",
        "realtime",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let child = spawn(&args);
    wait_until("the first keyframe", || first_keyframe_written(run));
    child
}

#[test]
fn an_interrupted_run_keeps_every_frame_up_to_the_interrupt() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (seq, run) = (tmp.path().join("seq"), tmp.path().join("run"));
    let (rrd, mcap) = (tmp.path().join("run.rrd"), tmp.path().join("run.mcap"));
    synth("office0", "150", &seq);
    let rerun = format!("save={}", s(&rrd));
    let child = started_run(&seq, &run, &["--rerun", &rerun, "--mcap", s(&mcap)]);
    std::thread::sleep(Duration::from_millis(500));
    signal(&child, "INT");
    let (code, err) = finish(child);
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("interrupted;"), "{err}");

    let report = json(&run.join("run.json"));
    assert_eq!(report["interrupted"], true, "{report}");
    assert!(report["stopped_by"].is_null());
    let frames = report["frames"].as_u64().expect("frames");
    let last = report["last_frame"].as_u64().expect("last frame");
    assert!(
        last < 149,
        "interrupted at the last frame {last}: too late to test"
    );
    assert_eq!(frames, last + 1, "every frame up to the interrupt");

    // Every frame up to the interrupt was tracked or, on a loaded machine, dropped (older
    // than the frames tracked after it); lost frames have no pose, every other tracked frame
    // does.
    let dropped: Vec<u64> = report["dropped_frames"]
        .as_array()
        .expect("dropped")
        .iter()
        .filter_map(serde_json::Value::as_u64)
        .collect();
    assert!(dropped.iter().all(|&i| i < last), "{dropped:?}");
    let tracked = frames - dropped.len() as u64;
    let tracking = data_lines(&run.join("tracking.txt"));
    assert_eq!(tracking.len() as u64, tracked);
    let lost = tracking.iter().filter(|l| l.ends_with(" 1")).count() as u64;
    let poses = data_lines(&run.join("trajectory.txt")).len() as u64;
    assert_eq!(poses, tracked - lost);
    assert!(run.join("map.ply").is_file() && run.join("keyframes.txt").is_file());
    assert!(
        partial_files(tmp.path()).is_empty(),
        "{:?}",
        partial_files(tmp.path())
    );

    // The readers we test with load what was written.
    let evo = common::run_python(
        &common::evo_python(),
        &[
            s(&Path::new(&manifest_dir()).join("../../tests/evo_reference.py")),
            s(&seq.join("groundtruth.txt")),
            s(&run.join("trajectory.txt")),
            "se3",
            "0.02",
        ],
    );
    let evo: serde_json::Value = serde_json::from_str(&evo).expect("evo json");
    assert_eq!(evo["pairs"].as_u64(), Some(poses), "{evo}");
    let rerun = common::python_summary(&common::rerun_python(), "rerun_summary.py", &rrd);
    assert_eq!(rerun["/world/camera"]["rows"].as_u64(), Some(tracked));
    let m = common::python_summary(&common::mcap_python(), "mcap_summary.py", &mcap);
    assert_eq!(m["statistics"]["/camera/pose"].as_u64(), Some(poses), "{m}");
}

#[test]
fn a_second_interrupt_ends_at_once() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (seq, run) = (tmp.path().join("seq"), tmp.path().join("run"));
    synth("office0", "90", &seq);
    let child = started_run(&seq, &run, &[]);
    signal(&child, "INT");
    signal(&child, "INT");
    let (code, err) = finish(child);
    assert_eq!(code, Some(130), "{err}");
    // Whatever it wrote before it ended is whole: a file is renamed into place only when
    // complete.
    if run.join("run.json").exists() {
        json(&run.join("run.json"));
    }
}

/// `seq`'s colour file of frame `index`, from its `rgb.txt`.
fn rgb_file(seq: &Path, list: &str, index: usize) -> PathBuf {
    let line = data_lines(&seq.join(list))
        .into_iter()
        .nth(index)
        .expect("frame in the list");
    seq.join(line.split_whitespace().nth(1).expect("file column"))
}

#[test]
fn bad_frames_stop_the_run_with_their_file_or_are_skipped() {
    let tmp = tempfile::tempdir().expect("tmp");
    let seq = tmp.path().join("seq");
    synth("office0", "30", &seq);
    // Frame 10's colour image cut short, frame 20's depth image the wrong size.
    let truncated = rgb_file(&seq, "rgb.txt", 10);
    let bytes = std::fs::read(&truncated).expect("png");
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).expect("cut");
    let small = rgb_file(&seq, "depth.txt", 20);
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(32, 24)
        .save(&small)
        .expect("small depth");

    let args = |out: &Path| {
        vec![
            "run".to_owned(),
            "--dataset".into(),
            s(&seq).into(),
            "--out".into(),
            s(out).into(),
            "--depth".into(),
            "degraded-gt".into(),
            "--quiet".into(),
        ]
    };
    let stopped = tmp.path().join("stopped");
    let a = args(&stopped);
    let (ok, _, err) = cnnslam(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!ok);
    let name = truncated.file_name().expect("name").to_string_lossy();
    assert!(err.contains("frame 10") && err.contains(&*name), "{err}");
    assert!(err.contains("--skip-bad-frames"), "{err}");
    // The frames before it are kept, in every output.
    let report = json(&stopped.join("run.json"));
    assert_eq!(report["last_frame"], 9);
    assert!(report["stopped_by"]
        .as_str()
        .is_some_and(|e| e.contains(&*name)));
    assert_eq!(data_lines(&stopped.join("tracking.txt")).len(), 10);
    assert!(stopped.join("map.ply").is_file());

    let skipped = tmp.path().join("skipped");
    let mut a = args(&skipped);
    a.push("--skip-bad-frames".into());
    let (ok, _, err) = cnnslam(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(ok, "{err}");
    assert!(
        err.contains("frame 10 skipped") && err.contains("frame 20 skipped"),
        "{err}"
    );
    let report = json(&skipped.join("run.json"));
    let listed: Vec<u64> = report["skipped_frames"]
        .as_array()
        .expect("skipped frames")
        .iter()
        .map(|f| f["index"].as_u64().expect("index"))
        .collect();
    assert_eq!(listed, vec![10, 20]);
    assert!(report["skipped_frames"][1]["error"]
        .as_str()
        .is_some_and(|e| e.contains("32×24")));
    assert_eq!(report["frames"], 28);
    assert_eq!(report["last_frame"], 29);
    assert!(report["stopped_by"].is_null());

    // A missing image is refused when the sequence is opened, unless skipping.
    std::fs::remove_file(&truncated).expect("rm");
    let (ok, _, err) = cnnslam(
        &args(&tmp.path().join("missing"))
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(!ok);
    assert!(
        err.contains("rgb.txt:") && err.contains("does not exist"),
        "{err}"
    );
    let mut a = args(&tmp.path().join("missing-skipped"));
    a.push("--skip-bad-frames".into());
    let (ok, _, err) = cnnslam(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(ok, "{err}");
    assert!(err.contains("frame 10 skipped"), "{err}");
}

#[test]
fn an_interrupted_synth_leaves_a_shorter_sequence_that_reads_back() {
    let tmp = tempfile::tempdir().expect("tmp");
    let seq = tmp.path().join("seq");
    let child = spawn(&[
        "synth",
        "--preset",
        "office0",
        "--frames",
        "600",
        "--width",
        "320",
        "--height",
        "240",
        "--out",
        s(&seq),
    ]);
    wait_until("the first frames", || {
        seq.join("rgb").is_dir() && common::files(&seq.join("rgb"), ".png").len() >= 3
    });
    signal(&child, "INT");
    let (code, err) = finish(child);
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("a complete sequence of its own"), "{err}");
    let frames = data_lines(&seq.join("rgb.txt")).len();
    assert!((3..600).contains(&frames), "{frames} frames");
    assert_eq!(data_lines(&seq.join("depth.txt")).len(), frames);
    assert_eq!(data_lines(&seq.join("groundtruth.txt")).len(), frames);
    assert_eq!(common::files(&seq.join("rgb"), ".png").len(), frames);
    let (ok, out, err) = cnnslam(&["info", "--dataset", s(&seq)]);
    assert!(ok, "{err}");
    assert!(
        out.lines()
            .any(|l| l.split_whitespace().collect::<Vec<_>>() == ["frames", &frames.to_string()]),
        "{out}"
    );
}

#[test]
fn a_viewer_address_where_nothing_listens_is_a_warning_not_a_hang() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (seq, run) = (tmp.path().join("seq"), tmp.path().join("run"));
    synth("office0", "5", &seq);
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let started = Instant::now();
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&seq),
        "--out",
        s(&run),
        "--depth",
        "degraded-gt",
        "--quiet",
        "--rerun",
        &format!("connect=rerun+http://127.0.0.1:{port}/proxy"),
    ]);
    assert!(ok, "{err}");
    assert!(err.contains("nothing listens at"), "{err}");
    assert!(
        started.elapsed() < Duration::from_secs(60),
        "took {:?}",
        started.elapsed()
    );
    assert!(run.join("run.json").is_file());
}

#[test]
fn force_replaces_what_the_command_wrote_and_nothing_else() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (seq, run, rrd) = (
        tmp.path().join("seq"),
        tmp.path().join("run"),
        tmp.path().join("run.rrd"),
    );
    synth("office0", "4", &seq);
    let run_args = |extra: &[&str]| {
        let mut a = vec![
            "run",
            "--dataset",
            s(&seq),
            "--out",
            s(&run),
            "--depth",
            "degraded-gt",
            "--quiet",
        ];
        a.extend_from_slice(extra);
        cnnslam(&a)
    };
    let save = format!("save={}", s(&rrd));
    let (ok, _, err) = run_args(&["--rerun", &save]);
    assert!(ok, "{err}");
    let (ok, _, err) = run_args(&[]);
    assert!(!ok && err.contains("--force"), "{err}");
    // The run folder is replaced, and the recording with it.
    let (ok, _, err) = run_args(&["--rerun", &save]);
    assert!(!ok && err.contains("--force"), "{err}");
    let (ok, _, err) = run_args(&["--rerun", &save, "--force"]);
    assert!(ok, "{err}");
    assert!(run.join("run.json").is_file() && rrd.is_file());
    // A folder holding something `run` does not write is never emptied.
    std::fs::write(run.join("notes.md"), "mine").expect("notes");
    let (ok, _, err) = run_args(&["--force"]);
    assert!(!ok && err.contains("notes.md"), "{err}");
    assert!(run.join("notes.md").is_file() && run.join("run.json").is_file());

    let (ok, _, err) = cnnslam(&[
        "synth",
        "--preset",
        "office0",
        "--frames",
        "2",
        "--out",
        s(&seq),
    ]);
    assert!(!ok && err.contains("--force"), "{err}");
    let (ok, _, err) = cnnslam(&[
        "synth",
        "--preset",
        "office0",
        "--frames",
        "2",
        "--width",
        "160",
        "--height",
        "120",
        "--out",
        s(&seq),
        "--force",
    ]);
    assert!(ok, "{err}");
    assert_eq!(data_lines(&seq.join("rgb.txt")).len(), 2);

    let pred = tmp.path().join("pred");
    let predict = |force: bool| {
        let mut a = vec![
            "predict",
            "--dataset",
            s(&seq),
            "--out",
            s(&pred),
            "--depth",
            "degraded-gt",
            "--quiet",
        ];
        if force {
            a.push("--force");
        }
        cnnslam(&a)
    };
    assert!(predict(false).0);
    let (ok, _, err) = predict(false);
    assert!(!ok && err.contains("--force"), "{err}");
    let (ok, _, err) = predict(true);
    assert!(ok, "{err}");
}

/// `--mode realtime` with both cores busy with another process: the run ends (no deadlock
/// between its threads) and every frame has a pose or is counted lost or dropped. (The ATE against
/// lock-step on the ICL-like presets: `tests/long_run.rs`.)
#[test]
fn realtime_under_load_ends_with_every_frame_accounted_for() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (seq, run) = (tmp.path().join("seq"), tmp.path().join("run"));
    synth("office0", "60", &seq);
    let _load = common::Load::start();
    let mut child = spawn(&[
        "run",
        "--dataset",
        s(&seq),
        "--out",
        s(&run),
        "--mode",
        "realtime",
        "--quiet",
    ]);
    let started = Instant::now();
    // Two seconds of camera: a run that has not ended in two minutes is stuck.
    wait_until("the realtime run to end", || {
        child.try_wait().expect("wait").is_some()
    });
    let (code, err) = finish(child);
    assert_eq!(code, Some(0), "{err}");
    eprintln!(
        "60 frames under load in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    let report = json(&run.join("run.json"));
    assert_eq!(report["frames"].as_u64(), Some(60));
    let lost = report["tracking"]["lost_frames"].as_u64().expect("lost");
    let dropped = report["dropped_frames"].as_array().expect("dropped").len() as u64;
    assert_eq!(
        common::trajectory_poses(&run) as u64 + lost + dropped,
        60,
        "{report}"
    );
}
