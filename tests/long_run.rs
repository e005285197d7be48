//! The long runs of docs/performance.md and docs/reliability.md (`--ignored`; tens of minutes
//! on 2 cores):
//!
//! ```text
//! cargo test --release --workspace --all-features --test long_run -- --ignored --nocapture
//! ```
//!
//! - 10 000 frames, three laps round a room at 320×240 (`synth --preset long-loop`), map and
//!   pose graph on: resident memory, threads and open files sampled from `/proc` every second
//!   must level off once the first lap has mapped the room, and frames/s must hold.
//! - `--mode realtime` with both cores loaded by a second process: every frame is in the
//!   trajectory or counted lost in `run.json`, and the ATE over the ICL-like presets and four
//!   depth sources (the network, degraded ground truth under three seeds) stays within 10 % of
//!   lock-step's (no preset at twice its own: a lost track).
//!
//! `CNNSLAM_LONG_RUN_DIR` keeps the rendered sequences there (a rerun then skips rendering,
//! ~2 GB for the 10 000 frames); `CNNSLAM_LONG_RUN_FRAMES` shortens the first run.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{cnnslam, json, s, trajectory_poses, Load};

/// Where the sequences go: `CNNSLAM_LONG_RUN_DIR`, else a temporary folder.
fn work_dir() -> (PathBuf, Option<tempfile::TempDir>) {
    match std::env::var_os("CNNSLAM_LONG_RUN_DIR") {
        Some(dir) => {
            std::fs::create_dir_all(&dir).expect("CNNSLAM_LONG_RUN_DIR");
            (PathBuf::from(dir), None)
        }
        None => {
            let tmp = tempfile::tempdir().expect("tmp");
            (tmp.path().to_owned(), Some(tmp))
        }
    }
}

/// Renders `preset` into `dir` unless a sequence of `frames` frames is there already.
fn render(preset: &str, frames: usize, dir: &Path) {
    let rgb = dir.join("rgb.txt");
    let have = std::fs::read_to_string(&rgb)
        .map(|t| t.lines().filter(|l| !l.starts_with('#')).count())
        .unwrap_or(0);
    if have == frames {
        return;
    }
    let frames = frames.to_string();
    let args = [
        "synth",
        "--preset",
        preset,
        "--frames",
        &frames,
        "--out",
        s(dir),
        "--force",
    ];
    let (ok, _, err) = cnnslam(&args);
    assert!(ok, "{err}");
}

/// One sample of the process: seconds since start, resident MiB, threads, open files, and the
/// last frame its progress lines reported.
#[derive(Clone, Copy, Debug)]
struct Sample {
    secs: f64,
    rss_mib: f64,
    threads: usize,
    files: usize,
    frame: usize,
}

/// `VmRSS` (MiB) and `Threads` of `/proc/PID/status`, and the entries of `/proc/PID/fd`.
fn sample_process(pid: u32) -> Option<(f64, usize, usize)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| -> Option<f64> {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse().ok())
    };
    let rss_kib = field("VmRSS:")?;
    let threads = field("Threads:")?;
    let files = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count();
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    Some((rss_kib / 1024.0, threads as usize, files))
}

/// Runs `cnnslam` with `args`, sampling it every `every` until it exits; the samples and the
/// frames/s of each progress line (`--progress-every`).
fn run_sampled(args: &[&str], every: Duration) -> (Vec<Sample>, Vec<(usize, f64)>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_cnnslam"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs cnnslam");
    let rates = Arc::new(Mutex::new(Vec::<(usize, f64)>::new()));
    let stderr = child.stderr.take().expect("stderr");
    let lines = Arc::clone(&rates);
    let log = std::thread::Builder::new()
        .name("progress".into())
        .spawn(move || {
            let mut all = String::new();
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if let Some(rate) = progress_line(&line) {
                    lines.lock().expect("lock").push(rate);
                }
                all.push_str(&line);
                all.push('\n');
            }
            all
        })
        .expect("thread");
    let (start, mut samples) = (Instant::now(), Vec::new());
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status;
        }
        if let Some((rss_mib, threads, files)) = sample_process(child.id()) {
            let frame = rates.lock().expect("lock").last().map_or(0, |r| r.0);
            samples.push(Sample {
                secs: start.elapsed().as_secs_f64(),
                rss_mib,
                threads,
                files,
                frame,
            });
        }
        std::thread::sleep(every);
    };
    let err = log.join().expect("log");
    assert!(status.success(), "{err}");
    let rates = rates.lock().expect("lock").clone();
    (samples, rates)
}

