//! The dataset parsers fed random bytes and mutations of real fixtures (issue 23): TUM
//! trajectories and file lists, a TUM RGB-D folder's index files, ICL-NUIM associations,
//! calibration YAML and TOML, PLY, colour, depth and label PNGs. Every input must give a value
//! or an error: no panic, no hang, no allocation over the cap (`cnnslam-fuzz`). The long run:
//! `CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p cnnslam-dataset --test fuzz -- --ignored`.

use std::path::{Path, PathBuf};

use cnnslam_dataset::{
    calibration_yaml, load_depth_raw, load_labels, load_rgb, open, parse_trajectory,
    read_calibration, read_list, read_ply, write_ply, Format, OpenOptions, PlyCloud, Sequence,
};
use cnnslam_fuzz::{check, file, manifest_dir, mutations};

const REAL: &str = "../../tests/data/real/rgbd_dataset_freiburg1_rpy_first16";

fn fixture(relative: &str) -> Vec<u8> {
    let path = Path::new(&manifest_dir()).join(relative);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn real(name: &str) -> Vec<u8> {
    fixture(&format!("{REAL}/{name}"))
}

/// The first file that `list` (an index of the real clip) names.
fn first_listed(list: &str) -> String {
    let text = String::from_utf8(real(list)).expect("utf-8");
    let line = text
        .lines()
        .find(|l| !l.starts_with('#'))
        .expect("an entry");
    line.split_whitespace().nth(1).expect("a file").to_owned()
}

/// Opens `root` and reads every frame (missing files are the frames' errors).
fn read_all(root: &Path, format: Format) {
    let options = OpenOptions {
        format: Some(format),
        allow_missing: true,
        ..OpenOptions::default()
    };
    if let Ok(mut s) = open(root, &options) {
        let _ = s.ground_truth();
        while let Some(frame) = s.next_frame() {
            let _ = frame;
        }
    }
}

fn trajectory(bytes: &[u8]) {
    let _ = parse_trajectory(
        &String::from_utf8_lossy(bytes),
        Path::new("groundtruth.txt"),
        &mut Vec::new(),
    );
}

fn list(bytes: &[u8]) {
    let dir = tempfile::tempdir().expect("tmp");
    let _ = read_list(&file(dir.path(), "rgb.txt", bytes));
}

fn calibration(bytes: &[u8], name: &str) {
    let dir = tempfile::tempdir().expect("tmp");
    let _ = read_calibration(&file(dir.path(), name, bytes));
}

/// The real clip's folder with one index file replaced by `bytes`.
fn tum_folder(bytes: &[u8], replaced: &str) {
    let dir = tempfile::tempdir().expect("tmp");
    let root = dir.path().join("rgbd_dataset_freiburg1_rpy");
    std::fs::create_dir(&root).expect("dir");
    for name in ["rgb.txt", "depth.txt", "groundtruth.txt"] {
        let content = if name == replaced {
            bytes.to_vec()
        } else {
            real(name)
        };
        file(&root, name, &content);
    }
    // The images themselves, linked (the folder layout is what is fuzzed).
    let source = Path::new(&manifest_dir()).join(REAL);
    for sub in ["rgb", "depth"] {
        std::os::unix::fs::symlink(source.join(sub), root.join(sub)).expect("link");
    }
    read_all(&root, Format::Tum);
}

fn icl_associations() -> Vec<u8> {
    let mut text = String::new();
    for i in 0..6 {
        text.push_str(&format!("{i} depth/{i}.png {i} rgb/{i}.png\n"));
    }
    text.into_bytes()
}

fn icl_folder(bytes: &[u8]) {
    let dir = tempfile::tempdir().expect("tmp");
    let root = dir.path();
    file(root, "associations.txt", bytes);
    file(
        root,
        "traj0.gt.freiburg",
        b"0 0 0 0 0 0 0 1\n1 0.01 0 0 0 0 0 1\n2 0.02 0 0 0 0 0 1\n",
    );
    read_all(root, Format::Icl);
}

fn ply_fixture() -> Vec<u8> {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("map.ply");
    let cloud = PlyCloud {
        positions: vec![[0.0, 1.0, 2.0], [-1.0, 0.5, 3.0], [2.0, 2.0, 2.0]],
        colours: vec![[255, 0, 0], [0, 255, 0], [0, 0, 255]],
        labels: Some(vec![(0, 0.9), (1, 0.5), (3, 1.0)]),
    };
    write_ply(&path, &cloud, &["fuzz fixture".to_owned()]).expect("ply");
    std::fs::read(&path).expect("read")
}

fn ply(bytes: &[u8]) {
    let dir = tempfile::tempdir().expect("tmp");
    let _ = read_ply(&file(dir.path(), "map.ply", bytes));
}

fn images(bytes: &[u8]) {
    let dir = tempfile::tempdir().expect("tmp");
    let path: PathBuf = file(dir.path(), "image.png", bytes);
    let _ = load_rgb(&path);
    let _ = load_depth_raw(&path);
    let _ = load_labels(&path);
}

fn calibration_toml() -> Vec<u8> {
    b"fx = 517.3\nfy = 516.5\ncx = 318.6\ncy = 255.3\nwidth = 640\nheight = 480\nk1 = 0.2624\nk2 = -0.9531\np1 = -0.0054\np2 = 0.0026\nk3 = 1.1633\ndepth_scale = 5000\n".to_vec()
}

fn all() {
    let calib = calibration_yaml(&cnnslam_dataset::TUM_FR1, "fuzz fixture").into_bytes();
    check("TUM trajectory", mutations(real("groundtruth.txt")), |b| {
        trajectory(b)
    });
    check("TUM file list", mutations(real("rgb.txt")), |b| list(b));
    check("calibration YAML", mutations(calib), |b| {
        calibration(b, "camera.yaml")
    });
    check("calibration TOML", mutations(calibration_toml()), |b| {
        calibration(b, "camera.toml");
    });
    check("TUM folder: rgb.txt", mutations(real("rgb.txt")), |b| {
        tum_folder(b, "rgb.txt");
    });
    check("TUM folder: depth.txt", mutations(real("depth.txt")), |b| {
        tum_folder(b, "depth.txt");
    });
    check("ICL associations", mutations(icl_associations()), |b| {
        icl_folder(b)
    });
    check("PLY", mutations(ply_fixture()), |b| ply(b));
    check(
        "colour PNG",
        mutations(real(&first_listed("rgb.txt"))),
        |b| images(b),
    );
    check(
        "depth PNG",
        mutations(real(&first_listed("depth.txt"))),
        |b| images(b),
    );
}

#[test]
fn parsers_survive_random_and_mutated_input() {
    all();
}

/// `CNNSLAM_FUZZ_SECONDS` per parser.
#[test]
#[ignore = "long: CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p cnnslam-dataset --test fuzz -- --ignored"]
fn parsers_survive_a_long_run() {
    cnnslam_fuzz::require_long_run();
    all();
}
