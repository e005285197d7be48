//! Readers on small hand-made folders: association, calibration choice, undistortion, ICL's
//! negative fy, image folders, and every kind of bad input, each of which must name the file
//! (and line) at fault.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use std::fs;
use std::path::Path;

use cnnslam_core::Pose;
use cnnslam_dataset::{flip_y_convention, open, Format, OpenOptions, Sequence, TUM_FR1};
use image::{GrayImage, ImageBuffer, Luma, Rgb, RgbImage};
use nalgebra::{Translation3, UnitQuaternion, Vector3};

fn rgb(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        Rgb([(x * 7 % 256) as u8, (y * 5 % 256) as u8, 90])
    })
}

fn depth16(w: u32, h: u32, units: u16) -> ImageBuffer<Luma<u16>, Vec<u16>> {
    ImageBuffer::from_pixel(w, h, Luma([units]))
}

const SMALL_CALIB: &str = "fx: 40\nfy: 40\ncx: 15.5\ncy: 11.5\nwidth: 32\nheight: 24\n";

/// A TUM folder of `n` frames at 30 Hz, with depth stamped 5 ms later and ground truth at 100 Hz.
fn tum_folder(dir: &Path, n: usize) {
    fs::create_dir_all(dir.join("rgb")).expect("mkdir");
    fs::create_dir_all(dir.join("depth")).expect("mkdir");
    let (mut rgb_txt, mut depth_txt, mut gt) = (
        String::from("# rgb\n"),
        String::from("# depth\n"),
        String::from("# gt\n"),
    );
    for i in 0..n {
        let t = 100.0 + i as f64 / 30.0;
        rgb(32, 24)
            .save(dir.join(format!("rgb/{t:.6}.png")))
            .expect("png");
        depth16(32, 24, 5000 + i as u16)
            .save(dir.join(format!("depth/{:.6}.png", t + 0.005)))
            .expect("png");
        rgb_txt += &format!("{t:.6} rgb/{t:.6}.png\n");
        depth_txt += &format!("{:.6} depth/{:.6}.png\n", t + 0.005, t + 0.005);
    }
    for j in 0..(n * 4) {
        let t = 100.0 + j as f64 / 100.0;
        gt += &format!("{t:.4} {} 0 0 0 0 0 1\n", t - 100.0);
    }
    fs::write(dir.join("rgb.txt"), rgb_txt).expect("write");
    fs::write(dir.join("depth.txt"), depth_txt).expect("write");
    fs::write(dir.join("groundtruth.txt"), gt).expect("write");
    fs::write(dir.join("calibration.yaml"), SMALL_CALIB).expect("write");
}

fn err(dir: &Path) -> String {
    match open(dir, &OpenOptions::default()) {
        Ok(mut s) => match s.next_frame() {
            Some(Err(e)) => e.to_string(),
            _ => panic!("{} opened and read without error", dir.display()),
        },
        Err(e) => e.to_string(),
    }
}

#[test]
fn tum_association_and_streaming() {
    let tmp = tempfile::tempdir().expect("tmp");
    tum_folder(tmp.path(), 5);
    let mut seq = open(tmp.path(), &OpenOptions::default()).expect("opens");
    let info = seq.info().clone();
    assert_eq!(info.format, Format::Tum);
    assert_eq!(
        (info.frame_count, info.depth_frames, info.pose_frames),
        (5, 5, 5)
    );
    assert!((info.duration_secs - 4.0 / 30.0).abs() < 1e-6);
    let mut i = 0;
    while let Some(frame) = seq.next_frame() {
        let frame = frame.expect("frame");
        let t = 100.0 + i as f64 / 30.0;
        // Depth of frame i holds 5000 + i units = 1 + i/5000 m.
        let d = frame.depth.expect("depth").get_pixel(3, 3).0[0];
        assert!((f64::from(d) - (1.0 + i as f64 / 5000.0)).abs() < 1e-6);
        // The closest ground-truth stamp (100 Hz) lies within 5 ms, and gt x equals its stamp offset.
        let x = frame.world_from_camera.expect("pose").translation.x;
        assert!((x - (t - 100.0)).abs() <= 0.0051, "{x} vs {t}");
        i += 1;
    }
    assert_eq!(i, 5);
}

