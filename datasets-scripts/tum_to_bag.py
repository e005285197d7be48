#!/usr/bin/env python3
"""Converts a TUM RGB-D sequence folder (rgb.txt, depth.txt, groundtruth.txt and their images,
as `cnnslam synth` and the TUM benchmark write them) into a ROS 2 bag in MCAP, the way a
recording of a camera driver looks:

  /camera/color/image_raw    sensor_msgs/msg/Image (rgb8, bgr8 or mono8) or, with
                             --compressed jpeg|png, /camera/color/image_raw/compressed
                             sensor_msgs/msg/CompressedImage
  /camera/color/camera_info  sensor_msgs/msg/CameraInfo (plumb_bob), once per image
  /camera/depth/image_raw    sensor_msgs/msg/Image 16UC1 (mm) or 32FC1 (m), with --depth
  /ground_truth/pose         geometry_msgs/msg/PoseStamped (camera-to-world), with --poses

Needs `pip install mcap-ros2-support pillow numpy`. Usage:

  tum_to_bag.py SEQUENCE_DIR OUT.mcap --fx 525 --fy 525 --cx 319.5 --cy 239.5 \
      [--encoding rgb8|bgr8|mono8] [--compressed jpeg|png] [--depth 16UC1|32FC1] [--poses]
      [--depth-scale 5000] [--max-frames N]

The intrinsics are those of the sequence (`cnnslam info --dataset SEQUENCE_DIR` prints them).
"""

import argparse
import io
import os
import sys

import numpy as np
from mcap_ros2.writer import Writer
from PIL import Image

TIME = "int32 sec\nuint32 nanosec"
HEADER = "builtin_interfaces/Time stamp\nstring frame_id"
SEP = "=" * 80


def msgdef(body, *deps):
    parts = [body]
    for name, text in deps:
        parts += [SEP, f"MSG: {name}", text]
    return "\n".join(parts)


HEADER_DEPS = [("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME)]
IMAGE = msgdef("std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
               "uint8 is_bigendian\nuint32 step\nuint8[] data", *HEADER_DEPS)
COMPRESSED = msgdef("std_msgs/Header header\nstring format\nuint8[] data", *HEADER_DEPS)
ROI = "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify"
CAMERA_INFO = msgdef(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
    "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
    "uint32 binning_y\nsensor_msgs/RegionOfInterest roi",
    *HEADER_DEPS, ("sensor_msgs/RegionOfInterest", ROI))
POSE = msgdef(
    "std_msgs/Header header\ngeometry_msgs/Pose pose", *HEADER_DEPS,
    ("geometry_msgs/Pose", "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation"),
    ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w"))


def read_list(path):
    """(timestamp, rest of the line) of a TUM list file, comments skipped."""
    out = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if line and not line.startswith("#"):
                stamp, *rest = line.split()
                out.append((float(stamp), rest))
    return out


def header(t, frame):
    sec = int(t)
    return {"stamp": {"sec": sec, "nanosec": int(round((t - sec) * 1e9)) % 1_000_000_000},
            "frame_id": frame}


def nearest(stamps, t, max_dt=0.02):
    if not stamps:
        return None
    i = int(np.argmin([abs(s - t) for s in stamps]))
    return i if abs(stamps[i] - t) < max_dt else None


def main():
    a = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    a.add_argument("sequence")
    a.add_argument("out")
    for k in ("fx", "fy", "cx", "cy"):
        a.add_argument(f"--{k}", type=float, required=True)
    a.add_argument("--encoding", default="rgb8", choices=["rgb8", "bgr8", "mono8"])
    a.add_argument("--compressed", choices=["jpeg", "png"])
    a.add_argument("--depth", choices=["16UC1", "32FC1"])
    a.add_argument("--depth-scale", type=float, default=5000.0, help="TUM PNG units per metre")
    a.add_argument("--poses", action="store_true")
    a.add_argument("--max-frames", type=int)
    args = a.parse_args()
    if os.path.exists(args.out):
        sys.exit(f"{args.out}: exists already (nothing was overwritten)")

    seq = args.sequence
    rgb = read_list(os.path.join(seq, "rgb.txt"))[: args.max_frames]
    depth = read_list(os.path.join(seq, "depth.txt")) if args.depth else []
    depth_stamps = [d[0] for d in depth]
    gt = read_list(os.path.join(seq, "groundtruth.txt")) if args.poses else []
    gt_stamps = [g[0] for g in gt]

    with open(args.out, "wb") as f:
        w = Writer(f)
        s_image = w.register_msgdef("sensor_msgs/msg/Image", IMAGE)
        s_compressed = w.register_msgdef("sensor_msgs/msg/CompressedImage", COMPRESSED)
        s_info = w.register_msgdef("sensor_msgs/msg/CameraInfo", CAMERA_INFO)
        s_pose = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE)
        for t, (name,) in rgb:
            ns = int(round(t * 1e9))
            img = Image.open(os.path.join(seq, name)).convert("RGB")
            width, height = img.size
            if args.compressed:
                buf = io.BytesIO()
                img.save(buf, format=args.compressed.upper())
                w.write_message("/camera/color/image_raw/compressed", s_compressed,
                                {"header": header(t, "camera"), "format": args.compressed,
                                 "data": buf.getvalue()}, log_time=ns)
            else:
                pixels = np.asarray(img)
                if args.encoding == "bgr8":
                    pixels = pixels[:, :, ::-1]
                elif args.encoding == "mono8":
                    pixels = np.asarray(img.convert("L"))
                channels = 1 if args.encoding == "mono8" else 3
                w.write_message("/camera/color/image_raw", s_image, {
                    "header": header(t, "camera"), "height": height, "width": width,
                    "encoding": args.encoding, "is_bigendian": 0, "step": width * channels,
                    "data": np.ascontiguousarray(pixels).tobytes()}, log_time=ns)
            k = [args.fx, 0.0, args.cx, 0.0, args.fy, args.cy, 0.0, 0.0, 1.0]
            w.write_message("/camera/color/camera_info", s_info, {
                "header": header(t, "camera"), "height": height, "width": width,
                "distortion_model": "plumb_bob", "d": [0.0] * 5, "k": k,
                "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                "p": [args.fx, 0.0, args.cx, 0.0, 0.0, args.fy, args.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
                "binning_x": 0, "binning_y": 0,
                "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0,
                        "do_rectify": False}}, log_time=ns)
            j = nearest(depth_stamps, t)
            if j is not None:
                dt, (dname,) = depth[j]
                raw = np.asarray(Image.open(os.path.join(seq, dname)), dtype=np.float64)
                metres = raw / args.depth_scale
                if args.depth == "16UC1":
                    data = np.round(metres * 1000.0).astype("<u2").tobytes()
                    step = width * 2
                else:
                    data = metres.astype("<f4").tobytes()
                    step = width * 4
                w.write_message("/camera/depth/image_raw", s_image, {
                    "header": header(dt, "camera"), "height": height, "width": width,
                    "encoding": args.depth, "is_bigendian": 0, "step": step, "data": data},
                    log_time=int(round(dt * 1e9)))
            j = nearest(gt_stamps, t)
            if j is not None:
                gt_t, v = gt[j]
                tx, ty, tz, qx, qy, qz, qw = map(float, v)
                w.write_message("/ground_truth/pose", s_pose, {
                    "header": header(gt_t, "world"),
                    "pose": {"position": {"x": tx, "y": ty, "z": tz},
                             "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}},
                    log_time=int(round(gt_t * 1e9)))
        w.finish()
    print(f"wrote {args.out}: {len(rgb)} images")


if __name__ == "__main__":
    main()
