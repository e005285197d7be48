//! The shared test fixtures under parallel tests: several threads, and several processes,
//! asking for the same not-yet-made virtualenv at once all get a working one; a half-made
//! venv (a run killed during pip) or one made for other requirements is rebuilt, not trusted.
//! Each case starts cold in a fresh temporary folder and installs numpy from PyPI (one wheel); it fails, never skips, when PyPI cannot be reached.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Barrier;
use std::time::Duration;

use common::venv::{can_import, shared_venv};

/// Big enough (about 17 MB unpacked) that a second asker arrives while the first is installing.
const REQUIREMENT: &str = "numpy==2.2.6";
const CHECK: &str = "numpy";
const NAME: &str = "race-venv";
/// Set for the child processes of `processes_asking_at_once_share_one_venv`.
const CHILD_DIR: &str = "CNNSLAM_VENV_RACE_DIR";
/// How long a child waits before it asks, so that the arrivals spread over the making.
const CHILD_DELAY_MS: &str = "CNNSLAM_VENV_RACE_DELAY_MS";

fn make(dir: &Path) -> Result<PathBuf, String> {
    shared_venv(dir, NAME, &[REQUIREMENT], CHECK)
}

/// Twelve threads arriving over the first one's making of the venv all get one, and the venv a
/// thread is handed stays whole while the others are still asking (a second maker re-running
/// `venv` and pip over it would break it under the first one's feet).
#[test]
fn threads_asking_at_once_share_one_venv() {
    let tmp = tempfile::tempdir().expect("tmp");
    let askers = 12;
    let start = &Barrier::new(askers);
    let finished = &AtomicUsize::new(0);
    let dir = tmp.path();
    let results: Vec<Result<PathBuf, String>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..askers)
            .map(|i| {
                scope.spawn(move || {
                    start.wait();
                    std::thread::sleep(Duration::from_millis(450 * i as u64));
                    let made = make(dir);
                    finished.fetch_add(1, Ordering::SeqCst);
                    let python = made?;
                    while finished.load(Ordering::SeqCst) < askers {
                        if !can_import(&python, CHECK) {
                            return Err(format!("{} broke while others asked", python.display()));
                        }
                    }
                    Ok(python)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("thread"))
            .collect()
    });
    for r in &results {
        let python = r.as_ref().unwrap_or_else(|e| panic!("{e}"));
        assert!(can_import(python, CHECK), "{}", python.display());
    }
}

#[test]
fn processes_asking_at_once_share_one_venv() {
    let tmp = tempfile::tempdir().expect("tmp");
    let me = std::env::current_exe().expect("test binary");
    // Six processes, started together, ask 0.6 s apart: over the first one's making.
    let spawned: Vec<_> = (0..6)
        .map(|i| {
            Command::new(&me)
                .args(["--exact", "venv_child", "--ignored", "--nocapture"])
                .env(CHILD_DIR, tmp.path())
                .env(CHILD_DELAY_MS, (600 * i).to_string())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .expect("starts the test binary")
        })
        .collect();
    for child in spawned {
        let out = child.wait_with_output().expect("child");
        assert!(
            out.status.success(),
            "a child process failed:\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert!(can_import(&tmp.path().join(NAME).join("bin/python"), CHECK));
}

/// One of the racing processes (run by the test above, with `CHILD_DIR` set); run by hand it
/// makes a venv in a folder of its own.
#[test]
#[ignore = "a child process of processes_asking_at_once_share_one_venv"]
fn venv_child() {
    let own = tempfile::tempdir().expect("tmp");
    let dir = std::env::var_os(CHILD_DIR).map_or_else(|| own.path().to_owned(), PathBuf::from);
    let delay_ms = std::env::var(CHILD_DELAY_MS).map_or(0, |v| v.parse().expect("delay"));
    std::thread::sleep(Duration::from_millis(delay_ms));
    let python = make(&dir).unwrap_or_else(|e| panic!("{e}"));
    assert!(can_import(&python, CHECK));
}

#[test]
fn half_made_or_other_venvs_are_rebuilt() {
    let tmp = tempfile::tempdir().expect("tmp");
    let venv = tmp.path().join(NAME);
    // A run killed after `python -m venv`, before pip: a venv without numpy and without a stamp.
    let made = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .status()
        .expect("python3");
    assert!(made.success());
    let python = venv.join("bin/python");
    assert!(!can_import(&python, CHECK));
    assert!(can_import(&make(tmp.path()).expect("rebuilt"), CHECK));

    // A venv complete in every way but made for other requirements: rebuilt, so the leftover
    // file inside it goes.
    let other = shared_venv(tmp.path(), NAME, &[REQUIREMENT], "numpy, os").expect("other");
    std::fs::write(venv.join("leftover"), "x").expect("write");
    assert!(can_import(&other, "os"));
    make(tmp.path()).expect("rebuilt again");
    assert!(
        !venv.join("leftover").exists(),
        "the other venv was trusted"
    );

    // The same requirements again: kept as it is.
    std::fs::write(venv.join("leftover"), "x").expect("write");
    make(tmp.path()).expect("kept");
    assert!(
        venv.join("leftover").exists(),
        "a complete venv was rebuilt"
    );
}
