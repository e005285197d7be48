//! `cnnslam-train` end to end on two tiny rendered rooms: checkpoints, the loss log and
//! held-out scores are written; existing output and missing data are clear errors.

use std::path::Path;
use std::process::Command;

mod common;

use common::render;

fn train(args: &[&str]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_cnnslam-train"))
        .args(args)
        .output()
        .expect("runs cnnslam-train");
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn trains_scores_and_refuses_to_overwrite() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (data, holdout, out) = (
        tmp.path().join("data"),
        tmp.path().join("holdout"),
        tmp.path().join("out"),
    );
    render("living0", 3, &data.join("room-000"));
    render("office0", 2, &holdout.join("room-000"));
    let s = |p: &Path| p.to_str().expect("utf-8").to_owned();
    let args = [
        "--data".to_owned(),
        s(&data),
        "--holdout".to_owned(),
        s(&holdout),
        "--out".to_owned(),
        s(&out),
        "--epochs".to_owned(),
        "2".to_owned(),
        "--batch".to_owned(),
        "2".to_owned(),
        "--base-channels".to_owned(),
        "8".to_owned(),
        "--crop-width".to_owned(),
        "64".to_owned(),
        "--crop-height".to_owned(),
        "32".to_owned(),
    ];
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let (ok, err) = train(&refs);
    assert!(ok, "{err}");
    assert!(err.contains("3 training views, 2 held out"), "{err}");
    assert!(err.contains("epoch 2: held out"), "{err}");
    for epoch in 1..=2 {
        assert!(out.join(format!("model-epoch-{epoch:03}.bpk")).is_file());
    }
    let command = std::fs::read_to_string(out.join("command.txt")).expect("command");
    assert!(command.contains("--base-channels 8"), "{command}");
    let log = std::fs::read_to_string(out.join("losses.csv")).expect("log");
    // A header, two steps per epoch and one held-out row per epoch.
    assert_eq!(log.lines().count(), 1 + 2 * 2 + 2, "{log}");
    // The loss curves as a picture, and what export needs to know about the network.
    let plot = image::open(out.join("losses.png")).expect("losses.png");
    assert_eq!((plot.width(), plot.height()), (900, 720));
    let network = std::fs::read_to_string(out.join("network.json")).expect("network.json");
    assert!(network.contains("\"base_channels\": 8"), "{network}");
    // Resuming from a checkpoint into the same folder is refused; into a new one it works.
    let checkpoint = s(&out.join("model-epoch-002.bpk"));
    let mut again = refs.clone();
    again.extend(["--resume", &checkpoint]);
    let (ok, err) = train(&again);
    assert!(!ok && err.contains("exists"), "{err}");
    let resumed = s(&tmp.path().join("resumed"));
    let position = again.iter().position(|a| *a == "--out").expect("--out") + 1;
    again[position] = &resumed;
    let (ok, err) = train(&again);
    assert!(ok, "{err}");
    // A checkpoint of another network size is refused by name.
    let other = s(&tmp.path().join("other"));
    again[position] = &other;
    let width = again
        .iter()
        .position(|a| *a == "--base-channels")
        .expect("--base-channels")
        + 1;
    again[width] = "16";
    let (ok, err) = train(&again);
    assert!(
        !ok && err.contains("not a checkpoint of this network"),
        "{err}"
    );
    // No rooms: a clear error naming the folder.
    let (ok, err) = train(&["--data", &s(tmp.path()), "--out", &s(&tmp.path().join("x"))]);
    assert!(!ok && err.contains("no sequence folders"), "{err}");
    // A negative weight of the gradient loss is refused before anything is read or written.
    let (ok, err) = train(&[
        "--data",
        &s(tmp.path()),
        "--out",
        &s(&tmp.path().join("y")),
        "--gradient-loss=-1",
    ]);
    assert!(
        !ok && err.contains("--gradient-loss must be 0 or more"),
        "{err}"
    );
    assert!(!tmp.path().join("y").exists());
}

