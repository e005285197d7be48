"""Summarises a Rerun recording (.rrd) as JSON, read with the real client (rerun-sdk):
per entity path its rows, static rows, components ("Archetype:field"), timelines, and for
list-valued components the total number of elements (e.g. points)."""

import json
import sys
from collections import defaultdict

import pyarrow as pa
from rerun.experimental import RrdReader

entities = defaultdict(lambda: {"rows": 0, "static_rows": 0, "components": set(),
                                "timelines": set(), "elements": defaultdict(int)})
for chunk in RrdReader(sys.argv[1]).stream():
    e = entities[chunk.entity_path]
    e["rows"] += chunk.num_rows
    if chunk.is_static:
        e["static_rows"] += chunk.num_rows
    e["timelines"].update(chunk.timeline_names)
    batch = chunk.to_record_batch()
    for field, column in zip(batch.schema, batch.columns):
        if ":" not in field.name:
            continue
        e["components"].add(field.name)
        # Each row is a list of instances; count the instances (of the innermost list for
        # lists of lists such as point positions).
        if pa.types.is_list(column.type) or pa.types.is_large_list(column.type):
            e["elements"][field.name] += sum(len(v) for v in column.to_pylist() if v is not None)

out = {
    path: {
        "rows": e["rows"],
        "static_rows": e["static_rows"],
        "components": sorted(e["components"]),
        "timelines": sorted(e["timelines"]),
        "elements": dict(e["elements"]),
    }
    for path, e in entities.items()
}
json.dump(out, sys.stdout, indent=1, sort_keys=True)
