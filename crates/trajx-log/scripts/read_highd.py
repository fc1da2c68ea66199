#!/usr/bin/env python3
"""Loads a trajx-rs highD export with highD's own reader and prints what it returned as JSON.

highD's `read_csv.py` (RobertKrajewski/highD-dataset, BSD-style licence beside it) is imported
from where it lies (READER_DIR, the shared test data), unchanged: `read_track_csv`,
`read_static_info` and `read_meta_info` get the three files of recording RECORDING_ID in DIR.
The per-sample CSV is read with pandas for its Map and WGS84 columns.

usage: read_highd.py READER_DIR DIR RECORDING_ID SAMPLES_CSV
"""

import json
import sys

import numpy as np
import pandas as pd


def plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, dict):
        return {str(k): plain(x) for k, x in v.items()}
    return v


def main():
    reader_dir, d, rec_id, samples = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    sys.path.insert(0, reader_dir)
    import read_csv  # highD's reader

    p = f"{d}/{rec_id:02d}_"
    args = {
        "input_path": p + "tracks.csv",
        "input_static_path": p + "tracksMeta.csv",
        "input_meta_path": p + "recordingMeta.csv",
    }
    tracks = read_csv.read_track_csv(args)
    static = read_csv.read_static_info(args)
    meta = read_csv.read_meta_info(args)
    s = pd.read_csv(samples)
    cols = ["track_id", "t_ns", "map_x_m", "map_y_m", "latitude_deg", "longitude_deg", "altitude_m"]
    print(
        json.dumps(
            {
                "tracks": [plain(t) for t in tracks],
                "static": plain(static),
                "meta": plain(meta),
                "samples": s[cols].astype(object).where(s[cols].notna(), None).values.tolist(),
            }
        )
    )


if __name__ == "__main__":
    main()
