"""`make bench-report`: trajx-rs against the peers a user would pick instead, side by side in
one run, on the same inputs, and benches/REPORT.md written from it.

Method (the same for every row): the whole run is pinned to one core (this process's CPU
affinity, inherited by the Rust timer it starts), thread pools are set to one thread
(OMP / OPENBLAS / MKL / OPENCV env vars before numpy and cv2 load, cv2.setNumThreads(1)),
both sides are timed in wall time, and each row runs in `--rounds` rounds, the order of the
sides swapped every round (rotated for three sides). The figure of a side is the median over
rounds; a ratio is computed per round and reported as its median with the 10-90 % spread.

The Rust side is `cargo bench -p trajx-benches --bench report` (benches/benches/report.rs),
built once in release and then called per round as a binary: each call builds its input
before its clock starts and prints its time as JSON. Inputs are the same on both sides: the
MCAP rows' camera frames come from the same generator formula (the first message's bytes are
compared), the tracker stream is written by the Rust generator (benches/src/report.rs,
`box_stream`) and read by Python before timing, the RTS measurements and geometry grids are
the same formulas.

    .venv/bin/python benches/report/run.py [--rounds 7] [--core 1] [--out benches/REPORT.md]
        [--only mcap,tracker,rts,geometry]

With `--only`, only those groups run, and only their rows of the existing report are replaced
(a line under "Partial runs" says when, with the load); a "## Limits" section of the existing
report (what limits each goal not met, measured) is kept in every run.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OPENCV_FOR_THREADS_NUM",
           "NUMEXPR_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import cv2  # noqa: E402

cv2.setNumThreads(1)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
M64 = (1 << 64) - 1


# ---------------------------------------------------------------- the Rust timer

def build_timer():
    """Builds the report bench in release and returns the path of its binary."""
    out = subprocess.run(
        ["cargo", "bench", "-p", "trajx-benches", "--bench", "report", "--locked", "--no-run",
         "--message-format", "json"],
        cwd=ROOT, check=True, capture_output=True, text=True).stdout
    exe = None
    for line in out.splitlines():
        try:
            msg = json.loads(line)
        except json.JSONDecodeError:
            continue
        if msg.get("reason") == "compiler-artifact" and msg.get("target", {}).get("name") == "report" \
                and msg.get("executable"):
            exe = msg["executable"]
    if exe is None:
        sys.exit("bench-report: cargo did not report the report bench's executable")
    return exe


def rust(exe, *args):
    """One call of the Rust timer: (secs, value) of its last line."""
    out = subprocess.run([exe, *map(str, args)], check=True, capture_output=True, text=True).stdout
    last = json.loads(out.strip().splitlines()[-1])
    return last["secs"], last["value"]


# ---------------------------------------------------------------- inputs (same formulas as Rust)

def lcg(x):
    return (x * 6364136223846793005 + 1442695040888963407) & M64


def detection_frame(i):
    """benches/src/report.rs detection_frame(i), as the dict serde writes."""
    x = ((i * 0x9E3779B97F4A7C15) & M64) ^ 0xD1B54A32D192ED03
    u = []
    for _ in range(5):
        x = lcg(x)
        u.append((x >> 11) / 9007199254740992.0)
    bx, by = 1800.0 * u[0], 1000.0 * u[1]
    w, h = 20.0 + 100.0 * u[2], 20.0 + 60.0 * u[3]
    t = 1767225600000000000 + i * 33333333
    return {"t": t, "sensor": 1, "detections": [{
        "t": t, "sensor": 1,
        "bbox": {"x_min_px": bx, "y_min_px": by, "x_max_px": bx + w, "y_max_px": by + h},
        "class": "car", "score": u[4]}]}


def rts_measurements(n):
    k = np.arange(n, dtype=np.float64)
    return np.stack([10.0 + 25.0 * k / 30.0 + 0.5 * np.sin(1.7 * k), 3.0 + 0.3 * np.cos(2.3 * k)],
                    axis=1)


HOM = np.array([[0.0123, -0.0021, 3.1], [0.0004, -0.0951, 101.0], [0.00002, -0.0021, 1.0]])
K = np.array([[1400.0, 0.0, 965.0], [0.0, 1395.0, 538.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.32, 0.12, 0.0009, -0.0006, -0.02])  # k1, k2, p1, p2, k3 (OpenCV order)


def grid_1m():
    i = np.arange(1_000_000)
    return np.stack([(i % 1000) * 1.92, (i // 1000) * 1.08], axis=1).astype(np.float64)


def distort_px(und_px):
    """Brown-Conrady distortion of undistorted pixels (the model both sides use)."""
    x = (und_px[:, 0] - K[0, 2]) / K[0, 0]
    y = (und_px[:, 1] - K[1, 2]) / K[1, 1]
    k1, k2, p1, p2, k3 = DIST
    r2 = x * x + y * y
    rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd * K[0, 0] + K[0, 2], yd * K[1, 1] + K[1, 2]], axis=1)


# ---------------------------------------------------------------- peers

def py_mcap(frames, path):
    from mcap.writer import CompressionType, Writer
    start = time.perf_counter()
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD, chunk_size=1 << 20)
        w.start()
        sid = w.register_schema("trajx.DetectionFrame", "jsonschema", b"{}")
        cid = w.register_channel("/camera/detections", "json", sid)
        for i, fr in enumerate(frames):
            data = json.dumps(fr, separators=(",", ":")).encode()
            w.add_message(cid, log_time=fr["t"], data=data, publish_time=fr["t"], sequence=i)
        w.finish()
        # synced, as both Rust sides sync their finished file
        f.flush()
        os.fsync(f.fileno())
    return time.perf_counter() - start


def load_stream(path):
    raw = np.loadtxt(path, delimiter=",", skiprows=1)
    frames = int(raw[-1, 0]) + 1
    out = [np.zeros((0, 5))] * frames
    idx = raw[:, 0].astype(int)
    for k in range(frames):
        out[k] = np.ascontiguousarray(raw[idx == k][:, 2:7])
    return out


def sort_per_frame(stream):
    from ioutrack import Sort
    tracker = Sort(max_age=15, min_hits=3, iou_threshold=0.3, init_tracker_min_score=0.27)
    start = time.perf_counter()
    for boxes in stream:
        tracker.update(boxes)
    return (time.perf_counter() - start) / len(stream)


def filterpy_rts(z, reps):
    from filterpy.kalman import KalmanFilter
    dt, q = 1.0 / 30.0, 2.0
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt
    a, b, c = q * dt ** 3 / 3, q * dt ** 2 / 2, q * dt
    qm = np.array([[a, 0, b, 0], [0, a, 0, b], [b, 0, c, 0], [0, b, 0, c]])
    times, first = [], None
    for _ in range(reps):
        start = time.perf_counter()
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.F, kf.Q = f, qm
        kf.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
        kf.R = np.diag([0.25, 0.04])
        kf.x = np.array([z[0, 0], z[0, 1], 0.0, 0.0])
        kf.P = np.diag([0.25, 0.04, 400.0, 400.0])
        # the first measurement is the prior (as on the Rust side): filter the rest
        mu, cov, _, _ = kf.batch_filter(z[1:])
        xs, _, _, _ = kf.rts_smoother(mu, cov)
        times.append(time.perf_counter() - start)
        first = xs[0][0]
    return statistics.median(times), first


def median_time(reps, fn):
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


# ---------------------------------------------------------------- the run

def spread(values):
    v = sorted(values)
    if len(v) == 1:
        return v[0], v[0], v[0]
    q = statistics.quantiles(v, n=10, method="inclusive")
    return statistics.median(v), q[0], q[-1]


def machine():
    model = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    flags = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    fl = line.split()
                    flags = ", ".join(x for x in ("avx2", "avx512f", "avx512vbmi") if x in fl)
                    break
    except OSError:
        pass
    return model, os.cpu_count(), flags


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--core", type=int, default=None, help="core to pin to (default: the last)")
    ap.add_argument("--out", default=os.path.join(ROOT, "benches", "REPORT.md"))
    ap.add_argument("--mcap-messages", type=int, default=100_000)
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--only", default="mcap,tracker,rts,geometry",
                    help="comma-separated groups to run (mcap, tracker, rts, geometry); the other "
                         "rows of the existing report are kept")
    args = ap.parse_args()
    groups = set(args.only.split(","))
    unknown = groups - {"mcap", "tracker", "rts", "geometry"}
    if unknown:
        sys.exit(f"bench-report: unknown groups {sorted(unknown)}")

    exe = build_timer()
    core = args.core if args.core is not None else max(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    load_before = os.getloadavg()
    started = datetime.datetime.now(datetime.timezone.utc)
    tmp = tempfile.mkdtemp(prefix="trajx-bench-report-")

    # inputs, built before any clock
    n_msg = args.mcap_messages
    frames = [detection_frame(i) for i in range(n_msg)]
    sizes = [10, 50, 200]
    streams = {}
    for n in sizes:
        path = os.path.join(tmp, f"stream_{n}.csv")
        subprocess.run([exe, "gen-stream", str(n), str(args.frames), "1", path], check=True)
        streams[n] = load_stream(path)
    z = rts_measurements(300)
    pts = grid_1m()
    pts_cv = pts.reshape(-1, 1, 2)
    tight = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 20, 1e-9)

    # the same bytes: the Rust side's JSON of a frame against Python's
    for i in (0, n_msg - 1):
        ours = subprocess.run([exe, "mcap-json", str(i)], check=True, capture_output=True,
                              text=True).stdout.strip()
        if ours != json.dumps(frames[i], separators=(",", ":")):
            sys.exit(f"bench-report: frame {i} differs between Rust and Python:\n{ours}")

    # (name -> list per round) of seconds
    t = {}

    def put(key, value):
        t.setdefault(key, []).append(value)

    rows_per_round = []
    mcap_mb = {}

    def rust_mb(side, *args):
        secs, size = rust(*args)
        mcap_mb[side] = size / 1e6
        return secs

    def py_mb():
        mcap_mb["py"] = os.path.getsize(os.path.join(tmp, "py.mcap")) / 1e6
    for rnd in range(args.rounds):
        # MCAP: three sides, rotated
        sides = [
            ("mcap_ours", lambda: rust_mb("ours", exe, "mcap-trajx", n_msg, tmp)),
            ("mcap_bare", lambda: rust_mb("bare", exe, "mcap-bare", n_msg, tmp)),
            ("mcap_py", lambda: py_mcap(frames, os.path.join(tmp, "py.mcap"))),
        ] if "mcap" in groups else []
        for key, fn in sides[rnd % 3:] + sides[:rnd % 3]:
            put(key, fn())
        if sides:
            py_mb()
        pairs = []
        for n in (sizes if "tracker" in groups else []):
            pairs.append((f"track_ours_{n}", lambda n=n: rust(exe, "track-fusion", n, args.frames, 1)[0],
                          f"track_sort_{n}", lambda n=n: sort_per_frame(streams[n])))
        rts_pairs, geo_pairs = [], []
        rts_pairs.append(("rts_ours", lambda: rust(exe, "rts", 300, 200)[0],
                      "rts_filterpy", lambda: filterpy_rts(z, 5)[0]))
        geo_pairs.append(("hom_ours", lambda: rust(exe, "homography", 10)[0],
                      "hom_cv", lambda: median_time(10, lambda: cv2.perspectiveTransform(pts_cv, HOM))))
        geo_pairs.append(("und_ours", lambda: rust(exe, "undistort", 3)[0],
                      "und_cv_default", lambda: median_time(3, lambda: cv2.undistortPoints(pts_cv, K, DIST, P=K))))
        geo_pairs.append(("und_ours2", lambda: rust(exe, "undistort", 3)[0],
                      "und_cv_tight", lambda: median_time(
                          3, lambda: cv2.undistortPoints(pts_cv, K, DIST, None, None, K, tight))))
        pairs += rts_pairs if "rts" in groups else []
        pairs += geo_pairs if "geometry" in groups else []
        for ka, fa, kb, fb in pairs:
            order = [(ka, fa), (kb, fb)] if rnd % 2 == 0 else [(kb, fb), (ka, fa)]
            for key, fn in order:
                put(key, fn())
        rows_per_round.append(rnd)
        print(f"round {rnd + 1}/{args.rounds} done", file=sys.stderr)

    load_after = os.getloadavg()
    # accuracy, once (not timed)
    if "geometry" in groups:
        _, our_res = rust(exe, "undistort", 1)
        res_default = np.max(np.hypot(*(distort_px(cv2.undistortPoints(pts_cv, K, DIST, P=K)
                                                   .reshape(-1, 2)) - pts).T))
        res_tight = np.max(np.hypot(*(distort_px(cv2.undistortPoints(pts_cv, K, DIST, None, None, K,
                                                                     tight).reshape(-1, 2)) - pts).T))
    if "rts" in groups:
        _, our_first = rust(exe, "rts", 300, 1)
        _, fp_first = filterpy_rts(z, 1)

    def ratio(num, den):
        return spread([a / b for a, b in zip(t[num], t[den])])

    def med(key):
        return statistics.median(t[key])

    def fmt_ratio(r):
        return f"**{r[0]:.2f}x** ({r[1]:.2f}-{r[2]:.2f})"

    rows = []
    if "mcap" in groups:
        rate = lambda key: n_msg / med(key)  # noqa: E731
        r_py = ratio("mcap_py", "mcap_ours")
        r_bare = ratio("mcap_bare", "mcap_ours")
        rows.append((f"MCAP writing, {n_msg // 1000}k camera frames (~220 B JSON), zstd (ours level 1: "
                     f"{mcap_mb['ours']:.1f} MB; Python its level 3: {mcap_mb['py']:.1f} MB), trajx-log writer vs Python `mcap`",
                     f"{rate('mcap_ours') / 1e3:.0f}k msgs/s", f"{rate('mcap_py') / 1e3:.0f}k msgs/s",
                     fmt_ratio(r_py), ">= 10x", r_py[0] >= 10))
        rows.append((f"... the same vs the bare `mcap` crate (same messages, serde_json into one buffer, same "
                     f"zstd level and chunks: {mcap_mb['bare']:.1f} MB)",
                     f"{rate('mcap_ours') / 1e3:.0f}k msgs/s", f"{rate('mcap_bare') / 1e3:.0f}k msgs/s",
                     fmt_ratio(r_bare), ">= 0.90x", r_bare[0] >= 0.9))
    if "tracker" in groups:
        for n in sizes:
            r = ratio(f"track_sort_{n}", f"track_ours_{n}")
            goal, met = "", None
            if n == 50:
                goal, met = ">= 20x (~11 us)", r[0] >= 20
            if n == 200:
                goal, met = "<= 150 us", med(f"track_ours_{n}") <= 150e-6
            rows.append((f"fusion tracker step, camera only, N = {n}, generated stream, vs ioutrack-rs SORT",
                         f"{med(f'track_ours_{n}') * 1e6:.1f} us", f"{med(f'track_sort_{n}') * 1e6:.1f} us",
                         fmt_ratio(r), goal, met))
    if "rts" in groups:
        r = ratio("rts_filterpy", "rts_ours")
        rows.append(("RTS, 300 samples, forward filter + backward pass, vs filterpy",
                     f"{med('rts_ours') * 1e6:.1f} us", f"{med('rts_filterpy') * 1e3:.2f} ms",
                     fmt_ratio(r), "<= 30 us", med("rts_ours") <= 30e-6))
    if "geometry" in groups:
        r = ratio("hom_cv", "hom_ours")
        rows.append(("homography, 1M points (f64), vs OpenCV perspectiveTransform",
                     f"{med('hom_ours') * 1e3:.2f} ms", f"{med('hom_cv') * 1e3:.2f} ms",
                     fmt_ratio(r), ">= 1x", r[0] >= 1))
        r = ratio("und_cv_default", "und_ours")
        rows.append((f"undistortion, 1M points, vs OpenCV undistortPoints at its default criteria "
                     f"(residual: ours {our_res:.1e} px, OpenCV {res_default:.2f} px)",
                     f"{med('und_ours') * 1e3:.1f} ms", f"{med('und_cv_default') * 1e3:.1f} ms",
                     fmt_ratio(r), "> 1x", r[0] > 1))
        r = ratio("und_cv_tight", "und_ours2")
        rows.append((f"... vs undistortPoints at equal accuracy (20 iterations, eps 1e-9; residual "
                     f"{res_tight:.1e} px)",
                     f"{med('und_ours2') * 1e3:.1f} ms", f"{med('und_cv_tight') * 1e3:.1f} ms",
                     fmt_ratio(r), ">= 10x", r[0] >= 10))

    model, cores, flags = machine()
    lines = [
        "# trajx-rs against its peers, side by side",
        "",
        f"Written by `make bench-report` (benches/report/run.py) on {started:%Y-%m-%d %H:%M} UTC, "
        f"{args.rounds} rounds. Do not edit by hand.",
        "",
        f"Machine: {model}, {cores} cores ({flags or 'no AVX2'}), {platform.system()} "
        f"{platform.release()}; load average (1, 5, 15 min) before "
        f"{load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}, after "
        f"{load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f}.",
        "",
        f"Method: everything pinned to core {core}; OMP/OPENBLAS/MKL/OpenCV threads = 1; wall time; "
        "each row's sides alternate every round (the order swapped, three sides rotated); figures "
        "are medians over rounds, ratios (peer time / ours, > 1 means trajx-rs is faster) the "
        "median of the per-round ratios with the 10-90 % spread in brackets. trajx-log's writer "
        "runs its writer thread by design; it shares the one core with the producer.",
        "",
        "| path | trajx-rs | peer | ratio (spread) | goal | met |",
        "|---|---|---|---|---|---|",
    ]
    for name, ours, peer, rat, goal, met in rows:
        mark = "" if met is None else ("yes" if met else "**no**")
        lines.append(f"| {name} | {ours} | {peer} | {rat} | {goal} | {mark} |")
    lines += [
        "",
        "## Inputs",
        "",
        "- MCAP: camera frames with one detection each (benches/src/report.rs `detection_frame`, "
        "the same LCG in run.py; the first message's bytes are checked equal), zstd (Rust: "
        "trajx-log's default level 1, both sides; Python `mcap`: zstandard's level 3, which its "
        "Writer does not let a user change), 1 MiB chunks, no compression threads; every side "
        "fsyncs its finished file (trajx-log does, for durability); Python serialises with "
        "`json.dumps` as a user would, and so do both Rust sides (serde_json).",
        f"- Tracker: `box_stream` (benches/src/report.rs, `StreamConfig::peers`): N vehicles "
        f"moving freely in 1920x1080 at up to 4 px per frame, 1.5 px corner noise, 5 % missed, "
        f"Poisson(2) false boxes per frame, a mean life of 10 s with births, {args.frames} frames "
        "at 30 Hz, seed 1. SORT gets the boxes (max_age 15, min_hits 3, IoU 0.3); the fusion "
        "tracker gets each box's bottom centre scaled 0.05 m/px with its covariance. Time per "
        "frame over the whole stream.",
        "- RTS: 300 measurements of a weaving vehicle at 30 Hz, constant velocity, q = 2 m^2/s^3, "
        "R = diag(0.25, 0.04) m^2, the first measurement as the prior; the smoothed x of the "
        + (f"first filtered sample: ours {our_first:.9f}, filterpy {fp_first:.9f}."
           if "rts" in groups else "first filtered sample: not run."),
        "- Geometry: the inputs of crates/trajx-geometry/benches/geometry.rs (a 1000 x 1000 grid "
        "over a 1920 x 1080 image, k1-k3, p1, p2). The residual is the largest distance between "
        "the re-distorted output and the input.",
        "",
        "## Not measured here",
        "",
        "- Detector pre- and post-processing at 1080p and the replay / daemon latency rows of "
        "issue 23: not part of this run (see ARCHITECTURE.md and `make bench-compare` for the "
        "detector's inference comparison).",
        "",
    ]
    try:
        with open(args.out) as f:
            old = f.read().split("\n")
    except OSError:
        old = []
    # a "## Limits" section (hand-written analysis, measured) is kept
    limits = []
    if "## Limits" in old:
        start = old.index("## Limits")
        end = next((i for i in range(start + 1, len(old)) if old[i].startswith("## ")), len(old))
        limits = old[start:end]
    if groups != {"mcap", "tracker", "rts", "geometry"} and old:
        # partial run: replace only this run's rows (matched by the name before " (")
        key = lambda line: line.split(" | ")[0].split(" (")[0]  # noqa: E731
        new_rows = {key(x): x for x in lines if x.startswith("| ") and not x.startswith("| path")}
        lines_new = lines
        lines = [new_rows.get(key(x), x) if x.startswith("| ") else x for x in old]
        # and the Inputs entries of the groups run ("- MCAP: ...", "- Geometry: ...")
        ran = {"mcap": "- MCAP", "tracker": "- Tracker", "rts": "- RTS", "geometry": "- Geometry"}
        heads = {ran[g] for g in groups}
        new_inputs = {x.split(":")[0]: x for x in lines_new if x.split(":")[0] in heads}
        lines = [new_inputs.get(x.split(":")[0], x) if x.startswith("- ") else x for x in lines]
        note = (f"- {', '.join(sorted(groups))}: run alone on {started:%Y-%m-%d %H:%M} UTC, "
                f"{args.rounds} rounds, load average before {load_before[0]:.2f} "
                f"{load_before[1]:.2f} {load_before[2]:.2f}, after {load_after[0]:.2f} "
                f"{load_after[1]:.2f} {load_after[2]:.2f}.")
        if "## Partial runs" not in lines:
            lines += ["## Partial runs", "", "Rows rerun alone since the full run above:", ""]
        at = lines.index("## Partial runs") + 4
        lines.insert(at, note)
        while lines and lines[-1] == "":
            lines.pop()
        lines.append("")
    elif limits:
        lines += limits
    with open(args.out, "w") as f:
        f.write("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
