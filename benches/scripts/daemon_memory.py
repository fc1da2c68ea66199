#!/usr/bin/env python3
"""Resident memory of the `trajx-rs run` daemon process over a one-hour accelerated run.

The long traffic scene (`fixtures/scenarios/traffic_long.toml`: about 20 vehicles per minute) is
stretched to one hour and streamed over loopback UDP (ARS548 datagrams and camera detection
frames) by `trajx-rs sim stream --speed S` into a real daemon process (`trajx-rs run`, with the
MCAP recording on). The daemon's resident set (VmRSS from /proc/<pid>/status) is sampled every
`--interval` seconds of wall time; the curve is written as CSV and summarised: RSS at the start
of traffic, in the middle and at the end, the maximum, and the least-squares slope over the
second half of the run in MiB per simulated hour (flat memory: a slope near zero).

The ordering window is widened to the data time that the wall-clock jitter covers at this speed
(0.05 s of data per unit of speed, as `trajx-rs demo` does), with `--set`.

Usage (from the repository root, after `cargo build --release -p trajx-rs`):

    python3 benches/scripts/daemon_memory.py --speed 20 --out out/daemon_memory

Only the Python standard library is needed.
"""

import argparse
import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


def rss_kib(pid: int) -> int:
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for pid {pid}")


def slope_mib_per_hour(points):
    """Least-squares slope of (simulated seconds, KiB) in MiB per simulated hour."""
    n = len(points)
    if n < 2:
        return float("nan")
    mx = sum(p[0] for p in points) / n
    my = sum(p[1] for p in points) / n
    sxx = sum((p[0] - mx) ** 2 for p in points)
    sxy = sum((p[0] - mx) * (p[1] - my) for p in points)
    return (sxy / sxx) * 3600.0 / 1024.0 if sxx > 0 else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--exe", default="target/release/trajx-rs")
    ap.add_argument("--scenario", default="fixtures/scenarios/traffic_long.toml")
    ap.add_argument("--hours", type=float, default=1.0, help="simulated hours")
    ap.add_argument("--speed", type=float, default=20.0, help="simulated s per wall s")
    ap.add_argument("--interval", type=float, default=1.0, help="sampling interval, wall s")
    ap.add_argument("--out", default="out/daemon_memory")
    args = ap.parse_args()

    exe = Path(args.exe).resolve()
    if not exe.exists():
        sys.exit(f"{exe} not found: build it with `cargo build --release -p trajx-rs`")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    duration = args.hours * 3600.0
    work = Path(tempfile.mkdtemp(prefix="trajx-mem-"))
    text = Path(args.scenario).read_text(encoding="utf-8")
    lines = [
        f"duration_secs = {duration}" if l.startswith("duration_secs") else l
        for l in text.splitlines()
    ]
    scenario = work / "scenario.toml"
    scenario.write_text("\n".join(lines) + "\n", encoding="utf-8")
    site = work / "site.toml"
    rec = work / "rec"
    subprocess.run(
        [exe, "sim", "config", "--scenario", scenario, "--out", site, "--mcap-dir", rec],
        check=True,
    )
    ready = work / "ready.json"
    window = max(0.15, 0.05 * args.speed)
    daemon = subprocess.Popen(
        [exe, "--log", "warn", "run", "--config", site, "--ready-file", ready,
         "--set", f"pipeline.reorder_window_secs={window}"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    t_ready = time.monotonic()
    while not ready.exists():
        if daemon.poll() is not None:
            sys.exit(f"daemon exited early:\n{daemon.stderr.read()}")
        if time.monotonic() - t_ready > 60:
            daemon.kill()
            sys.exit("daemon did not become ready in 60 s")
        time.sleep(0.05)
    samples = []  # (wall s since stream start, simulated s, rss KiB)
    idle_kib = rss_kib(daemon.pid)
    stream = subprocess.Popen(
        [exe, "--log", "warn", "sim", "stream", "--scenario", scenario, "--ready", ready,
         "--speed", str(args.speed)],
    )
    t0 = time.monotonic()
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            w = time.monotonic() - t0
            try:
                samples.append((w, w * args.speed, rss_kib(daemon.pid)))
            except (OSError, RuntimeError):
                return
            stop.wait(args.interval)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    rc = stream.wait()
    stop.set()
    sampler.join()
    wall = time.monotonic() - t0
    daemon.send_signal(signal.SIGTERM)
    stdout, stderr = daemon.communicate(timeout=300)
    if rc != 0 or daemon.returncode != 0:
        sys.exit(f"stream rc {rc}, daemon rc {daemon.returncode}:\n{stderr[-4000:]}")

    with open(out / "daemon_rss.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["wall_secs", "simulated_secs", "rss_kib"])
        for s in samples:
            w.writerow([f"{s[0]:.2f}", f"{s[1]:.1f}", s[2]])
    sim = [(s[1], s[2]) for s in samples if s[1] <= duration]
    half = [p for p in sim if p[0] >= duration / 2]

    def at(frac):
        target = duration * frac
        return min(sim, key=lambda p: abs(p[0] - target))[1] / 1024.0

    summary = {
        "simulated_hours": args.hours,
        "speed": args.speed,
        "wall_secs": round(wall, 1),
        "samples": len(samples),
        "idle_rss_mib": round(idle_kib / 1024.0, 1),
        "rss_mib_at_5pct": round(at(0.05), 1),
        "rss_mib_at_50pct": round(at(0.5), 1),
        "rss_mib_at_end": round(at(1.0), 1),
        "rss_mib_max": round(max(p[1] for p in sim) / 1024.0, 1),
        "second_half_slope_mib_per_hour": round(slope_mib_per_hour(half), 2),
        "recording_bytes": sum(p.stat().st_size for p in rec.glob("*.mcap")),
        "daemon_stdout_tail": stdout.strip().splitlines()[-6:],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print(json.dumps(summary, indent=2))
    for m in range(0, int(duration / 60) + 1, 5):
        p = min(sim, key=lambda q: abs(q[0] - m * 60))
        print(f"simulated min {m:3d}: rss {p[1] / 1024.0:7.1f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
