//! Helpers shared by the end-to-end tests.

#![allow(dead_code)] // each test file uses a different subset

use std::path::{Path, PathBuf};
use std::process::Command;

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

/// Two run folders hold byte-identical trajectory, keyframe, tracking and run files.
pub fn assert_same_run_files(a: &Path, b: &Path) {
    for file in [
        "trajectory.txt",
        "keyframes.txt",
        "tracking.txt",
        "run.json",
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
        .filter(|p| p.to_string_lossy().ends_with(suffix))
        .collect();
    v.sort();
    v
}

/// A Python interpreter that can `import check`: `$override_var` if set (it must), otherwise a
/// virtualenv `name` under Cargo's target directory (kept between runs), made and filled with
/// `requirements` from PyPI on first use. Fails loudly, never skips.
pub fn python_with(name: &str, requirements: &[&str], check: &str, override_var: &str) -> PathBuf {
    let can_import = |python: &Path| {
        Command::new(python)
            .args(["-c", &format!("import {check}")])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if let Ok(p) = std::env::var(override_var) {
        let p = PathBuf::from(p);
        assert!(
            can_import(&p),
            "{override_var}={} cannot import {check}",
            p.display()
        );
        return p;
    }
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let python = venv.join("bin/python");
    if can_import(&python) {
        return python;
    }
    let made = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .output();
    assert!(
        made.as_ref().is_ok_and(|o| o.status.success()),
        "cannot make a virtualenv at {}: {made:?}",
        venv.display()
    );
    let pip = Command::new(&python)
        .args(["-m", "pip", "install", "--quiet"])
        .args(requirements)
        .output()
        .expect("runs pip");
    assert!(
        pip.status.success(),
        "pip install {requirements:?} failed (is PyPI reachable?):\n{}",
        String::from_utf8_lossy(&pip.stderr)
    );
    assert!(
        can_import(&python),
        "{requirements:?} installed but `import {check}` fails"
    );
    python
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
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests")
        .join(script);
    let out = run_python(python, &[s(&script), s(file)]);
    serde_json::from_str(&out).expect("summary json")
}
