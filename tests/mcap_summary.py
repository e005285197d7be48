"""Summarises a Foxglove MCAP file written by `cnnslam run --mcap` as JSON, read with the
`mcap` package: its index (chunk indexes, statistics), schemas and channels, and per topic the
messages decoded (JSON) with what a Foxglove panel would read from them."""

import base64
import json
import sys
from collections import defaultdict

from mcap.reader import make_reader

with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    out = {
        "chunk_indexes": len(summary.chunk_indexes),
        "chunk_compression": sorted({c.compression for c in summary.chunk_indexes}),
        "statistics": {
            summary.channels[cid].topic: n
            for cid, n in summary.statistics.channel_message_counts.items()
        },
        "channels": {
            c.topic: {
                "schema": summary.schemas[c.schema_id].name,
                "schema_encoding": summary.schemas[c.schema_id].encoding,
                "message_encoding": c.message_encoding,
            }
            for c in summary.channels.values()
        },
        "metadata": [m.name for m in reader.iter_metadata()],
    }
    topics = defaultdict(lambda: {"count": 0})
    for schema, channel, message in reader.iter_messages():
        t = topics[channel.topic]
        t["count"] += 1
        msg = json.loads(message.data)
        stamp = msg["timestamp"]["sec"] + msg["timestamp"]["nsec"] * 1e-9
        assert abs(stamp * 1e9 - message.log_time) < 2, (stamp, message.log_time)
        if channel.topic == "/camera/pose":
            t.setdefault("positions", []).append(
                [msg["pose"]["position"][k] for k in "xyz"] + [stamp])
        elif channel.topic in ("/map", "/map/fused"):
            data = base64.b64decode(msg["data"])
            stride = msg["point_stride"]
            assert len(data) % stride == 0
            t.setdefault("points", []).append(len(data) // stride)
            t["fields"] = [(fl["name"], fl["offset"], fl["type"]) for fl in msg["fields"]]
            t.setdefault("frames", []).append(msg["frame_id"])
        elif channel.topic == "/keyframe/image":
            data = base64.b64decode(msg["data"])
            t["jpeg"] = data[:2] == b"\xff\xd8" and msg["format"] == "jpeg"
        elif channel.topic == "/camera/calibration":
            t["K"] = msg["K"]
            t["size"] = [msg["width"], msg["height"]]
        elif channel.topic == "/tf":
            t.setdefault("children", set()).add(msg["child_frame_id"])
    for t in topics.values():
        if "children" in t:
            t["children"] = sorted(t["children"])
    out["topics"] = topics
json.dump(out, sys.stdout, indent=1, sort_keys=True)
