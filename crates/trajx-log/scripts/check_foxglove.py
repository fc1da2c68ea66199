#!/usr/bin/env python3
"""Checks that trajx-rs MCAP files open in Foxglove as they should, with the PyPI `mcap` reader.

For every file:

1. every message on every `foxglove.*` channel validates against the JSON Schema of that name
   that npm's `@foxglove/schemas` publishes (SCHEMA_DIR holds them as `<Name>.json`, written by
   `tools/foxglove-schemas/dump.js` after `npm ci`), not against the schema the file carries;
2. the file's time span (summary statistics: message start and end time) equals its data's
   span within 1 s: the data are the raw measurements (`/camera/detections`, `/radar/objects`:
   their `t`), the track steps (`/tracks`) and the trajectory samples (`/trajectories`);
3. `/tf` (foxglove.FrameTransforms) builds one tree with one root, written no later than the
   first message that names a frame, and every `frame_id` of every Foxglove message resolves
   through it (is the root or a descendant of it).

Prints one JSON object per run: per file the counts per topic, the spans, the frames, and the
errors; exit status 1 when any file has an error.

usage: check_foxglove.py SCHEMA_DIR FILE.mcap [FILE.mcap ...]
"""

import json
import os
import sys

import jsonschema
from mcap.reader import make_reader

SPAN_TOLERANCE_NS = 1_000_000_000
DATA_TOPICS = ("/camera/detections", "/radar/objects", "/tracks")


def load_schemas(schema_dir):
    schemas = {}
    for name in os.listdir(schema_dir):
        if name.endswith(".json"):
            with open(os.path.join(schema_dir, name)) as f:
                s = json.load(f)
            jsonschema.Draft202012Validator.check_schema(s)
            schemas["foxglove." + name[: -len(".json")]] = jsonschema.Draft202012Validator(s)
    if not schemas:
        raise SystemExit(f"no JSON Schemas in {schema_dir}: run `make setup` (npm ci)")
    return schemas


def frame_ids(value, out):
    """Every `frame_id` anywhere in a decoded message."""
    if isinstance(value, dict):
        for k, v in value.items():
            if k == "frame_id" and isinstance(v, str):
                out.add(v)
            else:
                frame_ids(v, out)
    elif isinstance(value, list):
        for v in value:
            frame_ids(v, out)


def check_file(path, schemas):
    errors = []
    counts = {}
    data_times = []
    parents = {}
    first_tf = None
    first_framed = None
    named = set()

    def err(text):
        if len(errors) < 50:
            errors.append(text)

    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            if channel.message_encoding != "json":
                err(f"{topic}: message encoding {channel.message_encoding}")
                continue
            decoded = json.loads(message.data)
            name = schema.name if schema is not None else ""
            if name.startswith("foxglove."):
                v = schemas.get(name)
                if v is None:
                    err(f"{topic}: {name} is not in @foxglove/schemas")
                    continue
                for e in v.iter_errors(decoded):
                    err(f"{topic} seq {message.sequence}: {e.message} at {list(e.absolute_path)}")
                    break
                if name == "foxglove.FrameTransforms":
                    if first_tf is None:
                        first_tf = message.log_time
                    for tr in decoded.get("transforms", []):
                        child, parent = tr["child_frame_id"], tr["parent_frame_id"]
                        if parents.get(child, parent) != parent:
                            err(f"/tf: {child} has two parents, {parents[child]} and {parent}")
                        parents[child] = parent
                else:
                    ids = set()
                    frame_ids(decoded, ids)
                    if ids and first_framed is None:
                        first_framed = (message.log_time, topic)
                    named |= ids
            if topic in DATA_TOPICS:
                data_times.append(decoded["t"])
            elif topic == "/trajectories":
                pts = decoded["trajectory"]["points"]
                data_times.extend([pts[0]["t"], pts[-1]["t"]])

    frames = set(parents) | set(parents.values())
    roots = sorted(p for p in set(parents.values()) if p not in parents)
    if named and len(roots) != 1:
        err(f"/tf has {len(roots)} roots {roots}, not one")
    for fid in sorted(named):
        seen, f = set(), fid
        while f in parents and f not in seen:
            seen.add(f)
            f = parents[f]
        if f not in roots:
            err(f"frame_id {fid!r} does not resolve through /tf (frames {sorted(frames)})")
    if first_framed is not None and (first_tf is None or first_tf > first_framed[0]):
        err(f"/tf first written at {first_tf}, after {first_framed[1]} at {first_framed[0]}")

    span = None
    if summary is None or summary.statistics is None:
        err("no summary statistics")
    else:
        span = [summary.statistics.message_start_time, summary.statistics.message_end_time]
    data_span = [min(data_times), max(data_times)] if data_times else None
    if data_span is None:
        err("no data messages")
    elif span is not None:
        for which, a, b in (("start", span[0], data_span[0]), ("end", span[1], data_span[1])):
            if abs(a - b) > SPAN_TOLERANCE_NS:
                err(f"file {which} {a} ns is {(a - b) / 1e9:.3f} s from the data's {b} ns")
    return {
        "path": path,
        "counts": counts,
        "span_ns": span,
        "data_span_ns": data_span,
        "frames": sorted(frames),
        "roots": roots,
        "frame_ids": sorted(named),
        "errors": errors,
    }


def main():
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    schemas = load_schemas(sys.argv[1])
    files = [check_file(p, schemas) for p in sys.argv[2:]]
    print(json.dumps({"files": files, "schemas": len(schemas)}))
    sys.exit(1 if any(f["errors"] for f in files) else 0)


if __name__ == "__main__":
    main()
