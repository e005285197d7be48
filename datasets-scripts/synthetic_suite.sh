#!/usr/bin/env bash
# The synthetic suite of docs/mapping.md — every preset at 640×480, CNN-SLAM against FCRN
# (`--no-refine`) and LSD-BS (`--no-cnn`), the degraded ground truth (seeds 7-9) and the shipped
# network — is a `cnnslam bench` suite now (configs/bench/synthetic.toml, docs/bench.md). This
# script only calls it; rerunning it resumes, and OUT_DIR/report.md has the tables.
#
#   datasets-scripts/synthetic_suite.sh OUT_DIR          # JOBS=N for N cells at once (default 2)
set -euo pipefail

out=${1:?usage: synthetic_suite.sh OUT_DIR}
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="${CNNSLAM:-$root/target/release/cnnslam}"
[ -x "$bin" ] || { echo "no $bin: run cargo build --release first (or set CNNSLAM)" >&2; exit 1; }
exec "$bin" bench "$root/configs/bench/synthetic.toml" --out "$out" --jobs "${JOBS:-2}"
