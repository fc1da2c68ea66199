#!/usr/bin/env python3
"""OpenCV's resize of an image, as raw BGR bytes: the independent reference for trajx-detect's
pre-processing (`tests/opencv_resize.rs`).

Usage: resize_reference.py IN.png OUT.bin WIDTH HEIGHT {area,linear}
Reads IN.png with cv2.imread (BGR), cv2.resize to WIDTH x HEIGHT with INTER_AREA or INTER_LINEAR
on one thread, writes the HxWx3 uint8 result to OUT.bin.
"""

import sys

import cv2


def main():
    src, dst, w, h, mode = sys.argv[1:6]
    cv2.setNumThreads(1)
    img = cv2.imread(src, cv2.IMREAD_COLOR)
    if img is None:
        sys.exit(f"cannot read {src}")
    interp = {"area": cv2.INTER_AREA, "linear": cv2.INTER_LINEAR}[mode]
    out = cv2.resize(img, (int(w), int(h)), interpolation=interp)
    out.tofile(dst)
    print(f"{cv2.__version__} {img.shape[1]}x{img.shape[0]} -> {out.shape[1]}x{out.shape[0]} {mode}")


if __name__ == "__main__":
    main()
