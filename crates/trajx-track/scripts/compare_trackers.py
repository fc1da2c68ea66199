#!/usr/bin/env python3
"""Side-by-side timing: the same detections through Python trackers from PyPI, and filterpy's
RTS smoother over a 300-sample track, against trajx-track's criterion results.

Run the Rust benches first (they write criterion's estimates.json files):
    CARGO_TARGET_DIR=target-track cargo bench -p trajx-track --bench tracking
then
    .venv/bin/python crates/trajx-track/scripts/compare_trackers.py --criterion target-track/criterion

Inputs: OTVision's YOLOv5 detections of its 60-frame 20 fps test clip (GPL-3.0, read in place
from ../shared/data/mot/otvision-cars-cyclist/track/input.detections.json), the same file the
Rust `iou_otvision_60_frames` bench reads. Every tracker gets the detections scoring >= 0.27.
The Python trackers are not the same algorithm as ours (SORT / ByteTrack / motpy / norfair run a
Kalman filter per image box): the ratios compare the cost of tracking this sequence, not
equal work; the closest to equal work is `trajx-track fused, OTVision`: our fused tracker in
camera-only mode on the same detections with OTVision's own UTM positions
(`transform/utm-reference.csv`), a Kalman filter per track like SORT. The RTS comparison is
the same work: 300 steps of a 4-state CV model with the same time steps as the Rust bench
(25 Hz camera and 20 Hz radar interleaved).

Requires (PyPI): numpy, filterpy, motpy, ioutrack-rs (see ../requirements.txt); norfair is
optional (it pins numpy<2; install it with --no-deps).
"""
import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", ".."))


def shared_data(rel):
    base = os.environ.get("TRAJX_SHARED_DATA", os.path.join(ROOT, "..", "shared", "data"))
    path = os.path.join(base, rel)
    if not os.path.exists(path):
        sys.exit(f"missing shared data {path}")
    return path


def load_frames(sigma_l=0.27):
    doc = json.load(open(shared_data("mot/otvision-cars-cyclist/track/input.detections.json")))
    frames = []
    for k in sorted(doc["data"], key=int):
        boxes = []
        for d in doc["data"][k]["detections"]:
            if d["confidence"] >= sigma_l:
                x, y, w, h = d["x"], d["y"], d["w"], d["h"]
                boxes.append([x - w / 2, y - h / 2, x + w / 2, y + h / 2, d["confidence"]])
        frames.append(np.array(boxes, dtype=float).reshape(-1, 5))
    return frames


CLOCK = time.thread_time


def best_of(fn, repeats):
    """Median of `repeats` runs of fn(), seconds of this thread's CPU time (the machine may be
    shared; the Rust side uses its thread-CPU-time bench groups to match)."""
    times = []
    for _ in range(repeats):
        t0 = CLOCK()
        fn()
        times.append(CLOCK() - t0)
    return statistics.median(times)


def run_motpy(frames):
    from motpy import Detection, MultiObjectTracker

    tr = MultiObjectTracker(dt=0.05)
    for f in frames:
        tr.step(detections=[Detection(box=b[:4], score=b[4]) for b in f])
        tr.active_tracks()


def run_norfair(frames):
    from norfair import Detection, Tracker

    tr = Tracker(distance_function="iou", distance_threshold=0.62)
    for f in frames:
        dets = [
            Detection(points=np.array([[b[0], b[1]], [b[2], b[3]]]), scores=np.array([b[4], b[4]]))
            for b in f
        ]
        tr.update(detections=dets)


def run_ioutrack_sort(frames):
    import ioutrack

    tr = ioutrack.Sort(max_age=51, min_hits=1, iou_threshold=0.38, init_tracker_min_score=0.27)
    for f in frames:
        tr.update(f, return_all=True)


def run_ioutrack_bytetrack(frames):
    import ioutrack

    tr = ioutrack.ByteTrack(max_age=51, min_hits=1, iou_threshold=0.38, init_tracker_min_score=0.27)
    for f in frames:
        tr.update(f, return_all=True)