/// A colour frame whose depth went to its neighbour under the one-to-one rule takes the
/// nearest depth frame within the window instead (the same image twice); one with none within
/// the window (a dropped depth frame) has no depth.
#[test]
fn tum_frames_take_the_nearest_depth_when_theirs_is_taken() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path();
    tum_folder(d, 6);
    let t = |i: usize| 100.0 + i as f64 / 30.0;
    // An extra colour frame 12 ms after frame 2: its nearest depth (frame 2's, 7 ms away) goes
    // to frame 2 (5 ms); the next is 26 ms away.
    let mut rgb_txt = String::new();
    for i in 0..6 {
        rgb_txt += &format!("{:.6} rgb/{:.6}.png\n", t(i), t(i));
        if i == 2 {
            rgb_txt += &format!("{:.6} rgb/{:.6}.png\n", t(i) + 0.012, t(i));
        }
    }
    fs::write(d.join("rgb.txt"), rgb_txt).expect("w");
    // Frame 5's depth frame is dropped: frame 4's is 28 ms away.
    let depth_txt: String = (0..5)
        .map(|i| format!("{:.6} depth/{:.6}.png\n", t(i) + 0.005, t(i) + 0.005))
        .collect();
    fs::write(d.join("depth.txt"), depth_txt).expect("w");
    let mut seq = open(d, &OpenOptions::default()).expect("opens");
    assert_eq!((seq.info().frame_count, seq.info().depth_frames), (7, 6));
    let mut depth_units = Vec::new();
    while let Some(frame) = seq.next_frame() {
        let frame = frame.expect("frame");
        depth_units.push(
            frame
                .depth
                .map(|d| (f64::from(d.get_pixel(3, 3).0[0]) - 1.0) * 5000.0),
        );
    }
    let units: Vec<Option<i64>> = depth_units
        .iter()
        .map(|d| d.map(|u| u.round() as i64))
        .collect();
    assert_eq!(
        units,
        vec![Some(0), Some(1), Some(2), Some(2), Some(3), Some(4), None]
    );
}

#[test]
fn tum_bad_input_names_file_and_line() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path();

    // Malformed line.
    tum_folder(&d.join("a"), 3);
    fs::write(d.join("a/rgb.txt"), "# c\n100.0 rgb/x.png extra\n").expect("w");
    let e = err(&d.join("a"));
    assert!(
        e.ends_with("rgb.txt:2: expected `timestamp path`, found `100.0 rgb/x.png extra`"),
        "{e}"
    );

    // Missing image file.
    tum_folder(&d.join("b"), 3);
    fs::write(d.join("b/rgb.txt"), "100.0 rgb/missing.png\n").expect("w");
    let e = err(&d.join("b"));
    assert!(
        e.contains("rgb.txt:1:") && e.contains("missing.png does not exist"),
        "{e}"
    );

    // Timestamps out of order.
    tum_folder(&d.join("c"), 3);
    let text = fs::read_to_string(d.join("c/depth.txt")).expect("r");
    let mut lines: Vec<&str> = text.lines().collect();
    lines.swap(1, 2);
    fs::write(d.join("c/depth.txt"), lines.join("\n")).expect("w");
    let e = err(&d.join("c"));
    assert!(e.contains("depth.txt:3: timestamps out of order"), "{e}");

    // No RGB–depth match within 0.02 s.
    tum_folder(&d.join("e"), 3);
    let shifted: String = fs::read_to_string(d.join("e/depth.txt"))
        .expect("r")
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let (t, p) = l.split_once(' ').expect("pair");
            format!("{:.6} {p}\n", t.parse::<f64>().expect("t") + 5.0)
        })
        .collect();
    fs::write(d.join("e/depth.txt"), shifted).expect("w");
    let e = err(&d.join("e"));
    assert!(
        e.contains("depth.txt")
            && e.contains("no entry matches any frame of rgb.txt within 0.02 s"),
        "{e}"
    );

    // Wrong depth bit depth (8-bit).
    tum_folder(&d.join("f"), 2);
    let first_depth = fs::read_to_string(d.join("f/depth.txt"))
        .expect("r")
        .lines()
        .nth(1)
        .expect("line")
        .split(' ')
        .nth(1)
        .expect("p")
        .to_owned();
    GrayImage::new(32, 24)
        .save(d.join("f").join(&first_depth))
        .expect("png");
    let e = err(&d.join("f"));
    assert!(
        e.contains(&first_depth)
            && e.contains("expected a 16-bit single-channel depth PNG")
            && e.contains("L8"),
        "{e}"
    );

    // Unreadable PNG.
    tum_folder(&d.join("g"), 2);
    let first_rgb = fs::read_to_string(d.join("g/rgb.txt"))
        .expect("r")
        .lines()
        .nth(1)
        .expect("line")
        .split(' ')
        .nth(1)
        .expect("p")
        .to_owned();
    fs::write(d.join("g").join(&first_rgb), b"not a png").expect("w");
    let e = err(&d.join("g"));
    assert!(
        e.contains(&first_rgb) && e.contains("unreadable image"),
        "{e}"
    );

    // Image size disagrees with the calibration.
    tum_folder(&d.join("h"), 2);
    rgb(64, 48).save(d.join("h").join(&first_rgb)).expect("png");
    let e = err(&d.join("h"));
    assert!(
        e.contains("image is 64×48, but the calibration says 32×24"),
        "{e}"
    );

    // Bad ground truth line.
    tum_folder(&d.join("i"), 2);
    fs::write(d.join("i/groundtruth.txt"), "100.0 1 2 3\n").expect("w");
    let e = err(&d.join("i"));
    assert!(
        e.ends_with(
            "groundtruth.txt:1: expected 8 values `timestamp tx ty tz qx qy qz qw`, found 4"
        ),
        "{e}"
    );

    // Not a dataset at all.
    fs::create_dir_all(d.join("empty")).expect("mkdir");
    assert!(err(&d.join("empty")).contains("not a dataset"));
    assert!(err(&d.join("nonexistent")).contains("no such folder"));
}

