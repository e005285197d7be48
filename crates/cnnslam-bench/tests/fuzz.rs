//! Benchmark suite files fed random bytes and mutations of the shipped suites (issue 23): a
//! suite and its cells or an error naming the file, never a panic, a hang or an allocation
//! over the cap (`cnnslam-fuzz`). The long run:
//! `CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p cnnslam-bench --test fuzz -- --ignored`.

use cnnslam_bench::Suite;
use cnnslam_fuzz::{check, manifest_dir, mutations};

fn suite(name: &str) -> Vec<u8> {
    let path = std::path::Path::new(&manifest_dir())
        .join("../../configs/bench")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn parse(bytes: &[u8]) {
    if let Ok(s) = Suite::from_toml(&String::from_utf8_lossy(bytes), "fuzz.toml") {
        let _ = s.cells();
    }
}

fn all() {
    check("bench suite (real)", mutations(suite("real.toml")), |b| {
        parse(b)
    });
    check(
        "bench suite (table51)",
        mutations(suite("table51.toml")),
        |b| {
            parse(b);
        },
    );
}

#[test]
fn suites_survive_random_and_mutated_input() {
    all();
}

/// `CNNSLAM_FUZZ_SECONDS` per parser.
#[test]
#[ignore = "long: CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p cnnslam-bench --test fuzz -- --ignored"]
fn suites_survive_a_long_run() {
    cnnslam_fuzz::require_long_run();
    all();
}