def rts_inputs():
    """Filtered states of a 300-step CV track with the Rust bench's time steps."""
    from filterpy.kalman import KalmanFilter

    events = sorted([(k * 40_000_000, True) for k in range(200)]
                    + [(k * 50_000_000 + 7_000_000, False) for k in range(160)])[:300]
    q = 2.0
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.x = np.array([30.0, -2.0, 0.0, 0.0])
    kf.P = np.diag([0.5, 0.05, 400.0, 400.0])
    kf.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    kf.R = np.array([[0.5, 0.05], [0.05, 0.05]])
    xs, ps, fs, qs = [], [], [], []
    last = events[0][0]
    for ns, _ in events:
        dt = (ns - last) * 1e-9
        last = ns
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        qm = q * np.array([[dt**3 / 3, 0, dt**2 / 2, 0], [0, dt**3 / 3, 0, dt**2 / 2],
                           [dt**2 / 2, 0, dt, 0], [0, dt**2 / 2, 0, dt]])
        kf.F, kf.Q = f, qm
        kf.predict()
        t = ns * 1e-9
        kf.update(np.array([30.0 - 25.0 * t, -2.0]))
        xs.append(kf.x.copy())
        ps.append(kf.P.copy())
        fs.append(f)
        qs.append(qm)
    return kf, np.array(xs), np.array(ps), np.array(fs), np.array(qs)


def criterion_ns(cdir, name):
    path = os.path.join(cdir, name, "new", "estimates.json")
    if not os.path.exists(path):
        return None
    return json.load(open(path))["median"]["point_estimate"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--criterion", default=os.path.join(ROOT, "target-track", "criterion"))
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--wall", action="store_true",
                    help="compare wall time (Rust groups without _cpu) instead of CPU time")
    args = ap.parse_args()
    global CLOCK
    suffix = "_cpu"
    if args.wall:
        CLOCK = time.perf_counter
        suffix = ""
    print(f"clock: {'wall' if args.wall else 'thread CPU time'}")

    frames = load_frames()
    n_frames = len(frames)
    n_dets = sum(len(f) for f in frames)
    print(f"OTVision sequence: {n_frames} frames, {n_dets} detections >= 0.27")
    rust_iou = criterion_ns(args.criterion, "iou_otvision_60_frames" + suffix)
    rust_cam10 = criterion_ns(args.criterion, os.path.join("fusion_frame" + suffix, "camera", "10"))
    rust_rts = criterion_ns(args.criterion, "rts_smooth_300" + suffix)
    rust_fused = criterion_ns(args.criterion, "fused_otvision_60_frames_cpu") if not args.wall else None
    if rust_iou is None or rust_rts is None:
        sys.exit(f"criterion results missing under {args.criterion}: run the Rust benches first")
    rust_iou_us = rust_iou / 1e3 / n_frames
    print(f"{'tracker':28} {'us/frame':>10} {'vs trajx IoU':>13} {'vs trajx fused cam(10)':>23}")
    print(f"{'trajx-track IoU (Rust)':28} {rust_iou_us:10.2f} {1.0:13.1f}"
          + (f" {rust_iou_us / (rust_cam10 / 1e3):23.2f}" if rust_cam10 else ""))
    if rust_cam10:
        print(f"{'trajx-track fused, 10 veh':28} {rust_cam10 / 1e3:10.2f}"
              f" {rust_cam10 / 1e3 / rust_iou_us:13.1f} {1.0:23.1f}")
    if rust_fused:
        us = rust_fused / 1e3 / n_frames
        print(f"{'trajx-track fused, OTVision':28} {us:10.2f} {us / rust_iou_us:13.1f}"
              + (f" {us / (rust_cam10 / 1e3):23.2f}" if rust_cam10 else ""))
    for name, fn in [
        ("motpy 0.0.10", run_motpy),
        ("norfair (iou)", run_norfair),
        ("ioutrack-rs Sort", run_ioutrack_sort),
        ("ioutrack-rs ByteTrack", run_ioutrack_bytetrack),
    ]:
        try:
            secs = best_of(lambda: fn(frames), args.repeats)
        except Exception as e:  # report, keep going
            print(f"{name:28} failed: {e!r}")
            continue
        us = secs * 1e6 / n_frames
        line = f"{name:28} {us:10.2f} {us / rust_iou_us:13.1f}"
        if rust_cam10:
            line += f" {us / (rust_cam10 / 1e3):23.1f}"
        print(line)

    kf, xs, ps, fs, qs = rts_inputs()
    secs = best_of(lambda: kf.rts_smoother(xs, ps, fs, qs), args.repeats)
    print(f"\nRTS smoothing of a 300-sample track:")
    print(f"{'filterpy rts_smoother':28} {secs * 1e6:10.1f} us")
    print(f"{'trajx-track smooth (Rust)':28} {rust_rts / 1e3:10.1f} us")
    print(f"ratio filterpy / trajx-track: {secs * 1e9 / rust_rts:.1f}")


if __name__ == "__main__":
    main()