#[test]
fn tum_intrinsics_from_the_folder_name_and_undistortion() {
    let tmp = tempfile::tempdir().expect("tmp");
    let root = tmp.path().join("rgbd_dataset_freiburg1_xyz");
    fs::create_dir_all(root.join("rgb")).expect("mkdir");
    // A raw fr1 image with one bright dot where the lens puts the ideal point (100, 80).
    let k = TUM_FR1.intrinsics;
    let (xd, yd) = TUM_FR1
        .distortion
        .distort((100.0 - k.cx) / k.fx, (80.0 - k.cy) / k.fy);
    let mut raw = RgbImage::new(640, 480);
    raw.put_pixel(
        (k.fx * xd + k.cx).round() as u32,
        (k.fy * yd + k.cy).round() as u32,
        Rgb([255, 255, 255]),
    );
    raw.save(root.join("rgb/1.0.png")).expect("png");
    fs::write(root.join("rgb.txt"), "1.0 rgb/1.0.png\n").expect("w");
    let seq = open(&root, &OpenOptions::default()).expect("opens");
    assert!(seq.info().calibration_source.contains("freiburg1"));
    assert!(seq.info().undistorting);
    assert!(
        seq.info().calibration.distortion.is_none(),
        "frames come out undistorted"
    );
    let frame = seq.frame(0).expect("frame");
    let (bx, by, _) = frame
        .rgb
        .enumerate_pixels()
        .max_by_key(|(_, _, p)| p.0[0])
        .expect("pixel");
    assert!(
        (i64::from(bx) - 100).abs() <= 1 && (i64::from(by) - 80).abs() <= 1,
        "dot at {bx},{by}"
    );
    // An explicit calibration overrides the folder name.
    let calib = tmp.path().join("c.yaml");
    fs::write(
        &calib,
        "fx: 500\nfy: 500\ncx: 319.5\ncy: 239.5\nwidth: 640\nheight: 480\n",
    )
    .expect("w");
    let seq = open(
        &root,
        &OpenOptions {
            calibration: Some(calib),
            ..OpenOptions::default()
        },
    )
    .expect("opens");
    assert!(!seq.info().undistorting);
    assert_eq!(seq.info().calibration.intrinsics.fx, 500.0);
}

