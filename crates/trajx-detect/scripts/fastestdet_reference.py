#!/usr/bin/env python3
"""FastestDet reference boxes from the upstream Python post-processing, under PyPI onnxruntime.

Re-implements the steps of FastestDet's upstream ONNX demo (dog-qiuqiu/FastestDet, BSD-3-Clause)
independently of trajx-detect: OpenCV BGR image, cv2.resize INTER_AREA to 352x352, /255, one
onnxruntime session, per-cell score obj^0.6 * cls^0.4 > threshold, tanh/sigmoid box decoding,
int() truncation to original pixels, class-agnostic NMS at 0.45 with the upstream "+1" pixel areas.
It also keeps the boxes before the int() truncation, for a sub-pixel comparison.

Usage: fastestdet_reference.py MODEL IMAGE NAMES OUT_JSON [--threshold 0.65]
Needs: onnxruntime, opencv-python-headless, numpy (see ../requirements.txt).
"""

import argparse
import json

import cv2
import numpy as np
import onnxruntime


def sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def tanh(x):
    return 2.0 / (1.0 + np.exp(-2.0 * x)) - 1.0


def nms_upstream(dets, thresh):
    """Greedy NMS over all classes, pixel-inclusive areas, as upstream."""
    if len(dets) == 0:
        return []
    d = np.array([r[:5] for r in dets], dtype=np.float64)
    x1, y1, x2, y2, scores = d[:, 0], d[:, 1], d[:, 2], d[:, 3], d[:, 4]
    areas = (x2 - x1 + 1) * (y2 - y1 + 1)
    order = scores.argsort()[::-1]
    keep = []
    while order.size > 0:
        i = order[0]
        keep.append(i)
        xx1 = np.maximum(x1[i], x1[order[1:]])
        yy1 = np.maximum(y1[i], y1[order[1:]])
        xx2 = np.minimum(x2[i], x2[order[1:]])
        yy2 = np.minimum(y2[i], y2[order[1:]])
        w = np.maximum(0.0, xx2 - xx1 + 1)
        h = np.maximum(0.0, yy2 - yy1 + 1)
        inter = w * h
        ovr = inter / (areas[i] + areas[order[1:]] - inter)
        order = order[np.where(ovr <= thresh)[0] + 1]
    return [dets[i] for i in keep]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("image")
    ap.add_argument("names")
    ap.add_argument("out")
    ap.add_argument("--threshold", type=float, default=0.65)
    ap.add_argument("--nms", type=float, default=0.45)
    args = ap.parse_args()

    names = [l.strip() for l in open(args.names) if l.strip()]
    img = cv2.imread(args.image)
    H, W, _ = img.shape
    sess = onnxruntime.InferenceSession(args.model, providers=["CPUExecutionProvider"])
    inp = sess.get_inputs()[0]
    in_h, in_w = inp.shape[2], inp.shape[3]
    data = cv2.resize(img, (in_w, in_h), interpolation=cv2.INTER_AREA)
    data = (data.transpose(2, 0, 1).reshape(1, 3, in_h, in_w) / 255).astype("float32")
    out = sess.run(None, {inp.name: data})[0]
    fmap = out[0].transpose(1, 2, 0)
    gh, gw = fmap.shape[0], fmap.shape[1]
    pred = []
    for r in range(gh):
        for c in range(gw):
            v = fmap[r][c]
            obj, cls = float(v[0]), float(v[5:].max())
            score = (obj ** 0.6) * (cls ** 0.4)
            if score > args.threshold:
                k = int(np.argmax(v[5:]))
                cx = (c + tanh(float(v[1]))) / gw
                cy = (r + tanh(float(v[2]))) / gh
                bw, bh = sigmoid(float(v[3])), sigmoid(float(v[4]))
                f = [(cx - 0.5 * bw) * W, (cy - 0.5 * bh) * H, (cx + 0.5 * bw) * W, (cy + 0.5 * bh) * H]
                ints = [int(f[0]), int(f[1]), int(f[2]), int(f[3])]
                pred.append(ints + [score, k, f])
    kept = nms_upstream(pred, args.nms)
    boxes = [
        {
            "x1": b[0], "y1": b[1], "x2": b[2], "y2": b[3],
            "box_f": b[6],
            "score": b[4],
            "class_id": b[5],
            "class": names[b[5]],
        }
        for b in kept
    ]
    result = {
        "how": "crates/trajx-detect/scripts/fastestdet_reference.py (upstream FastestDet demo "
               "post-processing, PyPI onnxruntime %s, opencv %s)" % (onnxruntime.__version__, cv2.__version__),
        "image": args.image.split("/")[-1],
        "image_size": [W, H],
        "threshold": args.threshold,
        "nms": args.nms,
        "output_shape": list(out.shape),
        "max_score": float(max(((float(v[0]) ** 0.6) * (float(v[5:].max()) ** 0.4))
                                for row in fmap for v in row)),
        "boxes": boxes,
    }
    with open(args.out, "w") as fh:
        json.dump(result, fh, indent=1)
    for b in boxes:
        print(b["class"], round(b["score"], 4), b["x1"], b["y1"], b["x2"], b["y2"])


if __name__ == "__main__":
    main()
