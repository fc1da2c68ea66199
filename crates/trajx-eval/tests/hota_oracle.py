"""Independent oracle: TrackEval's HOTA on a MOTChallenge gt/test pair (box IoU), as JSON.

usage: hota_oracle.py GT TEST [iou | euc THRESHOLD]
  iou: box IoU similarity; euc: similarity max(0, 1 - d / THRESHOLD) of the top-left corners
  (shifted by -1 like py-motmetrics' loader; the shift cancels in the distance).
"""
import json
import sys

import numpy as np
from trackeval.datasets._base_dataset import _BaseDataset
from trackeval.metrics import HOTA


def load(path):
    rows = np.loadtxt(path, delimiter=",")
    return rows


gt, tr = load(sys.argv[1]), load(sys.argv[2])
frames = sorted(set(gt[:, 0].astype(int)) | set(tr[:, 0].astype(int)))
gt_ids = {v: i for i, v in enumerate(sorted(set(gt[:, 1].astype(int))))}
tr_ids = {v: i for i, v in enumerate(sorted(set(tr[:, 1].astype(int))))}
data = {"gt_ids": [], "tracker_ids": [], "similarity_scores": []}
for f in frames:
    g = gt[gt[:, 0].astype(int) == f]
    t = tr[tr[:, 0].astype(int) == f]
    data["gt_ids"].append(np.array([gt_ids[int(i)] for i in g[:, 1]], dtype=int))
    data["tracker_ids"].append(np.array([tr_ids[int(i)] for i in t[:, 1]], dtype=int))
    if len(sys.argv) > 3 and sys.argv[3] == "euc":
        th = float(sys.argv[4])
        d = np.sqrt(((g[:, None, 2:4] - t[None, :, 2:4]) ** 2).sum(-1))
        data["similarity_scores"].append(np.maximum(0.0, 1.0 - d / th))
    else:
        data["similarity_scores"].append(
            _BaseDataset._calculate_box_ious(g[:, 2:6], t[:, 2:6], box_format="xywh")
        )
data["num_gt_ids"] = len(gt_ids)
data["num_tracker_ids"] = len(tr_ids)
data["num_gt_dets"] = len(gt)
data["num_tracker_dets"] = len(tr)
res = HOTA().eval_sequence(data)
out = {k: np.asarray(res[k]).tolist() for k in
       ["HOTA", "DetA", "AssA", "DetRe", "DetPr", "AssRe", "AssPr", "LocA", "HOTA_TP", "HOTA_FN", "HOTA_FP"]}
print(json.dumps(out))
