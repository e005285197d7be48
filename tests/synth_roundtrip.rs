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

/// `cnnslam synth` of one office1 frame into `out`, whatever comes of it.
fn one_frame(out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "synth",
        "--preset",
        "office1",
        "--frames",
        "1",
        "--out",
        out.to_str().expect("utf-8"),
    ];
    args.extend_from_slice(extra);
    cnnslam(&args)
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
    let o = one_frame(&a, &[]);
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

/// `--surface-detail` puts clutter on every surface: the same room, path, depth and labels,
/// with more image gradient (the mean horizontal difference of the grey image at least half
/// again the plain render's); a value outside 0–4 is refused with the flag's name.
#[test]
fn surface_detail_adds_gradients_and_nothing_else() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (plain, detailed) = (tmp.path().join("plain"), tmp.path().join("detail"));
    synth(&plain, &[]);
    synth(&detailed, &["--surface-detail", "1"]);
    let (a, b) = (
        open(&plain, &OpenOptions::default()).expect("plain"),
        open(&detailed, &OpenOptions::default()).expect("detailed"),
    );
    let gradient = |rgb: &image::RgbImage| {
        let grey = |x: u32, y: u32| {
            let p = rgb.get_pixel(x, y).0;
            f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])
        };
        let mut sum = 0.0;
        for y in 0..rgb.height() {
            for x in 1..rgb.width() {
                sum += (grey(x, y) - grey(x - 1, y)).abs() / 3.0;
            }
        }
        sum / f64::from((rgb.width() - 1) * rgb.height())
    };
    for i in 0..4 {
        let (fa, fb) = (a.frame(i).expect("frame"), b.frame(i).expect("frame"));
        let (ga, gb) = (gradient(&fa.rgb), gradient(&fb.rgb));
        assert!(gb > 1.5 * ga, "frame {i}: gradient {gb:.2} against {ga:.2}");
        assert_eq!(fa.depth, fb.depth, "frame {i}: the same geometry");
        assert_eq!(fa.labels, fb.labels, "frame {i}: the same classes");
    }
    for bad in ["-1", "5", "NaN"] {
        let o = one_frame(
            &tmp.path().join("bad"),
            &[&format!("--surface-detail={bad}")],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{bad} accepted");
        assert!(err.contains("--surface-detail"), "{bad}: {err}");
    }
}

/// `--daylight` lights the view out of the windows (office1 has one in view from frame 0):
/// the glass clips to white where the plain render has no clipped pixel, with the same depth
/// and labels; with `--realistic` the auto exposure meters the bright window and darkens the
/// rest of the frame (median grey at most 0.95 of the painted window's), and its Kinect-like
/// depth has a hole on the glass, which the painted window does not. Values outside 0–100
/// are refused with the flag's name.
#[test]
fn daylight_clips_the_windows_and_auto_exposure_follows() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = |name: &str| tmp.path().join(name);
    synth(&dir("plain"), &[]);
    synth(&dir("daylight"), &["--daylight", "4"]);
    synth(&dir("real-painted"), &["--realistic", "--daylight", "0"]);
    synth(&dir("real"), &["--realistic"]);
    let read = |name: &str| open(&dir(name), &OpenOptions::default()).expect(name);
    let (plain, lit) = (read("plain"), read("daylight"));
    let (painted, real) = (read("real-painted"), read("real"));
    let clipped = |rgb: &image::RgbImage| {
        let n = rgb
            .pixels()
            .filter(|p| p.0.iter().all(|&c| c == 255))
            .count();
        f64::from(u32::try_from(n).expect("fits")) / f64::from(rgb.width() * rgb.height())
    };
    let median_grey = |rgb: &image::RgbImage| {
        let mut grey: Vec<u32> = rgb
            .pixels()
            .map(|p| p.0.iter().map(|&c| u32::from(c)).sum())
            .collect();
        grey.sort_unstable();
        grey[grey.len() / 2]
    };
    for i in 0..4 {
        let (fp, fl) = (plain.frame(i).expect("frame"), lit.frame(i).expect("frame"));
        assert_eq!(clipped(&fp.rgb), 0.0, "frame {i}");
        assert!(clipped(&fl.rgb) > 0.01, "frame {i}: {}", clipped(&fl.rgb));
        assert_eq!(fp.depth, fl.depth, "frame {i}: the same geometry");
        assert_eq!(fp.labels, fl.labels, "frame {i}: the same classes");
        let (a, b) = (
            painted.frame(i).expect("frame"),
            real.frame(i).expect("frame"),
        );
        let (ma, mb) = (median_grey(&a.rgb), median_grey(&b.rgb));
        assert!(
            f64::from(mb) <= 0.95 * f64::from(ma),
            "frame {i}: median {mb} against {ma}"
        );
        // The glass (white in the daylit render, nowhere else): the Kinect-like depth of
        // `--realistic` measures nothing there, the painted window's is measured.
        let (a_depth, b_depth) = (a.depth.expect("depth"), b.depth.expect("depth"));
        let glass: Vec<(u32, u32)> = fl
            .rgb
            .enumerate_pixels()
            .filter(|(_, _, p)| p.0.iter().all(|&c| c == 255))
            .map(|(x, y, _)| (x, y))
            .collect();
        let unmeasured = |d: &cnnslam_core::DepthImage| {
            let n = glass
                .iter()
                .filter(|&&(x, y)| d.get_pixel(x, y).0[0] == 0.0)
                .count();
            let share = |k: usize| f64::from(u32::try_from(k).expect("fits"));
            share(n) / share(glass.len())
        };
        assert!(
            unmeasured(&b_depth) > 0.97,
            "frame {i}: {} of the glass measured",
            1.0 - unmeasured(&b_depth)
        );
        assert!(
            unmeasured(&a_depth) < 0.3,
            "frame {i}: {}",
            unmeasured(&a_depth)
        );
    }
    for bad in ["-1", "101", "inf"] {
        let o = one_frame(&dir("bad"), &[&format!("--daylight={bad}")]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{bad} accepted");
        assert!(err.contains("--daylight"), "{bad}: {err}");
    }
}
