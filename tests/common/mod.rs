//! Helpers shared by the end-to-end tests.

#![allow(dead_code)] // each test file uses a different subset

use std::path::Path;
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
