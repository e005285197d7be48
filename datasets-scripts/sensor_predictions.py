#!/usr/bin/env python3
"""A TUM sequence's own depth sensor as a "network", for `cnnslam run --depth files:OUT`.

Writes one 16-bit PNG per colour image (its name, 5000 units per metre, as `--depth files:`
reads them) from the depth frame nearest in time, the sensor's holes filled from the nearest
valid pixel (a network gives depth everywhere). With `--contrast K` every map's log depth is
pulled towards its median by the factor K (K < 1: flatter, as a network that regresses to the
mean). An upper bound for the network's path through fusion and stereo, and a way to ask how
good a network must be (docs/real-data.md, session 28).

    python3 sensor_predictions.py SEQUENCE OUT [--contrast K]

Needs numpy, Pillow and scipy (a dataset script, not part of cnnslam).
"""
import argparse
import os
import sys

import numpy as np
from PIL import Image
from scipy import ndimage


def read_list(path):
    rows = []
    with open(path) as f:
        for number, line in enumerate(f, 1):
            if not line.strip() or line.startswith("#"):
                continue
            parts = line.split()
            if len(parts) < 2:
                sys.exit(f"{path}:{number}: expected 'timestamp file', got {line.strip()!r}")
            rows.append((float(parts[0]), parts[1]))
    if not rows:
        sys.exit(f"{path}: no entries")
    return rows


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sequence")
    p.add_argument("out")
    p.add_argument("--contrast", type=float, default=1.0)
    a = p.parse_args()
    if not a.contrast > 0:
        sys.exit(f"--contrast must be positive, got {a.contrast}")
    if os.path.exists(a.out) and os.listdir(a.out):
        sys.exit(f"{a.out} exists and is not empty (nothing was overwritten)")
    os.makedirs(a.out, exist_ok=True)
    depth = read_list(os.path.join(a.sequence, "depth.txt"))
    stamps = np.array([t for t, _ in depth])
    for t, rgb in read_list(os.path.join(a.sequence, "rgb.txt")):
        path = os.path.join(a.sequence, depth[int(np.argmin(abs(stamps - t)))][1])
        d = np.asarray(Image.open(path), dtype=np.float64) / 5000.0
        valid = d > 0
        if not valid.any():
            sys.exit(f"{path}: no valid depth")
        nearest = ndimage.distance_transform_edt(~valid, return_distances=False, return_indices=True)
        log_d = np.log(d[nearest[0], nearest[1]])
        median = np.median(log_d[valid])
        log_d = median + a.contrast * (log_d - median)
        out = np.clip(np.exp(log_d) * 5000.0, 1, 65535).astype(np.uint16)
        Image.fromarray(out).save(os.path.join(a.out, os.path.basename(rgb)))


if __name__ == "__main__":
    main()