#[test]
fn icl_negative_fy_gives_right_handed_poses() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path();
    fs::create_dir_all(d.join("rgb")).expect("mkdir");
    fs::create_dir_all(d.join("depth")).expect("mkdir");
    let mut assoc = String::new();
    let mut gt = String::new();
    // A camera moving along +y in ICL's (y-up) frame, rotated 30° about y.
    let raw_pose = |i: usize| {
        Pose::from_parts(
            Translation3::new(0.5, 0.1 * i as f64, 2.0),
            UnitQuaternion::from_euler_angles(0.0, 0.6, 0.0),
        )
    };
    for i in 0..3 {
        rgb(32, 24)
            .save(d.join(format!("rgb/{i}.png")))
            .expect("png");
        depth16(32, 24, 10000)
            .save(d.join(format!("depth/{i}.png")))
            .expect("png");
        assoc += &format!("{i} depth/{i}.png {i} rgb/{i}.png\n");
        gt += &format!(
            "{}\n",
            cnnslam_dataset::trajectory_line(i as f64, &raw_pose(i))
        );
    }
    fs::write(d.join("associations.txt"), assoc).expect("w");
    fs::write(d.join("traj0.gt.freiburg"), gt).expect("w");
    fs::write(
        d.join("calibration.yaml"),
        "fx: 40\nfy: -40\ncx: 15.5\ncy: 11.5\nwidth: 32\nheight: 24\n",
    )
    .expect("w");
    let seq = open(d, &OpenOptions::default()).expect("opens");
    assert_eq!(seq.info().format, Format::Icl);
    assert_eq!(
        seq.info().calibration.intrinsics.fy,
        40.0,
        "fy made positive"
    );
    assert!(seq.info().notes.iter().any(|n| n.contains("negative fy")));
    for i in 0..3 {
        let f = seq.frame(i).expect("frame");
        let p = f.world_from_camera.expect("pose");
        // The y coordinate of the camera centre flips sign (the InfiniTAM/ElasticFusion observation),
        // the rotation stays proper, and depth is unchanged.
        assert!(
            (p.translation.y + 0.1 * i as f64).abs() < 1e-9 && (p.translation.x - 0.5).abs() < 1e-9
        );
        assert!((p.rotation.to_rotation_matrix().matrix().determinant() - 1.0).abs() < 1e-9);
        assert!((f.depth.expect("depth").get_pixel(0, 0).0[0] - 2.0).abs() < 1e-6);
        // A point seen through the flipped camera maps consistently: F·(R p + t) = R'(F p) + t'.
        let point = Vector3::new(0.3, -0.2, 1.7);
        let f_diag = Vector3::new(1.0, -1.0, 1.0);
        let want = (raw_pose(i) * nalgebra::Point3::from(point))
            .coords
            .component_mul(&f_diag);
        let got = (p * nalgebra::Point3::from(point.component_mul(&f_diag))).coords;
        assert!((want - got).norm() < 1e-7, "{}", (want - got).norm());
    }
    let pose = raw_pose(2);
    let twice = flip_y_convention(&flip_y_convention(&pose));
    assert!(
        (twice.translation.vector - pose.translation.vector).norm() < 1e-12
            && twice.rotation.angle_to(&pose.rotation) < 1e-12
    );

    // A malformed associations line names its line.
    fs::write(d.join("associations.txt"), "0 depth/0.png 0\n").expect("w");
    let e = open(d, &OpenOptions::default())
        .err()
        .expect("error")
        .to_string();
    assert!(
        e.contains("associations.txt:1: expected `timestamp depth/N.png timestamp rgb/N.png`"),
        "{e}"
    );
}

#[test]
fn image_folder_needs_a_calibration() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path();
    for name in ["10.png", "2.png", "1.png"] {
        rgb(32, 24).save(d.join(name)).expect("png");
    }
    let e = open(d, &OpenOptions::default())
        .err()
        .expect("no calibration")
        .to_string();
    assert!(e.contains("no calibration") && e.contains("--calib"), "{e}");
    fs::write(d.join("calibration.yaml"), SMALL_CALIB).expect("w");
    let seq = open(d, &OpenOptions::default()).expect("opens");
    assert_eq!(seq.info().format, Format::Folder);
    assert_eq!(
        seq.timestamps(),
        vec![1.0, 2.0, 10.0],
        "numeric names sort numerically and are stamps"
    );
    assert!(!seq.info().has_depth && !seq.info().has_poses);
}
