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
        [--only mcap,tracker,rts,geometry,encoding,detector,replay,latency]

The rows without a peer run the same way (rounds, medians, spreads): `replay` times the
release `trajx-rs replay` of `trajx-rs sim record` recordings of
fixtures/scenarios/traffic_long.toml (300 s, and the same at 600 s for its peak memory, from
the child's rusage), `latency` runs the live daemon (`trajx-rs run`, ordering window 0) on
loopback against `trajx-rs sim stream` of the same scene at 4x its inflow, streamed at real
time, and reads its p99 per sensor kind (from the datagram's receipt, decode included),
`detector` times FastestDet's stages on a 1080p frame (and Python onnxruntime's inference
beside ours), `encoding` writes the same `/tracks` and `/trajectories` content as JSON and as
protobuf through the `mcap` crate and checks the protobuf file with Python's `protobuf`.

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
import re  # noqa: E402
import signal  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import cv2  # noqa: E402

cv2.setNumThreads(1)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
M64 = (1 << 64) - 1


# ---------------------------------------------------------------- the Rust timer

def cargo_executable(cargo_args, target):
    """Runs cargo (`--message-format json`) and returns the executable it reports for `target`."""
    out = subprocess.run(["cargo", *cargo_args, "--locked", "--message-format", "json"],
                         cwd=ROOT, check=True, capture_output=True, text=True).stdout
    exe = None
    for line in out.splitlines():
        try:
            msg = json.loads(line)
        except json.JSONDecodeError:
            continue
        if msg.get("reason") == "compiler-artifact" and msg.get("target", {}).get("name") == target \
                and msg.get("executable"):
            exe = msg["executable"]
    if exe is None:
        sys.exit(f"bench-report: cargo did not report {target}'s executable")
    return exe


def build_timer():
    """Builds the report bench in release and returns the path of its binary."""
    return cargo_executable(["bench", "-p", "trajx-benches", "--bench", "report", "--no-run"], "report")


def build_cli():
    """Builds trajx-rs in release and returns the path of its binary."""
    return cargo_executable(["build", "--release", "-p", "trajx-rs"], "trajx-rs")


def scenario(path, out, duration_secs, inflow_factor=1.0):
    """A copy of scenario `path` with its duration and both inflows (vehicles per minute) set."""
    with open(path) as f:
        text = f.read()
    text = re.sub(r"(?m)^duration_secs = .*$", f"duration_secs = {duration_secs:.1f}", text)
    for key in ("main_inflow_veh_per_min", "ramp_inflow_veh_per_min"):
        m = re.search(rf"(?m)^{key} = ([0-9.]+)$", text)
        if m is None:
            sys.exit(f"bench-report: {path} has no {key}")
        text = text.replace(m.group(0), f"{key} = {float(m.group(1)) * inflow_factor:.1f}")
    with open(out, "w") as f:
        f.write(text)
    return out


def timed_child(cmd, tmp):
    """Runs `cmd`: (wall seconds, peak RSS in MB). The peak is GNU time's (`%M`, the child's
    rusage): a child forked straight from this process would inherit this process's
    high-water mark (Linux keeps the largest RSS across exec), numpy and the MCAP frames
    included."""
    rss_file = os.path.join(tmp, "rss.txt")
    start = time.perf_counter()
    p = subprocess.run(["/usr/bin/time", "-f", "%M", "-o", rss_file, *cmd],
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    secs = time.perf_counter() - start
    if p.returncode != 0:
        sys.exit(f"bench-report: {' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    with open(rss_file) as f:
        return secs, int(f.read().split()[-1]) * 1024 / 1e6


def daemon_latency(cli, site, scen, ready, stream_secs):
    """One live run: the daemon on loopback (ordering window 0), the scene streamed into it at
    real time; its p99 per sensor kind and overall, seconds, and its trajectories."""
    if os.path.exists(ready):
        os.remove(ready)
    d = subprocess.Popen([cli, "run", "--config", site, "--ready-file", ready,
                          "--set", "pipeline.reorder_window_secs=0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for _ in range(600):
        if os.path.exists(ready) and os.path.getsize(ready) > 0:
            break
        if d.poll() is not None:
            sys.exit(f"bench-report: the daemon ended before it was ready:\n{d.stderr.read()[-2000:]}")
        time.sleep(0.05)
    else:
        d.kill()
        sys.exit("bench-report: the daemon wrote no ready file in 30 s")
    subprocess.run([cli, "sim", "stream", "--scenario", scen, "--ready", ready, "--speed", "1"],
                   check=True, capture_output=True, timeout=stream_secs * 3 + 60)
    d.send_signal(signal.SIGINT)
    out, err = d.communicate(timeout=120)
    if d.returncode != 0:
        sys.exit(f"bench-report: the daemon failed ({d.returncode}):\n{err[-2000:]}")
    by_kind = dict((k.lower(), float(v) / 1e3) for k, v in
                   re.findall(r"(Radar|Camera) ([0-9.]+) ms", out.split("by sensor kind:")[-1]))
    m = re.search(r"(\d+) trajectories; datagram -> track latency p50 ([0-9.]+) ms, p99 ([0-9.]+) ms", out)
    if m is None or set(by_kind) != {"radar", "camera"}:
        sys.exit(f"bench-report: no latency in the daemon's summary:\n{out}")
    return by_kind["radar"], by_kind["camera"], float(m.group(3)) / 1e3, int(m.group(1))


def ort_session():
    """FastestDet in Python onnxruntime, one thread, and its 352x352 input from the same
    street frame (cv2 INTER_AREA + /255, as the upstream demo)."""
    import onnxruntime
    data = os.environ.get("TRAJX_DATA", "/work/shared/data")
    opts = onnxruntime.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    opts.execution_mode = onnxruntime.ExecutionMode.ORT_SEQUENTIAL
    sess = onnxruntime.InferenceSession(os.path.join(data, "detector/FastestDet/FastestDet.onnx"),
                                        opts, providers=["CPUExecutionProvider"])
    img = cv2.imread(os.path.join(data, "imagery/laurier-frame-27.png"))
    x = cv2.resize(cv2.resize(img, (1920, 1080), interpolation=cv2.INTER_LINEAR), (352, 352),
                   interpolation=cv2.INTER_AREA)
    x = (x.transpose(2, 0, 1).reshape(1, 3, 352, 352) / 255).astype("float32")
    name = sess.get_inputs()[0].name
    for _ in range(3):
        sess.run(None, {name: x})
    return sess, {name: x}


def cv_frames():
    """The 1080p street frame as the Rust side makes it (RGB scaled to 1920x1080, here in BGR)
    and its I420 conversion, for the Python pre-processing peers."""
    data = os.environ.get("TRAJX_DATA", "/work/shared/data")
    img = cv2.imread(os.path.join(data, "imagery/laurier-frame-27.png"))
    hd = cv2.resize(img, (1920, 1080), interpolation=cv2.INTER_LINEAR)
    return hd, cv2.cvtColor(hd, cv2.COLOR_BGR2YUV_I420)


def cv_pre(frame, kind, reps):
    """Median seconds of the upstream demo's pre-processing with cv2.resize INTER_LINEAR (as
    FastestDet trains and evaluates): the resize, planar float /255; YUV converted to BGR
    first (cv2.cvtColor, as a user of cv2 would)."""
    def once():
        bgr = cv2.cvtColor(frame, cv2.COLOR_YUV2BGR_I420) if kind == "yuv420" else frame
        x = cv2.resize(bgr, (352, 352), interpolation=cv2.INTER_LINEAR)
        return (x.transpose(2, 0, 1).reshape(1, 3, 352, 352) / 255).astype("float32")
    return median_time(reps, once)


def ort_infer(sess, feed, reps):
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        sess.run(None, feed)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def check_protobuf(exe, path, channel):
    """Decodes the first message of a protobuf MCAP as Foxglove does (the message class built
    from the schema's FileDescriptorSet) and compares it with the same message's JSON."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        schema, chan, msg = next(make_reader(f).iter_messages())
    if schema.encoding != "protobuf" or chan.message_encoding != "protobuf":
        sys.exit(f"bench-report: {path}: schema {schema.encoding}, messages {chan.message_encoding}")
    pool = descriptor_pool.DescriptorPool()
    for fd in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(fd)
    pb = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name)).FromString(msg.data)
    j = json.loads(subprocess.run([exe, "encode-dump", channel, "0"], check=True,
                                  capture_output=True, text=True).stdout)
    enum = lambda m, field: m.DESCRIPTOR.fields_by_name[field].enum_type.values_by_number[  # noqa: E731
        getattr(m, field)].name.lower()
    opt = lambda m, field: getattr(m, field) if m.HasField(field) else None  # noqa: E731
    flat = lambda c: [v for row in c for v in row]  # noqa: E731
    ok = True
    if channel == "tracks":
        ok &= pb.t_ns == j["t"] and len(pb.tracks) == len(j["tracks"])
        for p, q in zip(pb.tracks, j["tracks"]):
            bbox = [p.bbox.x_min_px, p.bbox.y_min_px, p.bbox.x_max_px, p.bbox.y_max_px] \
                if p.HasField("bbox") else None
            qbox = [q["bbox"][k] for k in ("x_min_px", "y_min_px", "x_max_px", "y_max_px")] \
                if q["bbox"] else None
            ok &= (p.track_id == q["track_id"] and p.t_ns == q["t"]
                   and list(p.position_m) == q["position_m"] and list(p.velocity_mps) == q["velocity_mps"]
                   and list(p.covariance) == flat(q["covariance"]) and bbox == qbox
                   and enum(p, "class") == q["class"] and p.confirmed == q["confirmed"]
                   and p.camera == q["sensors"]["camera"] and p.radar == q["sensors"]["radar"]
                   and opt(p, "length_m") == q["length_m"] and opt(p, "width_m") == q["width_m"])
    else:
        t = j["trajectory"]
        ok &= (pb.track_id == t["track_id"] and enum(pb, "class") == t["class"]
               and enum(pb, "frame") == t["frame"] and opt(pb, "height_m") == t["height_m"]
               and opt(pb, "length_m") == t["length_m"] and pb.class_votes.truck == t["class_votes"]["truck"]
               and len(pb.points) == len(t["points"]))
        for p, q in zip(pb.points, t["points"]):
            ok &= (p.t_ns == q["t"] and list(p.position_m) == q["position_m"]
                   and list(p.velocity_mps) == q["velocity_mps"] and p.heading_rad == q["heading_rad"]
                   and list(p.covariance) == flat(q["covariance"]) and enum(p, "kind") == q["kind"]
                   and p.camera == q["sensors"]["camera"] and p.radar == q["sensors"]["radar"])
    if not ok:
        sys.exit(f"bench-report: {path}: the protobuf message differs from its JSON")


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


GROUPS = ("mcap", "tracker", "rts", "geometry", "encoding", "detector", "replay", "latency")
FIXTURE = os.path.join(ROOT, "fixtures", "scenarios", "traffic_long.toml")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--core", type=int, default=None, help="core to pin to (default: the last)")
    ap.add_argument("--out", default=os.path.join(ROOT, "benches", "REPORT.md"))
    ap.add_argument("--mcap-messages", type=int, default=100_000)
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--only", default=",".join(GROUPS),
                    help=f"comma-separated groups to run ({', '.join(GROUPS)}); the other "
                         "rows of the existing report are kept")
    ap.add_argument("--latency-secs", type=float, default=40.0,
                    help="simulated (= streamed) seconds of each daemon latency run")
    ap.add_argument("--latency-rounds", type=int, default=3,
                    help="daemon latency runs (each --latency-secs long)")
    ap.add_argument("--detect-reps", type=int, default=15)
    ap.add_argument("--encode-tracks", type=int, default=3000, help="/tracks messages")
    ap.add_argument("--encode-trajectories", type=int, default=300, help="/trajectories messages")
    args = ap.parse_args()
    groups = set(args.only.split(","))
    unknown = groups - set(GROUPS)
    if unknown:
        sys.exit(f"bench-report: unknown groups {sorted(unknown)}")

    exe = build_timer()
    cli = build_cli() if groups & {"replay", "latency"} else None
    if "ORT_DYLIB_PATH" not in os.environ:
        os.environ["ORT_DYLIB_PATH"] = os.path.join(ROOT, ".cache", "onnxruntime",
                                                    "libonnxruntime.so.1.31.1")
    all_cores = sorted(os.sched_getaffinity(0))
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

    # replay: the recordings, once per run (not timed)
    recordings = {}
    if "replay" in groups:
        for secs in (300, 600):
            out = os.path.join(tmp, f"rec{secs}")
            scen = scenario(FIXTURE, os.path.join(tmp, f"traffic_{secs}.toml"), secs)
            subprocess.run([cli, "sim", "record", "--scenario", scen, "--out", out], check=True,
                           capture_output=True)
            recordings[secs] = sorted(os.path.join(out, x) for x in os.listdir(out) if x.endswith(".mcap"))
            if not recordings[secs]:
                sys.exit(f"bench-report: sim record wrote no MCAP into {out}")
    if "latency" in groups:
        lat_scen = scenario(FIXTURE, os.path.join(tmp, "traffic_4x.toml"), args.latency_secs, 4.0)
        lat_site = os.path.join(tmp, "site_4x.toml")
        subprocess.run([cli, "sim", "config", "--scenario", lat_scen, "--out", lat_site,
                        "--mcap-dir", os.path.join(tmp, "latency_run")], check=True, capture_output=True)
    if "detector" in groups:
        ort_sess, ort_feed = ort_session()
        cv_hd = dict(zip(("rgb", "yuv420"), cv_frames()))
    n_enc = {"tracks": args.encode_tracks, "trajectories": args.encode_trajectories}
    if "encoding" in groups:
        for ch, n in n_enc.items():
            rust(exe, "encode", "protobuf", ch, 50, tmp, "keep")
            check_protobuf(exe, os.path.join(tmp, f"protobuf-{ch}.mcap"), ch)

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

    def enc_mb(side, fmt, ch, n):
        secs, size = rust(exe, "encode", fmt, ch, n, tmp)
        mcap_mb[side] = size / 1e6
        return secs

    def det_share(kind, filt="area"):
        # the inference of this call goes beside the pre+post time: the share is per round
        inf, pre_post = rust(exe, "detect", kind, args.detect_reps, filt)
        key = kind if filt == "area" else f"{kind}_{filt}"
        put(f"det_inf_{key}", inf)
        put(f"det_pp_{key}", pre_post)
        return inf

    rss = {}

    def replay_once(secs, cores):
        # the replay is an offline batch job: its row runs on every core (reading and tracking,
        # serialising, chunking, zstd workers), the "one core" row pinned as the rest
        pin = ",".join(map(str, sorted(os.sched_getaffinity(0) if cores == 1 else all_cores)))
        wall, mb = timed_child(["taskset", "-c", pin, cli, "replay", *recordings[secs], "--out",
                                os.path.join(tmp, f"replay{secs}")], tmp)
        rss.setdefault((secs, cores), []).append(mb)
        return wall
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
            pairs.append((f"track_ours_{n}", lambda n=n: rust(exe, "track-fusion", n, args.frames, 1, 3)[0],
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
        if "encoding" in groups:
            for ch, n in n_enc.items():
                pairs.append((f"enc_pb_{ch}", lambda ch=ch, n=n: enc_mb(f"pb_{ch}", "protobuf", ch, n),
                              f"enc_json_{ch}", lambda ch=ch, n=n: enc_mb(f"json_{ch}", "json", ch, n)))
        if "detector" in groups:
            for kind in ("rgb", "yuv420"):
                pairs.append((f"det_{kind}", lambda kind=kind: det_share(kind),
                              f"det_ort_{kind}", lambda: ort_infer(ort_sess, ort_feed, args.detect_reps)))
                pairs.append((f"det_{kind}_bl", lambda kind=kind: det_share(kind, "bilinear"),
                              f"det_cv_{kind}", lambda kind=kind: cv_pre(cv_hd[kind], kind, args.detect_reps)))
                pairs.append((f"det_{kind}_fl", lambda kind=kind: det_share(kind, "floor"),
                              f"det_ortf_{kind}", lambda: ort_infer(ort_sess, ort_feed, args.detect_reps)))
        if "replay" in groups:
            pairs.append(("replay_300", lambda: replay_once(300, 2), "replay_600", lambda: replay_once(600, 2)))
            pairs.append(("replay_300_1c", lambda: replay_once(300, 1),
                          "replay_600_1c", lambda: replay_once(600, 1)))
        for ka, fa, kb, fb in pairs:
            order = [(ka, fa), (kb, fb)] if rnd % 2 == 0 else [(kb, fb), (ka, fa)]
            for key, fn in order:
                put(key, fn())
        if "latency" in groups and rnd < args.latency_rounds:
            radar, camera, overall, trajectories = daemon_latency(
                cli, lat_site, lat_scen, os.path.join(tmp, "ready.json"), args.latency_secs)
            put("lat_radar", radar)
            put("lat_camera", camera)
            put("lat_all", overall)
            put("lat_traj", trajectories)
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
                # the time 20x means in this run (the issue's ~11 us was SORT's 213 us then)
                goal = f">= 20x (~{med(f'track_sort_{n}') / 20 * 1e6:.1f} us here)"
                met = r[0] >= 20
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

    if "encoding" in groups:
        for ch, label in (("tracks", "`/tracks`, 20 tracks per message"),
                          ("trajectories", "`/trajectories`, 250 samples per message")):
            n = n_enc[ch]
            r = ratio(f"enc_json_{ch}", f"enc_pb_{ch}")
            pb_mb, js_mb = mcap_mb[f"pb_{ch}"], mcap_mb[f"json_{ch}"]
            rows.append((f"MCAP encoding, {label}: protobuf vs our JSON ({n} messages through the bare "
                         f"`mcap` crate, zstd level 1; protobuf {pb_mb:.1f} MB, JSON {js_mb:.1f} MB: "
                         f"{js_mb / pb_mb:.2f}x the bytes)",
                         f"{n / med(f'enc_pb_{ch}') / 1e3:.1f}k msgs/s",
                         f"{n / med(f'enc_json_{ch}') / 1e3:.1f}k msgs/s (JSON)",
                         fmt_ratio(r), "measurement", None))
    if "detector" in groups:
        def share_row(key, name, goal=True):
            # pre+post (or the floor's read) over the inference of the same call, per round
            sh = spread([pp / inf for pp, inf in zip(t[f"det_pp_{key}"], t[f"det_inf_{key}"])])
            rows.append((name, f"{med(f'det_pp_{key}') * 1e3:.2f} ms / {med(f'det_inf_{key}') * 1e3:.2f} ms",
                         "", f"**{sh[0] * 100:.1f} %** ({sh[1] * 100:.1f}-{sh[2] * 100:.1f})",
                         "<= 5 %" if goal else "measurement", sh[0] <= 0.05 if goal else None))
        for kind, label in (("rgb", "RGB"), ("yuv420", "YUV 4:2:0")):
            share_row(kind, f"detector pre+post, 1080p {label} to 352x352, share of FastestDet inference "
                            f"(one thread; ours: pre+post / inference)")
        for kind, label in (("rgb", "RGB"), ("yuv420", "YUV 4:2:0")):
            key = f"{kind}_bilinear"
            share_row(key, f"detector pre+post, 1080p {label} to 352x352, bilinear (`filter = bilinear`: "
                           f"OpenCV's INTER_LINEAR, as FastestDet trains and evaluates), share of FastestDet "
                           f"inference")
            t[f"det_ppl_{kind}"] = t[f"det_pp_{key}"]
            r = ratio(f"det_cv_{kind}", f"det_ppl_{kind}")
            conv = "cv2.cvtColor I420 to BGR, then " if kind == "yuv420" else ""
            rows.append((f"... bilinear, 1080p {label}: our pre+post vs Python cv2 pre-processing alone "
                         f"({conv}cv2.resize INTER_LINEAR, planar float /255)", f"{med(f'det_pp_{key}') * 1e3:.2f} ms",
                         f"{med(f'det_cv_{kind}') * 1e3:.2f} ms", fmt_ratio(r), "", None))
        for kind, label, mb in (("rgb", "RGB", 6.2), ("yuv420", "YUV 4:2:0", 3.1)):
            share_row(f"{kind}_floor", f"detector memory floor, 1080p {label} ({mb} MB): its bytes read once "
                                       f"where pre-processing reads them (after an inference), share of FastestDet "
                                       f"inference", goal=False)
        t["det_inf_all"] = t["det_rgb"] + t["det_yuv420"]
        t["det_ort_all"] = t["det_ort_rgb"] + t["det_ort_yuv420"]
        r = ratio("det_ort_all", "det_inf_all")
        rows.append(("... FastestDet inference at 352x352 (the same session), vs Python onnxruntime, one "
                     "thread each", f"{med('det_inf_all') * 1e3:.2f} ms", f"{med('det_ort_all') * 1e3:.2f} ms",
                     fmt_ratio(r), "", None))
    if "replay" in groups:
        r = spread([300.0 / w for w in t["replay_300"]])
        rows.append((f"replay of a 300 s recording (traffic_long from `trajx-rs sim record`; `trajx-rs "
                     f"replay`, release, on {len(all_cores)} cores: reading and tracking, serialising, "
                     "chunking, and zstd compressing 8 MiB chunks on one worker per core; recorded "
                     "seconds per wall-clock second)",
                     f"{r[0]:.0f}x real time ({med('replay_300'):.2f} s)", "",
                     f"**{r[0]:.0f}x** ({r[1]:.0f}-{r[2]:.0f})", ">= 1000x", r[0] >= 1000))
        r1 = spread([300.0 / w for w in t["replay_300_1c"]])
        rows.append(("... the same pinned to one core (no zstd workers: the chunking thread "
                     "compresses)", f"{r1[0]:.0f}x real time "
                     f"({med('replay_300_1c'):.2f} s)", "", f"{r1[0]:.0f}x ({r1[1]:.0f}-{r1[2]:.0f})",
                     "", None))
        mem = spread([b / a for a, b in zip(rss[(300, 2)], rss[(600, 2)])])
        r600 = spread([600.0 / w for w in t["replay_600"]])
        rows.append((f"... its peak memory against a 600 s recording's (peak RSS of the replay process; "
                     f"the 600 s replay at {r600[0]:.0f}x real time)",
                     f"{statistics.median(rss[(300, 2)]):.1f} MB", f"600 s: {statistics.median(rss[(600, 2)]):.1f} MB",
                     f"**{mem[0]:.2f}x** ({mem[1]:.2f}-{mem[2]:.2f})", "flat: 600 s / 300 s <= 1.10x",
                     mem[0] <= 1.10))
    if "latency" in groups:
        runs = len(t["lat_all"])
        for kind, label in (("radar", "radar object lists"), ("camera", "camera detection frames")):
            r = spread(t[f"lat_{kind}"])
            rows.append((f"daemon datagram-to-track p99, {label} (from the datagram's receipt, decode "
                         f"included; ordering window 0; 4x traffic; the live daemon on loopback, {runs} "
                         f"run(s) of {args.latency_secs:.0f} s streamed at real time; median of the "
                         "runs' p99)",
                         f"{r[0] * 1e3:.3f} ms", "", f"({r[1] * 1e3:.3f}-{r[2] * 1e3:.3f} ms)", "<= 2 ms",
                         r[0] <= 2e-3))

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
        "frame over the whole stream, both sides a fresh tracker in a process that has run "
        "before: SORT a new `Sort` each round in the running Python (its allocator's pools "
        "warm from the rounds before), ours the median of three passes of a new "
        "`FusionTracker` in one process (the first pass of a fresh process also pays its "
        "heap's first page faults, about 12 % of a pass at N = 50).",
        "- RTS: 300 measurements of a weaving vehicle at 30 Hz, constant velocity, q = 2 m^2/s^3, "
        "R = diag(0.25, 0.04) m^2, the first measurement as the prior; the smoothed x of the "
        + (f"first filtered sample: ours {our_first:.9f}, filterpy {fp_first:.9f}."
           if "rts" in groups else "first filtered sample: not run."),
        "- Geometry: the inputs of crates/trajx-geometry/benches/geometry.rs (a 1000 x 1000 grid "
        "over a 1920 x 1080 image, k1-k3, p1, p2). The residual is the largest distance between "
        "the re-distorted output and the input.",
        "- Encoding: the same content on both sides (benches/src/encoding.rs: `/tracks` steps of "
        "20 live tracks with covariances, boxes on every fourth; `/trajectories` of 250 samples, "
        "full-precision f64), JSON by serde_json as trajx-log writes it, protobuf by prost from a "
        "proto2 schema whose FileDescriptorSet is the MCAP schema (encoding `protobuf`, as "
        "Foxglove reads it); both written by the `mcap` crate with trajx-log's zstd level 1 and "
        "1 MiB chunks, the file synced; time from the writer's creation, serialisation included. "
        "run.py decodes the first message of each protobuf file with Python's `protobuf` from "
        "that schema and checks it equal to the JSON. trajx-log keeps writing JSON.",
        "- Detector: FastestDet (/work/shared/data/detector/FastestDet, the project's model), one "
        "intra-op thread, on the Laurier street frame scaled to 1920x1080 (RGB, and its YUV "
        "4:2:0 conversion as a video decoder gives it); each call times pre-processing, "
        f"inference and post-processing {args.detect_reps} times in turn (wall time) and the "
        "share is its median pre+post over its median inference. Python: onnxruntime on the "
        "same model, its input from cv2 (INTER_AREA, /255), timed in the same rounds. The bilinear "
        "rows: the same calls with `filter = bilinear` (OpenCV's INTER_LINEAR, equal to cv2's on "
        "this frame, tests/opencv_resize.rs), beside Python's pre-processing alone in the same "
        "rounds: cv2.resize INTER_LINEAR, planar float /255 (YUV: cv2.cvtColor I420 to BGR first); "
        "its ratio is cv2's time over our pre+post. The floor rows: the same calls, the frame's "
        "bytes added once (eight at a time) in place of pre-processing, so in the cache state "
        "pre-processing finds them in (after the previous inference).",
        "- Replay: `trajx-rs sim record` of fixtures/scenarios/traffic_long.toml (300 s, about "
        "20 vehicles per minute) and of the same scene at 600 s, made once per report run; "
        "`trajx-rs replay <files> --out <scratch>`, on all cores and pinned to one; wall time "
        "and peak RSS from the child's rusage, the two lengths alternating every round.",
        f"- Latency: the same scene at 4x its inflow (80 vehicles per minute), "
        f"{args.latency_secs:.0f} s; `trajx-rs sim config` for its site, `trajx-rs run --set "
        "pipeline.reorder_window_secs=0` (release) and `trajx-rs sim stream --speed 1` into it "
        "over loopback UDP, both on the pinned core; the daemon's summary gives the p99 of "
        "every consumed frame's latency per sensor kind, from the receiver's receipt time stamp "
        "(taken before decoding) to the end of the tracker step that consumed it.",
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
    if groups != set(GROUPS) and old:
        # partial run: replace only this run's rows (matched by the name before " (")
        key = lambda line: line.split(" | ")[0].split(" (")[0]  # noqa: E731
        new_rows = {key(x): x for x in lines if x.startswith("| ") and not x.startswith("| path")}
        lines_new = lines
        lines = [new_rows.get(key(x), x) if x.startswith("| ") else x for x in old]
        # and the Inputs entries of the groups run ("- MCAP: ...", "- Geometry: ...")
        # the section of rows not measured (before every group was) goes
        if "## Not measured here" in lines:
            start = lines.index("## Not measured here")
            end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
            del lines[start:end]
        # rows new to the report go after its last row
        old_keys = {key(x) for x in old if x.startswith("| ")}
        last = max(i for i, x in enumerate(lines) if x.startswith("| "))
        lines[last + 1:last + 1] = [x for k, x in new_rows.items() if k not in old_keys]
        ran = {"mcap": "- MCAP", "tracker": "- Tracker", "rts": "- RTS", "geometry": "- Geometry",
               "encoding": "- Encoding", "detector": "- Detector", "replay": "- Replay",
               "latency": "- Latency"}
        heads = {ran[g] for g in groups}
        new_inputs = {x.split(":")[0]: x for x in lines_new if x.split(":")[0] in heads}
        old_heads = {x.split(":")[0] for x in lines if x.startswith("- ")}
        lines = [new_inputs.get(x.split(":")[0], x) if x.startswith("- ") else x for x in lines]
        if "## Inputs" in lines:
            at = lines.index("## Inputs") + 2
            while at < len(lines) and lines[at].startswith("- "):
                at += 1
            lines[at:at] = [x for h, x in new_inputs.items() if h not in old_heads]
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
