//! Python virtualenvs that the end-to-end tests share: made once, safely, however many test
//! threads and test binaries ask for the same one at the same time.
//!
//! One creator at a time: a lock file beside the venv (`NAME.lock`, `File::lock`, released by
//! the OS when its holder exits or is killed) serialises threads and processes alike. A venv
//! counts as made only when its stamp (`NAME/.cnnslam-ready`, written last, by rename) names
//! the same requirements and the check still imports; anything else under the name (a run
//! killed half-way through pip, other requirements) is removed and built again.

use std::fs::{self, File, OpenOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The stamp file that marks a venv as complete.
const STAMP: &str = ".cnnslam-ready";

/// A Python interpreter in the virtualenv `dir/name` that can `import check`, made with
/// `requirements` from PyPI if it is absent, half-made or made for other requirements.
/// Blocks while another thread or process is making it.
pub fn shared_venv(
    dir: &Path,
    name: &str,
    requirements: &[&str],
    check: &str,
) -> Result<PathBuf, String> {
    fs::create_dir_all(dir).map_err(|e| format!("cannot make {}: {e}", dir.display()))?;
    let lock_path = dir.join(format!("{name}.lock"));
    let lock = OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .map_err(|e| format!("cannot open {}: {e}", lock_path.display()))?;
    lock.lock()
        .map_err(|e| format!("cannot lock {}: {e}", lock_path.display()))?;
    let venv = dir.join(name);
    let python = venv.join("bin/python");
    let stamp = stamp_text(requirements, check);
    if fs::read_to_string(venv.join(STAMP)).is_ok_and(|s| s == stamp) && can_import(&python, check)
    {
        return Ok(python);
    }
    build(&venv, requirements, check)?;
    write_stamp(&venv, &stamp)?;
    Ok(python)
}

/// Whether `python` runs and can `import check`.
pub fn can_import(python: &Path, check: &str) -> bool {
    Command::new(python)
        .args(["-c", &format!("import {check}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// What the stamp of a complete venv says: the requirements it was made with and its check.
fn stamp_text(requirements: &[&str], check: &str) -> String {
    format!(
        "requirements: {}\nimport: {check}\n",
        requirements.join(" ")
    )
}

/// Makes the venv from nothing (removing whatever is under its name first) and installs
/// `requirements`; the caller holds the lock.
fn build(venv: &Path, requirements: &[&str], check: &str) -> Result<(), String> {
    if fs::symlink_metadata(venv).is_ok() {
        fs::remove_dir_all(venv).map_err(|e| {
            format!(
                "cannot remove the incomplete virtualenv {}: {e}",
                venv.display()
            )
        })?;
    }
    let made = Command::new("python3")
        .args(["-m", "venv"])
        .arg(venv)
        .output()
        .map_err(|e| format!("cannot run python3 -m venv: {e}"))?;
    if !made.status.success() {
        return Err(format!(
            "cannot make a virtualenv at {}: {}",
            venv.display(),
            String::from_utf8_lossy(&made.stderr)
        ));
    }
    let python = venv.join("bin/python");
    if !requirements.is_empty() {
        let pip = Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
            ])
            .args(requirements)
            .output()
            .map_err(|e| format!("cannot run pip in {}: {e}", venv.display()))?;
        if !pip.status.success() {
            return Err(format!(
                "pip install {requirements:?} failed (is PyPI reachable?):\n{}",
                String::from_utf8_lossy(&pip.stderr)
            ));
        }
    }
    if !can_import(&python, check) {
        return Err(format!(
            "{requirements:?} installed in {} but `import {check}` fails",
            venv.display()
        ));
    }
    Ok(())
}

/// Writes the stamp under a temporary name and renames it, so a half-written stamp never
/// passes for a complete one.
fn write_stamp(venv: &Path, stamp: &str) -> Result<(), String> {
    let partial = venv.join(format!("{STAMP}.partial"));
    let write = File::create(&partial)
        .and_then(|mut f| std::io::Write::write_all(&mut f, stamp.as_bytes()))
        .and_then(|()| fs::rename(&partial, venv.join(STAMP)));
    write.map_err(|e| format!("cannot write the stamp in {}: {e}", venv.display()))
}
