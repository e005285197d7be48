#!/usr/bin/env python3
"""The metric scale and relief of each keyframe's depth in a `cnnslam run` folder against a
sequence's ground-truth depth (docs/real-data.md): per keyframe the median ratio of its final
depth (`keyframes/<t>_depth.png`) and of its raw prediction (`<t>_pred.png`) to the truth, and
the relief, the slope of log depth on log true depth between the nearest and the farthest
third of the true depths (1: right, below 1: flattened). `cnnslam eval` pools its depth
metrics over all keyframes; this shows how the scale moves from one to the next.

    python3 datasets-scripts/keyframe_scale.py RUN_DIR SEQUENCE_DIR

Depth PNGs in the TUM convention (5000 = 1 m), the truth found through the sequence's
depth.txt within 0.02 s of each keyframe. Needs numpy and Pillow. Prints one JSON object.
"""
import json
import os
import sys

import numpy as np
from PIL import Image

DEPTH_SCALE = 5000.0
WINDOW = 0.02


def depth(path):
    return np.asarray(Image.open(path), dtype=np.float64) / DEPTH_SCALE


def listing(sequence):
    path = os.path.join(sequence, "depth.txt")
    rows = []
    with open(path) as f:
        for number, line in enumerate(f, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.split()
            try:
                rows.append((float(parts[0]), parts[1]))
            except (ValueError, IndexError):
                sys.exit(f"{path}:{number}: expected 'timestamp filename', got {line!r}")
    if not rows:
        sys.exit(f"{path}: no depth frames listed")
    return rows


def relief(est, truth):
    lt, le = np.log(truth), np.log(est)
    near, far = np.quantile(lt, [1 / 3, 2 / 3])
    lo, hi = lt <= near, lt >= far
    span = np.median(lt[hi]) - np.median(lt[lo])
    return float((np.median(le[hi]) - np.median(le[lo])) / span) if span > 0 else float("nan")


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    run, sequence = sys.argv[1:]
    folder = os.path.join(run, "keyframes")
    if not os.path.isdir(folder):
        sys.exit(f"{folder}: not a run folder's keyframes (cnnslam run writes them)")
    truth_frames = listing(sequence)
    stamps = np.array([t for t, _ in truth_frames])
    names = [n for n in os.listdir(folder) if n.endswith("_depth.png")]
    keyframes = []
    for name in sorted(names, key=lambda n: float(n[: -len("_depth.png")])):
        stamp = name[: -len("_depth.png")]
        i = int(np.argmin(abs(stamps - float(stamp))))
        if abs(stamps[i] - float(stamp)) > WINDOW:
            continue
        truth = depth(os.path.join(sequence, truth_frames[i][1]))
        est = depth(os.path.join(folder, name))
        valid = (truth > 0) & (est > 0)
        if not valid.any():
            continue
        row = {
            "timestamp": float(stamp),
            "depth_scale": float(np.median(est[valid] / truth[valid])),
            "relief": relief(est[valid], truth[valid]),
        }
        pred_path = os.path.join(folder, stamp + "_pred.png")
        if os.path.exists(pred_path):
            pred = depth(pred_path)
            both = (truth > 0) & (pred > 0)
            if both.any():
                row["prediction_scale"] = float(np.median(pred[both] / truth[both]))
        keyframes.append(row)
    if not keyframes:
        sys.exit(f"{run}: no keyframe has ground-truth depth within {WINDOW} s in {sequence}")
    scales = [k["depth_scale"] for k in keyframes]
    reliefs = [k["relief"] for k in keyframes]
    print(json.dumps({
        "run": run,
        "sequence": sequence,
        "keyframes": keyframes,
        "depth_scale": {"mean": float(np.mean(scales)), "min": min(scales), "max": max(scales)},
        "relief_mean": float(np.nanmean(reliefs)),
    }, indent=1))


if __name__ == "__main__":
    main()
