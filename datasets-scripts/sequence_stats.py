#!/usr/bin/env python3
"""Image and tracking statistics of a sequence, to compare renders with a real recording
(docs/real-data.md): per frame the mean gradient magnitude of the grey image at half
resolution (the level the tracker works on), the share of its pixels with a gradient of at
least 5 (the tracker's minimum), a sharpness index (the mean squared gradient at full
resolution over that at half resolution in the same units: 2 for one-pixel steps, 1 for edges
blurred over several pixels), the share of saturated pixels (grey 254 or 255) and the
frame-to-frame change of mean brightness; and, given a run folder, the tracker's good ratio, inlier ratio and
correlation from its tracking.txt. Each as median, 10th and 90th percentile.

    python3 datasets-scripts/sequence_stats.py SEQUENCE_DIR [RUN_DIR] [--every N]

Needs numpy and Pillow. Prints one JSON object.
"""
import json
import os
import sys

import numpy as np
from PIL import Image


def grey(path):
    rgb = np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)
    return rgb @ np.array([0.299, 0.587, 0.114])


def gradient(img):
    gx = 0.5 * (img[1:-1, 2:] - img[1:-1, :-2])
    gy = 0.5 * (img[2:, 1:-1] - img[:-2, 1:-1])
    return np.hypot(gx, gy)


def half(img):
    h, w = img.shape[0] // 2 * 2, img.shape[1] // 2 * 2
    i = img[:h, :w]
    return 0.25 * (i[0::2, 0::2] + i[1::2, 0::2] + i[0::2, 1::2] + i[1::2, 1::2])


def colour_files(root):
    listing = os.path.join(root, "rgb.txt")
    if os.path.exists(listing):
        with open(listing) as f:
            return [line.split()[1] for line in f if line.strip() and not line.startswith("#")]
    with open(os.path.join(root, "associations.txt")) as f:
        return [line.split()[3] for line in f if line.strip() and not line.startswith("#")]


def summary(values):
    v = np.asarray(values)
    return {"median": round(float(np.median(v)), 4), "p10": round(float(np.percentile(v, 10)), 4),
            "p90": round(float(np.percentile(v, 90)), 4)}


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    every = int(sys.argv[sys.argv.index("--every") + 1]) if "--every" in sys.argv else 1
    if "--every" in sys.argv:
        args.remove(str(every))
    if not args:
        sys.exit(__doc__)
    root = args[0]
    stats = {"gradient": [], "textured": [], "sharpness": [], "saturated": [], "brightness_step": []}
    last_mean = None
    for name in colour_files(root)[::every]:
        img = grey(os.path.join(root, name))
        g_full, g_half = gradient(img), gradient(half(img))
        stats["gradient"].append(g_half.mean())
        stats["textured"].append((g_half >= 5).mean())
        stats["sharpness"].append((g_full ** 2).mean() / max((g_half ** 2).mean() / 4, 1e-9))
        # Clipped at the top code: 255 in the renders, 254 in the TUM Kinect's images.
        stats["saturated"].append((img >= 253.5).mean())
        mean = img.mean()
        if last_mean is not None:
            stats["brightness_step"].append(abs(mean - last_mean))
        last_mean = mean
    out = {"sequence": root, "frames": len(stats["gradient"])}
    out.update({k: summary(v) for k, v in stats.items() if v})
    if len(args) > 1:
        rows = np.loadtxt(os.path.join(args[1], "tracking.txt"), comments="#", ndmin=2)[1:]
        out["tracking"] = {"good_ratio": summary(rows[:, 4]), "inlier_ratio": summary(rows[:, 11]),
                           "correlation": summary(rows[:, 12]), "failed": int((rows[:, 3] == 0).sum())}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
