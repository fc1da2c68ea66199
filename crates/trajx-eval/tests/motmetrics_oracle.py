"""Independent oracle: py-motmetrics 1.4.0 on a MOTChallenge gt/test pair, metrics as JSON.

usage: motmetrics_oracle.py GT TEST [iou | euc THRESHOLD]
  iou: box IoU >= 0.5 (MOTChallenge);
  euc: Euclidean distance of the (shifted) top-left corners X, Y, pairs within THRESHOLD.
"""
import json
import sys

import numpy as np

# motmetrics 1.4.0 still calls np.asfarray, which NumPy 2 removed.
if not hasattr(np, "asfarray"):
    np.asfarray = lambda a, dtype=np.float64: np.asarray(a, dtype=dtype)

import motmetrics as mm  # noqa: E402

gt = mm.io.loadtxt(sys.argv[1], fmt="mot15-2D")
ts = mm.io.loadtxt(sys.argv[2], fmt="mot15-2D")
mode = sys.argv[3] if len(sys.argv) > 3 else "iou"
if mode == "iou":
    acc = mm.utils.compare_to_groundtruth(gt, ts, "iou", distth=0.5)
else:
    acc = mm.utils.compare_to_groundtruth(
        gt, ts, "euc", distfields=["X", "Y"], distth=float(sys.argv[4])
    )
names = mm.metrics.motchallenge_metrics + [
    "num_objects", "num_predictions", "idtp", "idfp", "idfn", "num_matches", "num_detections",
    "num_unique_objects",
]
s = mm.metrics.create().compute(acc, metrics=names, name="seq")
print(json.dumps({k: float(s[k].iloc[0]) for k in names}))
