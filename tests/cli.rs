//! The command line as a user meets it: `info` on each layout, `synth --list`, and clear errors
//! with a non-zero exit for bad input.

mod common;

use common::{cnnslam, s};

use std::fs;

#[test]
fn info_describes_a_synthetic_sequence() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("living");
    let (ok, _, err) = cnnslam(&[
        "synth",
        "--preset",
        "living2",
        "--frames",
        "3",
        "--width",
        "64",
        "--height",
        "48",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(ok, "{err}");
    let (ok, stdout, err) = cnnslam(&["info", "--dataset", out.to_str().expect("utf-8")]);
    assert!(ok, "{err}");
    for want in [
        "format       TUM RGB-D",
        "frames       3",
        "image size   64x48",
        "GT depth     yes (3 of 3 frames)",
        "GT poses     yes (3 of 3 frames)",
        "GT labels    yes (3 of 3 frames)",
        "duration     0.067 s",
    ] {
        assert!(stdout.contains(want), "missing `{want}` in:\n{stdout}");
    }
}

#[test]
fn synth_lists_the_suite() {
    let (ok, stdout, _) = cnnslam(&["synth", "--list"]);
    assert!(ok);
    for name in [
        "office0", "office1", "office2", "living0", "living1", "living2", "tum-xyz", "tum-desk",
        "rotation", "loop",
    ] {
        assert!(
            stdout.lines().any(|l| l.starts_with(name)),
            "{name} not listed:\n{stdout}"
        );
    }
}

#[test]
fn bad_input_exits_non_zero_with_file_and_line() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path().join("broken");
    fs::create_dir_all(&d).expect("mkdir");
    fs::write(
        d.join("rgb.txt"),
        "# TUM\n1.0 rgb/1.png\nnot-a-stamp rgb/2.png\n",
    )
    .expect("w");
    let (ok, _, err) = cnnslam(&["info", "--dataset", d.to_str().expect("utf-8")]);
    assert!(!ok);
    assert!(
        err.contains("rgb.txt:3: expected a timestamp in seconds, found `not-a-stamp`"),
        "{err}"
    );

    let calib = tmp.path().join("bad.yaml");
    fs::write(&calib, "fx: 500\n").expect("w");
    let (ok, _, err) = cnnslam(&[
        "info",
        "--dataset",
        d.to_str().expect("utf-8"),
        "--calib",
        calib.to_str().expect("utf-8"),
    ]);
    assert!(
        !ok && err.contains("bad.yaml") && err.contains("missing `fy`"),
        "{err}"
    );

    let (ok, _, err) = cnnslam(&[
        "synth",
        "--preset",
        "office9",
        "--out",
        tmp.path().join("x").to_str().expect("utf-8"),
    ]);
    assert!(!ok && err.contains("no such preset"), "{err}");

    let cfg = tmp.path().join("bad.toml");
    let out = tmp.path().join("y");
    let synth_config = || cnnslam(&["synth", "--config", s(&cfg), "--out", s(&out)]);
    fs::write(&cfg, "name = \"x\"\nseed = 1\nframes = 10\ncamera = \"icl\"\n[room]\nsize_min = [1.0, 3.0, 2.5]\n").expect("w");
    let (ok, _, err) = synth_config();
    assert!(
        !ok && err.contains("bad.toml") && err.contains("room sizes"),
        "{err}"
    );
    fs::write(
        &cfg,
        "name = \"x\"\nseed = 1\nframes = 10\ncamera = \"icl\"\nlenses = 3\n",
    )
    .expect("w");
    let (ok, _, err) = synth_config();
    assert!(
        !ok && err.contains("unknown field `lenses`") && err.contains("line 5"),
        "{err}"
    );
}

/// Both replay presets read their real TUM trajectories through the dataset reader (fr2/desk
/// has a repeated stamp, which must not stop it).
#[test]
fn replay_presets_render_from_the_real_trajectories() {
    let tmp = tempfile::tempdir().expect("tmp");
    for preset in ["tum-xyz", "tum-desk"] {
        let out = tmp.path().join(preset);
        let (ok, _, err) = cnnslam(&[
            "synth",
            "--preset",
            preset,
            "--frames",
            "2",
            "--width",
            "32",
            "--height",
            "24",
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        assert!(ok, "{preset}: {err}");
        let gt = fs::read_to_string(out.join("groundtruth.txt")).expect("groundtruth");
        assert_eq!(gt.lines().filter(|l| !l.starts_with('#')).count(), 2);
    }
}

/// `--views N --rooms M`: training data from several random rooms, one folder each.
#[test]
fn synth_random_views_of_several_rooms() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("train");
    let (ok, _, err) = cnnslam(&[
        "synth",
        "--preset",
        "living0",
        "--views",
        "3",
        "--rooms",
        "2",
        "--width",
        "32",
        "--height",
        "24",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(ok, "{err}");
    for room in ["room-000", "room-001"] {
        let (ok, stdout, err) =
            cnnslam(&["info", "--dataset", out.join(room).to_str().expect("utf-8")]);
        assert!(
            ok && stdout.contains("frames       3")
                && stdout.contains("GT labels    yes (3 of 3 frames)"),
            "{stdout}{err}"
        );
    }
    let a = fs::read_to_string(out.join("room-000/groundtruth.txt")).expect("gt");
    let b = fs::read_to_string(out.join("room-001/groundtruth.txt")).expect("gt");
    assert_ne!(a.lines().last(), b.lines().last(), "rooms differ");
}

/// `--view-down`/`--view-up`/`--view-roll` widen the spread of `--views`: refused without
/// `--views` and out of range (naming the flags, nothing written); a wider spread gives other
/// poses than the default for the same seed.
#[test]
fn synth_view_spread_flags() {
    let tmp = tempfile::tempdir().expect("tmp");
    let run = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut args = vec![
            "synth", "--preset", "office0", "--width", "32", "--height", "24", "--out",
        ];
        let path = out.to_str().expect("utf-8").to_owned();
        args.push(&path);
        args.extend_from_slice(extra);
        let (ok, _, err) = cnnslam(&args);
        (ok, err, out)
    };
    let (ok, err, out) = run("no-views", &["--view-roll", "30"]);
    assert!(!ok && err.contains("--views"), "{err}");
    assert!(!out.exists());
    let (ok, err, out) = run("steep", &["--views", "2", "--view-down", "90"]);
    assert!(
        !ok && err.contains("--view-down") && err.contains("85°"),
        "{err}"
    );
    assert!(!out.exists());
    let (ok, err, narrow) = run("narrow", &["--views", "4"]);
    assert!(ok, "{err}");
    let (ok, err, wide) = run(
        "wide",
        &["--views", "4", "--view-down", "75", "--view-roll", "45"],
    );
    assert!(ok, "{err}");
    let poses =
        |dir: &std::path::Path| fs::read_to_string(dir.join("groundtruth.txt")).expect("gt");
    assert_ne!(poses(&narrow), poses(&wide));
}
