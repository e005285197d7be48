"""Summarises a PLY file written by `cnnslam run` / `cnnslam map` as JSON, read with the
`plyfile` package (a standard reader): its format, the vertex properties with their types, the
vertex count and the points per label."""

import json
import sys
from collections import Counter

from plyfile import PlyData

ply = PlyData.read(sys.argv[1])
vertex = ply["vertex"]
names = [p.name for p in vertex.properties]
out = {
    "format": ply.header.splitlines()[1],
    "properties": [[p.name, str(p.val_dtype)] for p in vertex.properties],
    "vertices": vertex.count,
}
if "label" in names:
    out["labels"] = {str(k): v for k, v in sorted(Counter(int(x) for x in vertex["label"]).items())}
    out["confidence_range"] = [float(vertex["confidence"].min()), float(vertex["confidence"].max())]
json.dump(out, sys.stdout, indent=1, sort_keys=True)
