//! The settings file (`--config`, over `configs/slam.toml`) fed random bytes and mutations of
//! the shipped one (issue 23): settings or an error naming the key, never a panic, a hang or
//! an allocation over the cap (`cnnslam-fuzz`). The long run:
//! `CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p cnnslam-system --test fuzz -- --ignored`.

use cnnslam_fuzz::{check, mutations};
use cnnslam_system::{SlamConfig, DEFAULT_CONFIG};

fn all() {
    let defaults = SlamConfig::defaults().expect("the shipped settings");
    check(
        "settings TOML",
        mutations(DEFAULT_CONFIG.as_bytes().to_vec()),
        |b| {
            let _ = SlamConfig::from_toml(&String::from_utf8_lossy(b), "fuzz.toml", &defaults);
        },
    );
}

#[test]
fn settings_survive_random_and_mutated_input() {
    all();
}

/// `CNNSLAM_FUZZ_SECONDS` per parser.
#[test]
#[ignore = "long: CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p cnnslam-system --test fuzz -- --ignored"]
fn settings_survive_a_long_run() {
    cnnslam_fuzz::require_long_run();
    all();
}
