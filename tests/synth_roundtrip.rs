//! End to end through the binary: `cnnslam synth` writes a sequence, the dataset reader reads it
//! back, and what comes back equals what was rendered (TUM and ICL-NUIM layouts).

use std::path::Path;
use std::process::Command;

use cnnslam_dataset::{open, Format, OpenOptions, Sequence};
use cnnslam_synth::{preset, Synthesizer};

fn cnnslam(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cnnslam"))
        .args(args)
        .output()
        .expect("runs cnnslam")
}

fn synth(out: &Path, extra: &[&str]) {
    let mut args = vec![
        "synth",
        "--preset",
        "office1",
        "--frames",
        "4",
        "--width",
        "160",
        "--height",
        "120",
        "--out",
        out.to_str().expect("utf-8"),
    ];
    args.extend_from_slice(extra);
    let o = cnnslam(&args);
    assert!(
        o.status.success(),
        "synth failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The same frames, rendered in-process.
fn expected() -> Synthesizer {
    let mut config = preset("office1").expect("preset");
    config.frames = 4;
    config.width = Some(160);
    config.height = Some(120);
    Synthesizer::new(config, None).expect("synth")
}

fn check_round_trip(dir: &Path, format: Format) {
    let seq = open(dir, &OpenOptions::default()).expect("reads back");
    assert_eq!(seq.info().format, format);
    let want = expected();
    assert_eq!(seq.info().calibration.intrinsics, want.intrinsics());
    assert_eq!(seq.len(), 4);
    for i in 0..4 {
        let frame = seq.frame(i).expect("frame");
        let rendered = want.render_frame(i);
        assert_eq!(frame.rgb, rendered.rgb, "frame {i}: PNG colour is lossless");
        assert_eq!(
            frame.labels.as_ref().expect("labels"),
            &rendered.labels,
            "frame {i}"
        );
        let depth = frame.depth.expect("depth");
        for (got, exact) in depth.pixels().zip(rendered.depth.pixels()) {
            // 16-bit depth at 5000 per metre: within half a unit.
            assert!(
                (got.0[0] - exact.0[0]).abs() <= 0.5 / 5000.0 + 1e-6,
                "frame {i}: {} vs {}",
                got.0[0],
                exact.0[0]
            );
        }
        let (got, exact) = (frame.world_from_camera.expect("pose"), want.poses()[i]);
        assert!(
            (got.translation.vector - exact.translation.vector).norm() < 1e-8,
            "frame {i}"
        );
        assert!(got.rotation.angle_to(&exact.rotation) < 1e-8, "frame {i}");
    }
}

#[test]
fn tum_layout_round_trip() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("seq");
    synth(&out, &[]);
    check_round_trip(&out, Format::Tum);
}

#[test]
fn icl_layout_round_trip() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("seq");
    synth(&out, &["--layout", "icl"]);
    assert!(out.join("associations.txt").is_file() && out.join("office1.gt.freiburg").is_file());
    let calib = std::fs::read_to_string(out.join("calibration.yaml")).expect("calibration");
    assert!(
        calib.contains("fy: -"),
        "ICL layout keeps ICL's negative fy:\n{calib}"
    );
    check_round_trip(&out, Format::Icl);
}

#[test]
fn synth_is_deterministic_and_never_overwrites() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    synth(&a, &[]);
    synth(&b, &[]);
    for entry in walk(&a) {
        let rel = entry.strip_prefix(&a).expect("prefix");
        assert_eq!(
            std::fs::read(&entry).expect("a"),
            std::fs::read(b.join(rel)).expect("b"),
            "{} differs",
            rel.display()
        );
    }
    let before = std::fs::read(a.join("rgb.txt")).expect("rgb.txt");
    let o = cnnslam(&[
        "synth",
        "--preset",
        "office1",
        "--frames",
        "1",
        "--out",
        a.to_str().expect("utf-8"),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not empty"));
    assert_eq!(std::fs::read(a.join("rgb.txt")).expect("rgb.txt"), before);
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).expect("dir") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// `--realistic` renders what a real camera gives: the same room and path with blur, JPEG and
/// auto exposure (other colours), and depth with holes at depth edges and quantised steps
/// where the exact render has none.
#[test]
fn realistic_renders_have_a_real_cameras_faults() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (plain, real) = (tmp.path().join("plain"), tmp.path().join("real"));
    synth(&plain, &[]);
    synth(&real, &["--realistic"]);
    let (a, b) = (
        open(&plain, &OpenOptions::default()).expect("plain"),
        open(&real, &OpenOptions::default()).expect("realistic"),
    );
    assert_eq!(a.info().frame_count, b.info().frame_count);
    for i in 0..4 {
        let (fa, fb) = (a.frame(i).expect("frame"), b.frame(i).expect("frame"));
        assert_ne!(fa.rgb, fb.rgb, "frame {i}");
        let (da, db) = (fa.depth.expect("depth"), fb.depth.expect("depth"));
        let holes = |d: &cnnslam_core::DepthImage| d.pixels().filter(|p| p.0[0] == 0.0).count();
        assert!(
            holes(&db) > holes(&da) + 50,
            "frame {i}: the sensor misses edges"
        );
        assert_eq!(fa.world_from_camera, fb.world_from_camera, "the same path");
    }
}
