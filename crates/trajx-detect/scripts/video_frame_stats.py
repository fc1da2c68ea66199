#!/usr/bin/env python3
"""Per-frame mean R, G, B of a video as decoded by OpenCV's FFmpeg backend (independent of
trajx-detect's MP4 + OpenH264 path), printed as JSON: [[r, g, b], ...] in display order.

Usage: video_frame_stats.py VIDEO
Needs: opencv-python-headless (see ../requirements.txt).
"""
import json
import sys

import cv2

cap = cv2.VideoCapture(sys.argv[1])
out = []
while True:
    ok, frame = cap.read()
    if not ok:
        break
    b, g, r = (float(frame[:, :, i].mean()) for i in range(3))
    out.append([r, g, b])
print(json.dumps(out))