#[test]
fn a_continued_run_is_the_run_that_did_not_stop() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("data");
    render("living0", 4, &data.join("room-000"));
    let s = |p: &Path| p.to_str().expect("utf-8").to_owned();
    let common = |out: &Path, epochs: &str| -> Vec<String> {
        [
            "--data",
            &s(&data),
            "--out",
            &s(out),
            "--epochs",
            epochs,
            "--batch",
            "2",
            "--base-channels",
            "8",
            "--crop-width",
            "64",
            "--crop-height",
            "32",
            // Class weights, a real camera's faults and a recording scored each epoch (the
            // room stands in for one) go on as exactly as the rest.
            "--class-balance",
            "median-frequency",
            "--camera-effects",
            "--real",
            &s(&data.join("room-000")),
            "--real-every",
            "2",
        ]
        .iter()
        .map(|a| (*a).to_owned())
        .collect()
    };
    let run = |args: &[String]| {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        train(&refs)
    };
    let (straight, stopped) = (tmp.path().join("straight"), tmp.path().join("stopped"));
    let (ok, err) = run(&common(&straight, "3"));
    assert!(ok, "{err}");
    let (ok, err) = run(&common(&stopped, "1"));
    assert!(ok, "{err}");
    // An epoch cut short: rows of epoch 2 in the log, no state for it.
    let log = stopped.join("losses.csv");
    let mut text = std::fs::read_to_string(&log).expect("log");
    text.push_str("2,3,9.9,9.9,,,,,,\n");
    std::fs::write(&log, text).expect("log");
    let continued = [
        "--continue".to_owned(),
        s(&stopped),
        "--epochs".to_owned(),
        "3".to_owned(),
    ];
    let (ok, err) = run(&continued);
    assert!(ok && err.contains("after epoch 1"), "{err}");
    let read = |p: &Path| std::fs::read_to_string(p.join("losses.csv")).expect("log");
    // The same steps with the same losses: weights, Adam's state and the generator went on.
    assert_eq!(read(&straight), read(&stopped));
    let real = |p: &Path| std::fs::read_to_string(p.join("real.csv")).expect("real.csv");
    assert_eq!(real(&straight), real(&stopped));
    assert_eq!(
        real(&straight).lines().count(),
        1 + 3,
        "{}",
        real(&straight)
    );
    let command = std::fs::read_to_string(stopped.join("command.txt")).expect("command");
    assert!(command.contains("# continued after epoch 1"), "{command}");
    // A setting the run would ignore is refused, not silently dropped.
    let mut other = continued.to_vec();
    other.extend(["--lr".to_owned(), "1e-4".to_owned()]);
    let (ok, err) = run(&other);
    assert!(!ok && err.contains("cannot be used with"), "{err}");
    // A finished run goes on only with more epochs; a folder without epochs is refused.
    let (ok, err) = run(&continued);
    assert!(!ok && err.contains("already trained for 3 epochs"), "{err}");
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).expect("dir");
    let (ok, err) = run(&["--continue".to_owned(), s(&empty)]);
    assert!(!ok && err.contains("args.json"), "{err}");
}

/// Ctrl-C stops training at the next batch with exit status 130, the finished epochs on disk
/// whole, and `--continue` goes on from the last of them.
#[test]
fn an_interrupt_keeps_the_finished_epochs() {
    let tmp = tempfile::tempdir().expect("tmp");
    let data = tmp.path().join("data");
    render("living0", 4, &data.join("room-000"));
    let out = tmp.path().join("run");
    let s = |p: &Path| p.to_str().expect("utf-8").to_owned();
    let child = Command::new(env!("CARGO_BIN_EXE_cnnslam-train"))
        .args(["--data", &s(&data), "--out", &s(&out), "--epochs", "500"])
        .args(["--batch", "2", "--base-channels", "8"])
        .args(["--crop-width", "64", "--crop-height", "32"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("runs cnnslam-train");
    let started = std::time::Instant::now();
    while !out.join("state-epoch-001.json").exists() {
        assert!(started.elapsed().as_secs() < 300, "no epoch finished");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(killed.success());
    let o = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("--continue"), "{err}");
    let names: Vec<String> = std::fs::read_dir(&out)
        .expect("ls")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.iter().any(|n| n.contains(".partial-")), "{names:?}");
    let last = (1..500)
        .take_while(|e| out.join(format!("state-epoch-{e:03}.json")).exists())
        .last()
        .expect("an epoch");
    let (ok, err) = train(&["--continue", &s(&out), "--epochs", &(last + 1).to_string()]);
    assert!(ok && err.contains(&format!("after epoch {last}")), "{err}");
}
