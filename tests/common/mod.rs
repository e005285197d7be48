//! Helpers shared by the end-to-end tests.

#![allow(dead_code)] // each test file uses a different subset

pub mod venv;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, PoisonError};

/// The directory of the package whose tests are running, as `cargo test` sets it when it runs
/// them. Not `env!("CARGO_MANIFEST_DIR")`: a test binary that a shared target directory keeps
/// from a clone elsewhere (CI's, a fresh clone's) would read that clone's files.
pub fn manifest_dir() -> std::path::PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .expect("CARGO_MANIFEST_DIR: run the tests with cargo test")
        .into()
}

/// Runs the `cnnslam` binary: (success, stdout, stderr).
pub fn cnnslam(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_cnnslam"))
        .args(args)
        .output()
        .expect("runs cnnslam");
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Starts the `cnnslam` binary, its output piped.
pub fn spawn(args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_cnnslam"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("runs cnnslam")
}

/// Sends `child` a signal by name (`INT`, as Ctrl-C in a terminal does; `TERM`).
pub fn signal(child: &std::process::Child, name: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .expect("kill")
        .success();
    assert!(ok, "kill -{name} {}", child.id());
}

/// Waits until `ready()` (at most 120 s: the machine may be busy with other tests).
pub fn wait_until(what: &str, mut ready: impl FnMut() -> bool) {
    let start = std::time::Instant::now();
    while !ready() {
        assert!(
            start.elapsed() < std::time::Duration::from_secs(120),
            "waited for {what}"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// A path as a `&str` argument.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Renders `frames` frames of `preset` at 320×240 into `out` (TUM layout).
pub fn synth_small(preset: &str, frames: &str, out: &Path) {
    let (ok, _, err) = cnnslam(&[
        "synth",
        "--preset",
        preset,
        "--frames",
        frames,
        "--width",
        "320",
        "--height",
        "240",
        "--out",
        s(out),
    ]);
    assert!(ok, "{err}");
}

/// A JSON file (run.json, an eval report).
pub fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("json")
}

/// `cnnslam eval run --dataset DATA --run RUN --json RUN.eval.json`, read back.
pub fn eval_json(data: &Path, run: &Path) -> serde_json::Value {
    let report = run.with_extension("eval.json");
    let (ok, _, err) = cnnslam(&[
        "eval",
        "run",
        "--dataset",
        s(data),
        "--run",
        s(run),
        "--json",
        s(&report),
    ]);
    assert!(ok, "{err}");
    json(&report)
}

/// Two run folders hold byte-identical trajectory, keyframe, tracking, run and map files.
pub fn assert_same_run_files(a: &Path, b: &Path) {
    for file in [
        "trajectory.txt",
        "keyframes.txt",
        "tracking.txt",
        "run.json",
        "map.ply",
    ] {
        let read = |dir: &Path| {
            std::fs::read(dir.join(file)).unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        };
        assert!(read(a) == read(b), "{file} differs");
    }
}

/// The files of `dir` whose names end with `suffix`, sorted.
pub fn files(dir: &Path, suffix: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("entry").path())
        // `<t>_labels_pred.png` ends like `<t>_pred.png` but is another map: the part before
        // the suffix is a timestamp or a name, without an underscore.
        .filter(|p| {
            let name = p
                .file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned());
            name.strip_suffix(suffix)
                .is_some_and(|stem| suffix.starts_with('.') || !stem.contains('_'))
        })
        .collect();
    v.sort();
    v
}

/// A Python interpreter that can `import check`: `$override_var` if set (it must), otherwise a
/// virtualenv `name` under Cargo's target directory (kept between runs), made and filled with
/// `requirements` from PyPI on first use, once however many tests ask at the same time
/// (`venv::shared_venv`). Fails loudly, never skips.
pub fn python_with(name: &str, requirements: &[&str], check: &str, override_var: &str) -> PathBuf {
    if let Ok(p) = std::env::var(override_var) {
        let p = PathBuf::from(p);
        assert!(
            venv::can_import(&p, check),
            "{override_var}={} cannot import {check}",
            p.display()
        );
        return p;
    }
    // The tests of one binary ask one after another (the lock file would make them wait
    // anyway); the ones after the first skip the import check.
    static READY: Mutex<BTreeMap<String, PathBuf>> = Mutex::new(BTreeMap::new());
    let mut ready = READY.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(python) = ready.get(name) {
        return python.clone();
    }
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let python =
        venv::shared_venv(dir, name, requirements, check).unwrap_or_else(|e| panic!("{e}"));
    ready.insert(name.to_owned(), python.clone());
    python
}

/// The rerun-sdk release the `.rrd` checks read recordings with.
pub const RERUN_SDK: &str = "rerun-sdk==0.36.3";
/// The evo release the trajectory checks agree with.
pub const EVO_VERSION: &str = "1.38.1";

/// A Python with rerun-sdk (`CNNSLAM_RERUN_PYTHON` overrides).
pub fn rerun_python() -> PathBuf {
    python_with(
        "rerun-venv",
        &[RERUN_SDK],
        "rerun.experimental",
        "CNNSLAM_RERUN_PYTHON",
    )
}

/// A Python with the `mcap` reader and ROS 2 writer, Pillow and NumPy
/// (`CNNSLAM_MCAP_PYTHON` overrides).
pub fn mcap_python() -> PathBuf {
    python_with(
        "mcap-venv",
        &["mcap==1.6.0", "mcap-ros2-support==0.6.0", "pillow", "numpy"],
        "mcap_ros2.writer, PIL, numpy",
        "CNNSLAM_MCAP_PYTHON",
    )
}

/// A Python with evo (`CNNSLAM_EVO_PYTHON` overrides).
pub fn evo_python() -> PathBuf {
    python_with(
        "evo-venv",
        &[&format!("evo=={EVO_VERSION}")],
        "evo.core.metrics",
        "CNNSLAM_EVO_PYTHON",
    )
}

/// Runs `python ARGS…`, which must succeed; its stdout.
pub fn run_python(python: &Path, args: &[&str]) -> String {
    let o = Command::new(python)
        .args(args)
        .output()
        .expect("runs python");
    assert!(
        o.status.success(),
        "python {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A JSON summary a test script prints about `file` (`tests/SCRIPT`).
pub fn python_summary(python: &Path, script: &str, file: &Path) -> serde_json::Value {
    let script = Path::new(&manifest_dir()).join("../../tests").join(script);
    let out = run_python(python, &[s(&script), s(file)]);
    serde_json::from_str(&out).expect("summary json")
}

/// Two busy processes, one per core of the 2-core CI machine, until dropped.
pub struct Load(Vec<std::process::Child>);

impl Load {
    pub fn start() -> Self {
        Self(
            (0..2)
                .map(|_| {
                    std::process::Command::new("sh")
                        .args(["-c", "while :; do :; done"])
                        .spawn()
                        .expect("sh")
                })
                .collect(),
        )
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The trajectory's poses, without comments.
pub fn trajectory_poses(run: &Path) -> usize {
    std::fs::read_to_string(run.join("trajectory.txt"))
        .expect("trajectory")
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .count()
}
