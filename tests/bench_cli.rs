//! `cnnslam bench` end to end (issue 22): a small suite run with two jobs, its report against
//! `cnnslam eval` of the same cells, a resumed bench that skips finished cells and recomputes
//! an unfinished one, two shards merged into the same figures, a missing recording reported
//! as missing, and bad suites refused.

mod common;

use common::{cnnslam, json, manifest_dir, s};

use std::fs;
use std::path::Path;

const SUITE: &str = r#"
name = "tiny"
[[sequence]]
name = "living0"
preset = "living0"
frames = 12
width = 160
height = 120
[[sequence]]
name = "absent"
path = "no-such-recording"
[[method]]
name = "cnn-slam"
[[method]]
name = "fcrn"
flags = ["--no-refine"]
[[predictor]]
name = "degraded-gt"
depth = "degraded-gt"
seeds = [7, 8]
"#;

fn bench(suite: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "bench",
        s(suite),
        "--out",
        s(out),
        "--data",
        s(suite.parent().expect("dir")),
    ];
    args.extend_from_slice(extra);
    let (ok, stdout, err) = cnnslam(&args);
    assert!(ok, "{stdout}\n{err}");
    stdout
}

/// The figures of every finished cell, timings left out.
fn figures(dir: &Path) -> Vec<(String, Vec<Option<f64>>)> {
    let report = json(&dir.join("report.json"));
    let mut out: Vec<_> = report["results"]
        .as_array()
        .expect("results")
        .iter()
        .map(|c| {
            let keys = [
                "ate_se3_m",
                "ate_sim3_m",
                "rotation_ate_deg",
                "accurate_percent",
                "raw_accurate_percent",
                "label_miou_percent",
            ];
            (
                c["id"].as_str().expect("id").to_owned(),
                keys.iter().map(|k| c[*k].as_f64()).collect(),
            )
        })
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

#[test]
fn a_suite_runs_resumes_shards_and_merges() {
    let tmp = tempfile::tempdir().expect("tmp");
    let suite = tmp.path().join("tiny.toml");
    fs::write(&suite, SUITE).expect("suite");
    let (ok, listed, _) = cnnslam(&["bench", s(&suite), "--list"]);
    assert!(ok);
    assert_eq!(listed.lines().count(), 8);
    assert_eq!(
        listed.lines().next(),
        Some("living0/cnn-slam/degraded-gt/s7")
    );

    let all = tmp.path().join("all");
    let first = bench(&suite, &all, &["--jobs", "2"]);
    assert!(
        first.contains("4 cells finished, 4 missing, 0 failed"),
        "{first}"
    );
    let report = fs::read_to_string(all.join("report.md")).expect("report");
    assert!(
        report.contains("| `absent` | missing | missing |"),
        "{report}"
    );
    assert!(report.contains("no-such-recording does not exist"));
    for chart in ["ate_se3_cm", "accurate_percent", "label_miou_percent"] {
        assert!(
            all.join("charts").join(format!("{chart}.png")).exists(),
            "{chart}"
        );
    }
    // The report's figures are `cnnslam eval`'s of the same cells.
    let cell = all.join("cells/living0/cnn-slam/degraded-gt/s8");
    let eval = json(&cell.join("eval.json"));
    let record = json(&cell.join("cell.json"));
    assert_eq!(
        record["ate_se3_m"].as_f64(),
        eval["ate"]["translation_error_m"]["rmse"].as_f64()
    );
    assert_eq!(
        record["accurate_percent"].as_f64(),
        eval["depth"]["accurate_percent"].as_f64()
    );
    assert!(record["settings_hash"]
        .as_str()
        .is_some_and(|h| h.len() == 64));
    assert!(fs::read_to_string(cell.join("settings.toml"))
        .expect("settings")
        .contains("seed = 8"));
    let csv = fs::read_to_string(all.join("cells.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 5);

    // A bench interrupted in the middle of a cell: only that one is computed again.
    fs::remove_file(cell.join("cell.json")).expect("unfinish");
    let again = bench(&suite, &all, &[]);
    assert_eq!(again.matches("skip ").count(), 3, "{again}");
    assert!(
        again.contains("done living0/cnn-slam/degraded-gt/s8"),
        "{again}"
    );
    assert_eq!(again.matches("done ").count(), 1, "{again}");
    assert_eq!(
        json(&cell.join("cell.json"))["ate_se3_m"],
        record["ate_se3_m"]
    );

    // Two shards and their merge give the same figures as the whole bench.
    let (one, two, merged) = (
        tmp.path().join("one"),
        tmp.path().join("two"),
        tmp.path().join("merged"),
    );
    bench(&suite, &one, &["--shard", "1/2"]);
    bench(&suite, &two, &["--shard", "2/2"]);
    assert_eq!(figures(&one).len() + figures(&two).len(), 4);
    let (ok, out, err) = cnnslam(&["bench", "merge", "--out", s(&merged), s(&one), s(&two)]);
    assert!(ok && out.contains("4 cells finished"), "{out}\n{err}");
    assert_eq!(figures(&merged), figures(&all));

    // Merging benches of different suites is refused; a folder of another suite too.
    let other = tmp.path().join("other.toml");
    fs::write(&other, SUITE.replace("frames = 12", "frames = 10")).expect("suite");
    let elsewhere = tmp.path().join("elsewhere");
    bench(
        &other,
        &elsewhere,
        &["--cell", "absent/fcrn/degraded-gt/s7"],
    );
    let (ok, _, err) = cnnslam(&[
        "bench",
        "merge",
        "--out",
        s(&tmp.path().join("m2")),
        s(&one),
        s(&elsewhere),
    ]);
    assert!(!ok && err.contains("different suites"), "{err}");
    let (ok, _, err) = cnnslam(&["bench", s(&other), "--out", s(&all)]);
    assert!(!ok && err.contains("belongs to another suite"), "{err}");
}

#[test]
fn bad_suites_and_arguments_are_clear_errors() {
    let tmp = tempfile::tempdir().expect("tmp");
    let suite = tmp.path().join("bad.toml");
    fs::write(
        &suite,
        SUITE.replace("frames = 12", "frames = 12\nfps = 30"),
    )
    .expect("suite");
    let (ok, _, err) = cnnslam(&["bench", s(&suite), "--list"]);
    assert!(
        !ok && err.contains("bad.toml") && err.contains("fps") && err.contains("line"),
        "{err}"
    );
    fs::write(
        &suite,
        SUITE.replace("name = \"fcrn\"", "name = \"cnn-slam\""),
    )
    .expect("suite");
    let (ok, _, err) = cnnslam(&["bench", s(&suite), "--list"]);
    assert!(
        !ok && err.contains("method \"cnn-slam\" is given twice"),
        "{err}"
    );
    fs::write(&suite, SUITE).expect("suite");
    let out = tmp.path().join("out");
    for (args, expected) in [
        (vec!["--shard", "3/2"], "K/N"),
        (vec!["--cell", "nope"], "no cell \"nope\""),
        (vec!["--jobs", "0"], "at least 1"),
    ] {
        let mut all = vec!["bench", s(&suite), "--out", s(&out)];
        all.extend(args);
        let (ok, _, err) = cnnslam(&all);
        assert!(!ok && err.contains(expected), "{err}");
    }
    let (ok, _, err) = cnnslam(&["bench", s(&tmp.path().join("none.toml")), "--list"]);
    assert!(!ok && err.contains("none.toml"), "{err}");
}

/// The shipped suites parse, with the cells docs/bench.md counts.
#[test]
fn the_shipped_suites_list_their_cells() {
    let dir = Path::new(&manifest_dir()).join("../../configs/bench");
    for (name, cells) in [
        ("synthetic", 150),
        ("table51", 27),
        ("real", 3),
        ("relative", 42),
    ] {
        let file = dir.join(format!("{name}.toml"));
        let (ok, out, err) = cnnslam(&["bench", s(&file), "--list"]);
        assert!(ok, "{name}: {err}");
        assert_eq!(out.lines().count(), cells, "{name}");
    }
}

/// SIGTERM to the bench alone (as a batch scheduler sends it): the running cell is stopped,
/// not counted as failed, the report has the finished cells, the exit status is 130; the same
/// command then goes on with the rest and skips what was finished.
#[test]
fn an_interrupted_bench_goes_on_where_it_stopped() {
    let tmp = tempfile::tempdir().expect("tmp");
    let suite = tmp.path().join("tiny.toml");
    let three_seeds = SUITE
        .replace("seeds = [7, 8]", "seeds = [7, 8, 9]")
        .replace("frames = 12", "frames = 30");
    fs::write(&suite, three_seeds).expect("suite");
    let out = tmp.path().join("bench");
    let args = [
        "bench",
        s(&suite),
        "--out",
        s(&out),
        "--data",
        s(tmp.path()),
        "--jobs",
        "1",
    ];
    let child = common::spawn(&args);
    common::wait_until("the first finished cell", || {
        fs::read_to_string(out.join("bench.log")).is_ok_and(|l| l.contains("\ndone "))
    });
    common::signal(&child, "TERM");
    let o = child.wait_with_output().expect("wait");
    let (stdout, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert_eq!(o.status.code(), Some(130), "{stdout}\n{err}");
    assert!(err.contains("the same command goes on"), "{err}");
    let finished = figures(&out).len();
    assert!((1..6).contains(&finished), "{finished} cells finished");
    assert!(
        json(&out.join("report.json"))["failed"]
            .as_array()
            .is_some_and(Vec::is_empty),
        "an interrupted cell is not a failed one"
    );

    let (ok, stdout, err) = cnnslam(&args);
    assert!(ok, "{stdout}\n{err}");
    assert_eq!(stdout.matches("(finished)").count(), finished, "{stdout}");
    assert_eq!(figures(&out).len(), 6);
}
