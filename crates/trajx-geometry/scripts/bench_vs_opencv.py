"""Side-by-side timing of trajx-geometry's criterion benches against OpenCV on the same inputs.

First run the Rust benches, then this script with the same target directory:

    CARGO_TARGET_DIR=target-geometry cargo bench -p trajx-geometry --bench geometry
    .venv/bin/python crates/trajx-geometry/scripts/bench_vs_opencv.py target-geometry

It rebuilds the inputs of `benches/geometry.rs` (keep the two in step), times OpenCV's
equivalent with `time.perf_counter` (median of repeated runs, after a warm-up), reads criterion's
mean estimate for each Rust bench from `<target>/criterion/<group>/<name>/new/estimates.json`,
and prints `opencv / rust` ratios (> 1 means trajx-geometry is faster). Two clocks:
wall time (criterion group `geometry`, Python `perf_counter`) and the CPU time of the working
thread (group `geometry_cpu`, Python `thread_time`), which stays meaningful when other jobs share
the machine. OpenCV is timed single-threaded (`cv2.setNumThreads(1)`, like the Rust code), and
also with its default pool (wall time only: its CPU time is spread over threads).
Installs opencv-python-headless from PyPI into the running Python if it is missing.
"""

import importlib
import json
import math
import os
import statistics
import subprocess
import sys
import time


def need(module, package):
    try:
        return importlib.import_module(module)
    except ImportError:
        subprocess.check_call([sys.executable, "-m", "pip", "install", package])
        return importlib.import_module(module)


cv2 = need("cv2", "opencv-python-headless")
np = need("numpy", "numpy")

W, H = 1920, 1080
HOM = np.array([[0.0123, -0.0021, 3.1], [0.0004, -0.0951, 101.0], [0.00002, -0.0021, 1.0]])
K = np.array([[1400.0, 0.0, 965.0], [0.0, 1395.0, 538.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.32, 0.12, 0.0009, -0.0006, -0.02])
ITER_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 20, 1e-9)


