#!/usr/bin/env python3
"""Cuts the first N colour frames of a TUM RGB-D folder into a new folder: those frames, the
depth frames of their span, the ground truth from 0.1 s before to 0.1 s after it, and the index
files cut to match (comments kept). PNGs are re-encoded losslessly at the highest compression
(same pixels, checked), so that a few real frames fit in the repository as a test fixture.

    python3 datasets-scripts/cut_tum_fixture.py SRC DEST N

Needs Pillow. Refuses to write into an existing DEST.
"""
import os
import sys

from PIL import Image


def entries(path):
    comments, rows = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("#"):
                comments.append(line)
            elif line.strip():
                rows.append((float(line.split()[0]), line))
    return comments, rows


def copy_png(src, dst):
    image = Image.open(src)
    image.load()
    image.save(dst, "PNG", optimize=True, compress_level=9)
    again = Image.open(dst)
    if again.mode != image.mode or again.tobytes() != image.tobytes():
        sys.exit(f"error: {dst} does not hold the pixels of {src}")


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    src, dest, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
    if os.path.exists(dest):
        sys.exit(f"error: {dest} exists; nothing was written")
    comments, rgb = entries(os.path.join(src, "rgb.txt"))
    rgb = rgb[:n]
    start, end = rgb[0][0], rgb[-1][0]
    os.makedirs(os.path.join(dest, "rgb"))
    os.makedirs(os.path.join(dest, "depth"))
    lists = {"rgb.txt": (comments, rgb)}
    depth_comments, depth = entries(os.path.join(src, "depth.txt"))
    lists["depth.txt"] = (depth_comments, [d for d in depth if start - 0.02 < d[0] < end + 0.02])
    gt_comments, gt = entries(os.path.join(src, "groundtruth.txt"))
    lists["groundtruth.txt"] = (gt_comments, [g for g in gt if start - 0.1 < g[0] < end + 0.1])
    for name, (head, rows) in lists.items():
        with open(os.path.join(dest, name), "w") as f:
            f.writelines(head)
            f.writelines(line for _, line in rows)
        if name != "groundtruth.txt":
            for _, line in rows:
                image = line.split()[1]
                copy_png(os.path.join(src, image), os.path.join(dest, image))
    print(f"wrote {dest}: {len(rgb)} colour, {len(lists['depth.txt'][1])} depth frames, "
          f"{len(lists['groundtruth.txt'][1])} poses")


if __name__ == "__main__":
    main()
