#!/usr/bin/env python3
"""Per-frame colour thumbnails of a video as decoded by OpenCV's FFmpeg backend (independent of
trajx-detect's MP4 + OpenH264 path), printed as JSON in display order: for each frame, the mean
R, G, B of each BLOCK x BLOCK pixel block, row-major ([rows][cols][3]).

Usage: video_frame_stats.py VIDEO [BLOCK=20]
Needs: opencv-python-headless, numpy (see ../requirements.txt).
"""
import json
import sys

import cv2

block = int(sys.argv[2]) if len(sys.argv) > 2 else 20
cap = cv2.VideoCapture(sys.argv[1])
out = []
while True:
    ok, frame = cap.read()
    if not ok:
        break
    h, w, _ = frame.shape
    rows, cols = h // block, w // block
    rgb = frame[: rows * block, : cols * block, ::-1].astype("float64")
    thumb = rgb.reshape(rows, block, cols, block, 3).mean(axis=(1, 3))
    out.append(thumb.round(3).tolist())
print(json.dumps(out))