def grid_1m():
    i = np.arange(1_000_000)
    return np.stack([(i % 1000) * 1.92, (i // 1000) * 1.08], axis=1).astype(np.float64)


def image_rgb():
    y, x = np.mgrid[0:H, 0:W]
    img = np.empty((H, W, 3), np.uint8)
    img[..., 0] = (x * 7 + y * 3) % 256
    img[..., 1] = (x ^ y) % 256
    img[..., 2] = (x * y) % 256
    return img


def ransac_pairs():
    src, dst = [], []
    for i in range(100):
        p = np.array([float((i * 7919) % 1920), 600.0 + float((i * 104729) % 480)])
        q = HOM @ np.array([p[0], p[1], 1.0])
        q = q[:2] / q[2]
        if i % 10 < 3:
            d = [q[0] + 5.0 + (i % 7), q[1] - 4.0 - (i % 5)]
        else:
            d = [q[0] + 0.005 * math.sin(i), q[1] + 0.005 * math.cos(1.3 * i)]
        src.append(p)
        dst.append(d)
    return np.array(src), np.array(dst)


def timeit(fn, clock, min_runs=10, min_secs=1.0):
    fn()
    times = []
    start = time.perf_counter()
    while len(times) < min_runs or time.perf_counter() - start < min_secs:
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return statistics.median(times)


def rust_mean_secs(target, group, name):
    path = os.path.join(target, "criterion", group, name, "new", "estimates.json")
    with open(path) as f:
        return json.load(f)["mean"]["point_estimate"] * 1e-9


def distort_px(und):
    """Recorded pixels of undistorted pixels (the model of trajx-geometry and OpenCV)."""
    x = (und[:, 0] - K[0, 2]) / K[0, 0]
    y = (und[:, 1] - K[1, 2]) / K[1, 1]
    k1, k2, p1, p2, k3 = DIST
    r2 = x * x + y * y
    rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1)


def main(target):
    pts = grid_1m().reshape(-1, 1, 2)
    img = image_rgb()
    map1, map2 = cv2.initUndistortRectifyMap(K, DIST, None, K, (W, H), cv2.CV_16SC2)
    src, dst = ransac_pairs()

    cases = {
        "homography_apply_1m": ("cv2.perspectiveTransform (float64)", lambda: cv2.perspectiveTransform(pts, HOM)),
        "undistort_1m": ("cv2.undistortPoints (P=K, default 5 iterations)", lambda: cv2.undistortPoints(pts, K, DIST, P=K)),
        "undistort_1m ": ("cv2.undistortPoints (P=K, criteria 1e-9 or 20 iterations)", lambda: cv2.undistortPoints(pts, K, DIST, None, None, K, ITER_CRITERIA)),
        "remap_rgb_1920x1080": ("cv2.remap (CV_16SC2 maps, INTER_LINEAR)", lambda: cv2.remap(img, map1, map2, cv2.INTER_LINEAR)),
        "ransac_100_pairs_30pct": ("cv2.findHomography (RANSAC, 0.05, 2000, 0.995)", lambda: cv2.findHomography(src, dst, cv2.RANSAC, 0.05, maxIters=2000, confidence=0.995)),
    }
    flat = pts.reshape(-1, 2)
    for label, und in [
        ("undistortPoints", cv2.undistortPoints(pts, K, DIST, P=K)),
        ("undistortPoints, criteria 1e-9 or 20 its", cv2.undistortPoints(pts, K, DIST, None, None, K, ITER_CRITERIA)),
    ]:
        err = np.abs(distort_px(und.reshape(-1, 2)) - flat).max()
        print(f"OpenCV {label}: worst round-trip error {err:.3e} px on the 1 M grid")
    # Sanity: OpenCV's RANSAC finds the 70 inliers on these inputs too.
    _, mask = cv2.findHomography(src, dst, cv2.RANSAC, 0.05, maxIters=2000, confidence=0.995)
    print(f"OpenCV {cv2.__version__}, numpy {np.__version__}; OpenCV RANSAC inliers: {int(mask.sum())}/100")
    print(
        f"{'bench':24} | {'cpu: rust':>10} {'cv 1 thr':>10} {'ratio':>6} | {'wall: rust':>10} "
        f"{'cv 1 thr':>10} {'ratio':>6} {'cv pool':>10} {'ratio':>6} | opencv call"
    )
    default_threads = cv2.getNumThreads()
    for name, (label, fn) in cases.items():
        key = name.strip()
        rust_cpu = rust_mean_secs(target, "geometry_cpu", key)
        rust_wall = rust_mean_secs(target, "geometry", key)
        cv2.setNumThreads(1)
        one_cpu = timeit(fn, time.thread_time)
        one_wall = timeit(fn, time.perf_counter)
        cv2.setNumThreads(default_threads)
        pool_wall = timeit(fn, time.perf_counter)
        ms = lambda t: f"{t * 1e3:8.3f}ms"
        print(
            f"{name:24} | {ms(rust_cpu)} {ms(one_cpu)} {one_cpu / rust_cpu:6.2f} | {ms(rust_wall)} "
            f"{ms(one_wall)} {one_wall / rust_wall:6.2f} {ms(pool_wall)} {pool_wall / rust_wall:6.2f} | {label}"
        )
    # Both sides on two threads, wall time.
    rust2 = rust_mean_secs(target, "geometry", "remap_rgb_1920x1080_2threads")
    cv2.setNumThreads(2)
    cv2_two = timeit(cases["remap_rgb_1920x1080"][1], time.perf_counter)
    print(
        f"{'remap_rgb, 2 threads':24} | {'':>10} {'':>10} {'':>6} | {rust2 * 1e3:8.3f}ms "
        f"{'':>10} {'':>6} {cv2_two * 1e3:8.3f}ms {cv2_two / rust2:6.2f} | cv2.remap, cv2.setNumThreads(2) "
        "vs RemapTable::remap_parallel(.., 2)"
    )
    cv2.setNumThreads(default_threads)
    print(
        f"(OpenCV pool: {default_threads} threads; ratio = opencv / rust, > 1 means rust is faster; "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)"
    )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "target")
