//! `cnnslam eval` against evo itself, on real TUM trajectories: RMSE, mean, median, std, min
//! and max of the ATE must agree to 1e-6 m, under SE(3) and Sim(3), with 0.01 s and 0.02 s
//! association windows.
//!
//! Data: TUM RGB-D ground truth (`configs/trajectories/`) and the reference estimates in
//! `tests/data/trajectories/` (an RGB-D SLAM estimate of fr1/xyz, monocular ORB-SLAM keyframes
//! of fr1/xyz and fr2/desk, and a frame-by-frame ORB-SLAM estimate of fr2/desk), from the
//! project's shared data.
//!
//! evo is installed from PyPI into a virtualenv under Cargo's target directory (kept between
//! runs); `CNNSLAM_EVO_PYTHON` may name an interpreter that already has it. If neither works
//! the test fails with the reason — it is never skipped.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(&manifest_dir()).join("../..")
}

use common::evo_python;
use common::manifest_dir;

fn json_number(text: &str, key: &str) -> f64 {
    let v: serde_json::Value = serde_json::from_str(text).expect("json");
    v.pointer(key)
        .and_then(serde_json::Value::as_f64)
        .unwrap_or_else(|| panic!("no {key} in {text}"))
}

#[test]
fn ate_agrees_with_evo() {
    let python = evo_python();
    let root = repo();
    let gt_xyz = root.join("configs/trajectories/freiburg1_xyz-groundtruth.txt");
    let gt_desk = root.join("configs/trajectories/fr2_desk_groundtruth.txt");
    let data = root.join("tests/data/trajectories");
    let cases = [
        (&gt_xyz, data.join("freiburg1_xyz-rgbdslam.txt"), "se3"),
        (&gt_xyz, data.join("freiburg1_xyz-rgbdslam.txt"), "sim3"),
        (&gt_xyz, data.join("freiburg1_xyz-ORB_kf_mono.txt"), "sim3"),
        (&gt_desk, data.join("fr2_desk_ORB_kf_mono.txt"), "sim3"),
        (&gt_desk, data.join("fr2_desk_ORB.txt"), "se3"),
        (&gt_desk, data.join("fr2_desk_ORB.txt"), "sim3"),
    ];
    let tmp = tempfile::tempdir().expect("tmp");
    let mut compared = 0;
    let mut tum_differs = Vec::new();
    for (gt, est, mode) in &cases {
        for max_dt in ["0.01", "0.02"] {
            let script = root.join("tests/evo_reference.py");
            let evo = common::run_python(
                &python,
                &[
                    common::s(&script),
                    common::s(gt),
                    common::s(est),
                    mode,
                    max_dt,
                ],
            );
            let case = format!(
                "{} {mode} {max_dt}",
                est.file_name()
                    .map(|n| n.to_string_lossy())
                    .unwrap_or_default()
            );
            // evo's own pairing must reproduce evo exactly; the TUM rule gives the same figures
            // wherever it finds the same pairs (it is one-to-one, evo is not).
            for association in ["evo", "tum"] {
                let json = tmp.path().join(format!("{compared}-{association}.json"));
                let ours = Command::new(env!("CARGO_BIN_EXE_cnnslam"))
                    .args(["eval", "trajectory", "--gt"])
                    .arg(gt)
                    .arg("--est")
                    .arg(est)
                    .args([
                        "--align",
                        mode,
                        "--max-dt",
                        max_dt,
                        "--association",
                        association,
                        "--json",
                    ])
                    .arg(&json)
                    .output()
                    .expect("runs cnnslam");
                assert!(
                    ours.status.success(),
                    "cnnslam eval failed: {}",
                    String::from_utf8_lossy(&ours.stderr)
                );
                let ours = std::fs::read_to_string(&json).expect("json report");
                let same_pairs =
                    json_number(&ours, "/ate/pairs") as i64 == json_number(&evo, "/pairs") as i64;
                if association == "tum" && !same_pairs {
                    tum_differs.push(case.clone());
                    continue;
                }
                assert!(same_pairs, "{case}: matched pairs {ours} vs {evo}");
                for stat in ["rmse", "mean", "median", "std", "min", "max"] {
                    let (a, b) = (
                        json_number(&ours, &format!("/ate/translation_error_m/{stat}")),
                        json_number(&evo, &format!("/{stat}")),
                    );
                    assert!(
                        (a - b).abs() < 1e-6,
                        "{case} ({association} pairing): {stat} {a} (cnnslam) vs {b} (evo)"
                    );
                }
                let (a, b) = (
                    json_number(&ours, "/ate/scale"),
                    json_number(&evo, "/scale"),
                );
                assert!((a - b).abs() < 1e-6, "{case}: scale {a} vs {b}");
            }
            compared += 1;
        }
    }
    assert_eq!(compared, 12);
    // Known: fr2/desk's frame-by-frame estimate crosses gaps in the motion capture where evo
    // lets two estimates share a ground-truth pose. Everywhere else the rules agree.
    assert!(
        tum_differs
            .iter()
            .all(|c| c.starts_with("fr2_desk_ORB.txt")),
        "{tum_differs:?}"
    );
    eprintln!("TUM pairing differs from evo's (not one-to-one) in: {tum_differs:?}");
}
