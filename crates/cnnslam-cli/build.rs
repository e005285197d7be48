//! Records the git revision the binary is built from (`CNNSLAM_GIT_REVISION`, for the
//! provenance of `cnnslam bench` cells); nothing when git or the repository is absent.

fn main() {
    println!("cargo:rerun-if-changed=../../.git/HEAD");
    println!("cargo:rerun-if-changed=../../.git/refs/heads");
    let revision = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_owned())
        .filter(|s| !s.is_empty());
    if let Some(r) = revision {
        println!("cargo:rustc-env=CNNSLAM_GIT_REVISION={r}");
    }
}
