#!/usr/bin/env python3
"""Independent check of a trajx-rs highD-style export with pandas.

Loads DIR/<rec>_tracks.csv, _tracksMeta.csv, _recordingMeta.csv and the per-sample CSV, checks
highD's column names, the consistency of ids across the three files (every track id has one
meta row, frame counts and spans agree, neighbour ids refer to existing vehicles, recording
counts match the meta rows), and prints a JSON report. Exit status 1 on any failure.

usage: check_highd.py DIR RECORDING_ID SAMPLES_CSV
"""

import json
import sys

import pandas as pd

TRACKS = [
    "frame", "id", "x", "y", "width", "height", "xVelocity", "yVelocity", "xAcceleration",
    "yAcceleration", "frontSightDistance", "backSightDistance", "dhw", "thw", "ttc",
    "precedingXVelocity", "precedingId", "followingId", "leftPrecedingId", "leftAlongsideId",
    "leftFollowingId", "rightPrecedingId", "rightAlongsideId", "rightFollowingId", "laneId",
]
META = [
    "id", "width", "height", "initialFrame", "finalFrame", "numFrames", "class",
    "drivingDirection", "traveledDistance", "minXVelocity", "maxXVelocity", "meanXVelocity",
    "minDHW", "minTHW", "minTTC", "numLaneChanges",
]
RECORDING = [
    "id", "frameRate", "locationId", "speedLimit", "month", "weekDay", "startTime", "duration",
    "totalDrivenDistance", "totalDrivenTime", "numVehicles", "numCars", "numTrucks",
    "upperLaneMarkings", "lowerLaneMarkings",
]
NEIGHBOURS = [c for c in TRACKS if c.endswith("Id") and c != "laneId" and c != "id"]


def main():
    d, rec_id, samples_path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    p = f"{d}/{rec_id:02d}_"
    tracks = pd.read_csv(p + "tracks.csv")
    meta = pd.read_csv(p + "tracksMeta.csv")
    rec = pd.read_csv(p + "recordingMeta.csv")
    samples = pd.read_csv(samples_path)
    errors = []

    def check(cond, msg):
        if not cond:
            errors.append(msg)

    check(list(tracks.columns) == TRACKS, f"tracks columns {list(tracks.columns)}")
    check(list(meta.columns) == META, f"meta columns {list(meta.columns)}")
    check(list(rec.columns) == RECORDING, f"recording columns {list(rec.columns)}")
    check(len(rec) == 1 and int(rec["id"][0]) == rec_id, "recordingMeta id")
    ids = set(meta["id"])
    check(meta["id"].is_unique, "duplicate meta ids")
    check(set(tracks["id"]) == ids, "tracks ids != meta ids")
    check(0 not in ids, "id 0 is reserved for 'none'")
    g = tracks.groupby("id")["frame"]
    m = meta.set_index("id")
    check((g.count() == m["numFrames"]).all(), "numFrames")
    check((g.min() == m["initialFrame"]).all(), "initialFrame")
    check((g.max() == m["finalFrame"]).all(), "finalFrame")
    check(not tracks.duplicated(["id", "frame"]).any(), "duplicate (id, frame)")
    for c in NEIGHBOURS:
        bad = set(tracks[c]) - ids - {0}
        check(not bad, f"{c} refers to unknown ids {sorted(bad)[:5]}")
    # a neighbour is present in the same frame
    present = set(zip(tracks["frame"], tracks["id"]))
    for c in NEIGHBOURS:
        rows = tracks[tracks[c] != 0]
        missing = [(f, n) for f, n in zip(rows["frame"], rows[c]) if (f, n) not in present]
        check(not missing, f"{c} names vehicles absent from their frame: {missing[:3]}")
    check(((tracks["precedingId"] == 0) <= (tracks["dhw"] == 0)).all(), "dhw without preceding")
    check(int(rec["numVehicles"][0]) == len(meta), "numVehicles")
    check(int(rec["numCars"][0]) == int((meta["class"] == "Car").sum()), "numCars")
    check(
        int(rec["numTrucks"][0]) == int(meta["class"].isin(["Truck", "Bus"]).sum()), "numTrucks"
    )
    check(samples["track_id"].nunique() == len(meta), "samples track count")
    report = {
        "tracks_rows": len(tracks),
        "vehicles": len(meta),
        "with_preceding": int((tracks["precedingId"] != 0).sum()),
        "with_following": int((tracks["followingId"] != 0).sum()),
        "with_side_neighbour": int((tracks[NEIGHBOURS[2:]] != 0).any(axis=1).sum()),
        "min_dhw": float(tracks.loc[tracks["precedingId"] != 0, "dhw"].min())
        if (tracks["precedingId"] != 0).any()
        else None,
        "samples_rows": len(samples),
        "frame_rate": float(rec["frameRate"][0]),
        "errors": errors,
    }
    print(json.dumps(report))
    sys.exit(1 if errors else 0)


if __name__ == "__main__":
    main()
