//! One consistent command line: the network is `run`'s default keyframe depth, one `--mode`,
//! `--dataset` everywhere, `eval` subcommands, and the spellings of 0.1 still working for one
//! release with a deprecation warning.

mod common;

use common::{cnnslam, json, s, synth_small};

#[test]
fn run_defaults_to_the_network_and_takes_one_mode() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth_small("office0", "4", &data);
    let out = tmp.path().join("run");
    // stderr is a pipe here, as in a batch job: progress lines instead of a bar.
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&out),
        "--progress-every",
        "0.001",
    ]);
    assert!(ok, "{err}");
    assert!(
        err.contains("progress: frame ") && err.contains("/4, "),
        "{err}"
    );
    assert!(
        err.contains(" frames/s, ") && err.contains(" keyframes, quality "),
        "{err}"
    );
    let report = json(&out.join("run.json"));
    assert_eq!(
        report["depth_source"], "cnn",
        "monocular unless asked otherwise"
    );
    assert_eq!(report["mode"], "lock-step");
    assert!(!err.contains("deprecated"), "{err}");

    let (ok, _, err) = cnnslam(&[
        "predict",
        "--dataset",
        s(&data),
        "--out",
        "x",
        "--progress-every",
        "-1",
    ]);
    assert!(!ok && err.contains("0 or more"), "{err}");
    let (ok, _, err) = cnnslam(&["run", "--dataset", s(&data), "--out", "x", "--mode", "fast"]);
    assert!(
        !ok && err.contains("lock-step, realtime, free-running"),
        "{err}"
    );
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        "x",
        "--no-cnn",
        "--no-refine",
    ]);
    assert!(!ok && err.contains("--no-refine"), "{err}");
}

#[test]
fn old_spellings_work_with_a_deprecation_warning() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("seq");
    synth_small("office0", "4", &data);

    let (ok, stdout, err) = cnnslam(&["info", s(&data)]);
    assert!(ok, "{err}");
    assert!(stdout.contains("frames       4"), "{stdout}");
    assert!(
        err.contains("deprecated") && err.contains("info --dataset"),
        "{err}"
    );

    let out = tmp.path().join("run");
    let (ok, _, err) = cnnslam(&[
        "run",
        "--dataset",
        s(&data),
        "--out",
        s(&out),
        "--depth",
        "gt",
        "--realtime",
        "--quiet",
    ]);
    assert!(ok, "{err}");
    assert!(
        err.contains("deprecated") && err.contains("--mode realtime"),
        "{err}"
    );
    assert_eq!(json(&out.join("run.json"))["mode"], "realtime");

    let (ok, stdout, err) = cnnslam(&["eval", "--dataset", s(&data), "--run", s(&out)]);
    assert!(ok, "{err}");
    assert!(stdout.contains("rmse"), "{stdout}");
    assert!(
        err.contains("deprecated") && err.contains("eval run"),
        "{err}"
    );
    let (ok, _, err) = cnnslam(&[
        "eval",
        "--gt",
        s(&data.join("groundtruth.txt")),
        "--est",
        s(&out.join("trajectory.txt")),
    ]);
    assert!(ok && err.contains("eval trajectory"), "{err}");
}

#[test]
fn help_says_what_each_command_does() {
    let (ok, help, err) = cnnslam(&["--help"]);
    assert!(ok, "{err}");
    for command in [
        "synth", "info", "run", "predict", "eval", "map", "bench", "demo",
    ] {
        assert!(
            help.lines().any(|l| l.trim_start().starts_with(command)),
            "{command} in {help}"
        );
        let (ok, _, err) = cnnslam(&[command, "--help"]);
        assert!(ok, "{command} --help: {err}");
    }
    assert!(
        help.contains("shipped network"),
        "demo runs the network: {help}"
    );
    let (ok, eval_help, _) = cnnslam(&["eval", "--help"]);
    assert!(ok);
    for what in ["trajectory", "run", "predictions"] {
        assert!(eval_help.contains(what), "{eval_help}");
    }
    let (ok, run_help, _) = cnnslam(&["run", "--help"]);
    assert!(ok && run_help.contains("[default: cnn]"), "{run_help}");
}
