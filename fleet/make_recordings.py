#!/usr/bin/env python3
"""Simulated fleet recordings: N raw recordings of the OpenDRIVE highway-merge scene
(fixtures/scenarios/merge_xodr.toml) from alternating sites, each with its own seed and start
time, recorded by `trajx-rs sim record --site-id` (raw channels only, as a daemon records
them; `replay` makes the trajectories).

    make_recordings.py OUT --count 8 --sites site-a,site-b --duration-secs 30 --binary trajx-rs

writes OUT/<site>-<k>/<site>-<k>.mcap (and the simulator's side files beside each).
Recording k: seed 1000 + k, start 2026-06-15 06:00 UTC + k // 2 days + 3 h * (k % 4).
"""

import argparse
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENARIO = os.path.join(ROOT, "fixtures", "scenarios", "merge_xodr.toml")
START_UNIX_SECS = 1781503200  # 2026-06-15 06:00:00 UTC


def scenario_text(name, seed, start, duration):
    s = open(SCENARIO).read()
    xodr = os.path.join(ROOT, "fixtures", "sim", "highway_merge.xodr")
    for pat, rep in [
        (r'^name = ".*"$', f'name = "{name}"'),
        (r"^seed = \d+$", f"seed = {seed}"),
        (r"^duration_secs = [\d.]+$", f"duration_secs = {duration:.1f}\nstart_unix_secs = {start}"),
        (r'^path = "\.\./sim/highway_merge\.xodr"$', f'path = "{xodr}"'),
    ]:
        s, n = re.subn(pat, rep, s, count=1, flags=re.M)
        if n != 1:
            raise SystemExit(f"{SCENARIO}: no line matches {pat}")
    return s


def record(binary, out, k, site, duration):
    name = f"{site}-{k:02d}"
    folder = os.path.join(out, name)
    os.makedirs(folder, exist_ok=True)
    scen = os.path.join(out, "scenarios", name + ".toml")
    os.makedirs(os.path.dirname(scen), exist_ok=True)
    start = START_UNIX_SECS + (k // 2) * 86400 + 3 * 3600 * (k % 4)
    with open(scen, "w") as f:
        f.write(scenario_text(name, 1000 + k, start, duration))
    p = subprocess.run(
        [binary, "--log", "warn", "sim", "record", "--scenario", scen, "--out", folder, "--site-id", site],
        capture_output=True,
        text=True,
    )
    if p.returncode != 0:
        raise RuntimeError(f"sim record {name}: {p.stderr.strip()}")
    return os.path.join(folder, name + ".mcap")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("--count", type=int, default=8)
    ap.add_argument("--sites", default="site-a,site-b")
    ap.add_argument("--duration-secs", type=float, default=30.0)
    ap.add_argument("--binary", default=os.environ.get("TRAJX_RS", "trajx-rs"))
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    sites = a.sites.split(",")
    with ThreadPoolExecutor(a.jobs) as ex:
        files = list(
            ex.map(lambda k: record(a.binary, a.out, k, sites[k % len(sites)], a.duration_secs), range(a.count))
        )
    for f in files:
        print(f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
