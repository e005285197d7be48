#!/usr/bin/env bash
# Renders the synthetic suite at 640×480 and runs cnnslam on every preset with predicted depth
# (`--depth degraded-gt`, lock-step) in the three modes of docs/mapping.md — the method,
# `--no-refine` ("FCRN") and `--no-cnn` ("LSD-BS") — then scores each run with `cnnslam eval`
# and prints the table of docs/mapping.md. Nothing is downloaded.
#
#   datasets-scripts/synthetic_suite.sh OUT_DIR [PRESET ...]
#   DEPTH=cnn datasets-scripts/synthetic_suite.sh OUT_DIR [PRESET ...]   # the shipped network
#
# DEPTH (default degraded-gt) is passed to `--depth`: cnn, onnx:FILE, … (docs/model.md).
# OUT_DIR/seq/P holds the renders (kept between calls: a preset already rendered is reused),
# OUT_DIR/run/P-MODE the runs and their eval JSON. Needs the release binary (cargo build
# --release) and python3 for the table. About 35 s to render and 40 s to run a preset here.
set -euo pipefail

out=${1:?usage: synthetic_suite.sh OUT_DIR [PRESET ...]}
shift
presets=("$@")
if [ ${#presets[@]} -eq 0 ]; then
    presets=(office0 office1 office2 living0 living1 living2 tum-xyz tum-desk rotation loop)
fi
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="${CNNSLAM:-$root/target/release/cnnslam}"
[ -x "$bin" ] || { echo "no $bin: run cargo build --release first" >&2; exit 1; }
mkdir -p "$out/seq" "$out/run"

for p in "${presets[@]}"; do
    if [ ! -d "$out/seq/$p" ]; then
        "$bin" synth --preset "$p" --out "$out/seq/$p" > /dev/null
    fi
    for mode in full no-refine no-cnn; do
        run="$out/run/$p-$mode"
        if [ -e "$run" ]; then
            echo "$run exists; remove it to run again" >&2
            exit 1
        fi
        flags=()
        [ "$mode" != full ] && flags=("--$mode")
        "$bin" run --dataset "$out/seq/$p" --out "$run" --depth "${DEPTH:-degraded-gt}" --deterministic \
            --quiet "${flags[@]}" > "$run.log"
        "$bin" eval --dataset "$out/seq/$p" --run "$run" --json "$run.json" > /dev/null
    done
done

python3 - "$out" "${presets[@]}" <<'PY'
import json, sys
out, presets = sys.argv[1], sys.argv[2:]
print("| preset | CNN-SLAM ATE | FCRN ATE | LSD-BS ATE | raw predictions | CNN-SLAM depth | FCRN depth | LSD-BS depth |")
print("|---|---|---|---|---|---|---|---|")
for p in presets:
    r = {m: json.load(open(f"{out}/run/{p}-{m}.json")) for m in ("full", "no-refine", "no-cnn")}
    ate = {m: r[m]["ate"]["translation_error_m"]["rmse"] * 100 for m in r}
    acc = {m: r[m]["depth"]["accurate_percent"] for m in r}
    raw = r["full"]["prediction_depth"]["accurate_percent"]
    print(f"| `{p}` | {ate['full']:.1f} cm | {ate['no-refine']:.1f} cm | {ate['no-cnn']:.1f} cm "
          f"| {raw:.1f} % | {acc['full']:.1f} % | {acc['no-refine']:.1f} % | {acc['no-cnn']:.1f} % |")
PY