/// `progress: frame N/M, R frames/s, …` → (N, R).
fn progress_line(line: &str) -> Option<(usize, f64)> {
    let rest = line.strip_prefix("progress: frame ")?;
    let (frame, rest) = rest.split_once('/')?;
    let rate = rest.split(", ").nth(1)?.strip_suffix(" frames/s")?;
    Some((frame.parse().ok()?, rate.parse().ok()?))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

#[test]
#[ignore = "long: 10 000 frames (docs/performance.md)"]
fn ten_thousand_frames_in_memory_that_levels_off() {
    let frames: usize = std::env::var("CNNSLAM_LONG_RUN_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let (dir, _tmp) = work_dir();
    let (seq, out) = (dir.join("long-loop"), dir.join("long-loop-run"));
    let started = Instant::now();
    render("long-loop", frames, &seq);
    eprintln!("rendered in {:.0} s", started.elapsed().as_secs_f64());
    let args = [
        "run",
        "--dataset",
        s(&seq),
        "--out",
        s(&out),
        "--force",
        "--progress-every",
        "2",
    ];
    let (samples, rates) = run_sampled(&args, Duration::from_secs(1));
    let report = json(&out.join("run.json"));
    assert_eq!(report["frames"].as_u64(), Some(frames as u64));

    // Table for docs/performance.md: one row per tenth of the frames.
    let mut csv = String::from("secs,rss_mib,threads,open_files,frame\n");
    for x in &samples {
        csv.push_str(&format!(
            "{:.1},{:.1},{},{},{}\n",
            x.secs, x.rss_mib, x.threads, x.files, x.frame
        ));
    }
    std::fs::write(dir.join("long-loop-samples.csv"), csv).expect("csv");
    eprintln!("frame   resident MiB  threads  open files  frames/s");
    for tenth in 1..=10 {
        let upto = frames * tenth / 10;
        let last = samples
            .iter()
            .rev()
            .find(|x| x.frame <= upto && x.frame > 0);
        let rate = rates
            .iter()
            .rev()
            .find(|r| r.0 <= upto)
            .map_or(0.0, |r| r.1);
        if let Some(x) = last {
            eprintln!(
                "{upto:>6}  {:>12.0}  {:>7}  {:>10}  {rate:>8.1}",
                x.rss_mib, x.threads, x.files
            );
        }
    }
    eprintln!(
        "keyframes {}, reused {}, graph {}",
        report["keyframes"].as_array().map_or(0, Vec::len),
        report["tracking"]["reused_keyframes"],
        report["graph"]["keyframes"]
    );

    // While frames are tracked (the map is written after the last one): the first lap against
    // the other two.
    let lap = frames / 3;
    let during = |from: usize, to: usize| -> Vec<Sample> {
        samples
            .iter()
            .filter(|x| x.frame > from && x.frame <= to)
            .copied()
            .collect()
    };
    let (first, later) = (during(0, lap), during(lap, frames - frames / 50));
    let (second, third) = (during(lap, 2 * lap), during(2 * lap, frames - frames / 50));
    assert!(
        !first.is_empty() && !second.is_empty() && !third.is_empty(),
        "{samples:?}"
    );
    let peak = |v: &[Sample], f: fn(&Sample) -> f64| v.iter().map(f).fold(0.0, f64::max);
    let rss = |v: &[Sample]| peak(v, |x| x.rss_mib);
    eprintln!(
        "resident peak by lap: {:.0}, {:.0}, {:.0} MiB",
        rss(&first),
        rss(&second),
        rss(&third)
    );
    assert!(
        rss(&later) <= 1.25 * rss(&first) && rss(&third) <= 1.05 * rss(&second),
        "resident memory grows with the frames: {:.0} MiB in the first lap, {:.0} in the \
         second, {:.0} in the third",
        rss(&first),
        rss(&second),
        rss(&third)
    );
    #[expect(clippy::cast_precision_loss)]
    let (threads_first, threads_later) = (
        peak(&first, |x| x.threads as f64),
        peak(&later, |x| x.threads as f64),
    );
    assert!(
        threads_later <= threads_first,
        "threads grow: {threads_first} → {threads_later}"
    );
    #[expect(clippy::cast_precision_loss)]
    let (files_first, files_later) = (
        peak(&first, |x| x.files as f64),
        peak(&later, |x| x.files as f64),
    );
    // A frame's images are open for a moment while the reader decodes them.
    assert!(
        files_later <= files_first + 2.0,
        "open files grow: {files_first} → {files_later}"
    );
    let rate_of = |from: usize, to: usize| {
        median(
            rates
                .iter()
                .filter(|r| r.0 > from && r.0 <= to)
                .map(|r| r.1)
                .collect(),
        )
    };
    let (rate_first, rate_last) = (rate_of(0, lap), rate_of(2 * lap, frames));
    assert!(
        rate_last >= 0.7 * rate_first,
        "frames/s fall: {rate_first:.1} in the first lap, {rate_last:.1} in the last"
    );
}

/// The depth sources the realtime comparison runs with: the shipped network, and degraded
/// ground truth under three seeds of its error model (three imitated networks). One run is one
/// draw: with a CNN's depth errors the ATE of a preset moves by up to 2× between seeds, and by
/// as much for one seed when mapping answers a few tens of milliseconds later without any load
/// (docs/reliability.md), so the comparison is over all of them.
const DEGRADED_SEEDS: [u64; 3] = [1, 2, 3];

#[test]
#[ignore = "long: six 640×480 presets, four depth sources, twice each (docs/reliability.md)"]
fn realtime_under_load_loses_no_pose_and_keeps_the_accuracy() {
    let (dir, _tmp) = work_dir();
    let mut sources: Vec<(String, Vec<String>)> = vec![("cnn".into(), Vec::new())];
    for seed in DEGRADED_SEEDS {
        let config = dir.join(format!("degraded-seed-{seed}.toml"));
        std::fs::write(&config, format!("[degraded_gt]\nseed = {seed}\n")).expect("config");
        sources.push((
            format!("degraded-{seed}"),
            vec![
                "--depth".into(),
                "degraded-gt".into(),
                "--config".into(),
                s(&config).into(),
            ],
        ));
    }
    let (mut worst, mut sums): (f64, [f64; 2]) = (0.0, [0.0; 2]);
    for preset in [
        "office0", "office1", "office2", "living0", "living1", "living2",
    ] {
        let seq = dir.join(preset);
        render(preset, 300, &seq);
        let ate = |source: &(String, Vec<String>), mode: &str, loaded: bool| {
            let out = dir.join(format!("{preset}-{}-{mode}", source.0));
            let _load = loaded.then(Load::start);
            let mut args = vec![
                "run",
                "--dataset",
                s(&seq),
                "--out",
                s(&out),
                "--force",
                "--quiet",
                "--mode",
                mode,
            ];
            args.extend(source.1.iter().map(String::as_str));
            let (ok, _, err) = cnnslam(&args);
            assert!(ok, "{preset} {mode}: {err}");
            let report = json(&out.join("run.json"));
            let frames = report["frames"].as_u64().expect("frames");
            let lost = report["tracking"]["lost_frames"].as_u64().expect("lost");
            let skipped = report["skipped_frames"].as_array().map_or(0, Vec::len) as u64;
            let dropped = report["dropped_frames"].as_array().map_or(0, Vec::len) as u64;
            assert_eq!(frames, 300, "{preset} {mode}: every frame read");
            assert_eq!(
                trajectory_poses(&out) as u64 + lost + skipped + dropped,
                frames,
                "{preset} {mode}: every frame has a pose or is counted"
            );
            if loaded {
                eprintln!(
                    "{preset} {}: {dropped} frames dropped, {} refinements skipped",
                    source.0, report["timings"]["skipped_refinements"]
                );
            }
            report["ate_se3_rmse_m"].as_f64().expect("ate")
        };
        let mut preset_sums = [0.0; 2];
        for source in &sources {
            let lock_step = ate(source, "lock-step", false);
            let realtime = ate(source, "realtime", true);
            eprintln!(
                "{preset} {}: lock-step {:.2} cm, realtime under load {:.2} cm ({:.2}×)",
                source.0,
                lock_step * 100.0,
                realtime * 100.0,
                realtime / lock_step
            );
            preset_sums[0] += lock_step;
            preset_sums[1] += realtime;
        }
        let ratio = preset_sums[1] / preset_sums[0];
        eprintln!("{preset}: realtime under load {ratio:.2}× lock-step");
        worst = worst.max(ratio);
        sums[0] += preset_sums[0];
        sums[1] += preset_sums[1];
    }
    // Over the suite and the sources, realtime under load keeps lock-step's accuracy within
    // 10 %; one preset alone moves more either way (its runs are a few draws of a spread as
    // wide as the goal: docs/reliability.md). Twice lock-step's ATE is a track that was lost
    // and found again wrong.
    let suite = sums[1] / sums[0];
    eprintln!("suite: realtime under load {suite:.2}× lock-step, worst preset {worst:.2}×");
    assert!(
        suite <= 1.1,
        "realtime under load {suite:.2}× the lock-step ATE over the suite"
    );
    assert!(
        worst < 2.0,
        "a preset {worst:.2}× its lock-step ATE: a lost track"
    );
}
