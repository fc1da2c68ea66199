#!/usr/bin/env python3
"""What a live run of the simulated site recorded, for scripts/findings_on_old.sh (issue 22).

    findings_recording.py --truth truth.json [--stderr daemon.stderr] FILE.mcap...

Reads the recording(s) with PyPI `mcap` (the consumer the tests use) and prints:
- the raw frames recorded per channel, the trajectories, and how many of the scene's vehicles
  that crossed the view (x from below 40 m to above 130 m or back, as the daemon's clock and
  loopback tests define it) one trajectory follows within 2 m over more than 90 % of their
  samples in 40..130 m (`followed once`);
- every `/diagnostics` report's status per sensor, seconds after the first report;
- from the daemon's stderr (`--stderr`), the last health line's `late=` (frames the ordering
  window dropped) and the frames received per sensor from the diagnostics counters.
"""

import argparse
import bisect
import json
import re
import sys

from mcap.reader import make_reader


def interpolate(points, t):
    ts = [p["t"] for p in points]
    i = bisect.bisect_left(ts, t)
    if i < len(ts) and ts[i] == t:
        return points[i]["position_m"]
    if i == 0 or i == len(ts):
        return None
    a, b = points[i - 1], points[i]
    w = (t - a["t"]) / (b["t"] - a["t"])
    return [a["position_m"][k] + w * (b["position_m"][k] - a["position_m"][k]) for k in (0, 1)]


def cover(points, vehicle):
    zone = [s for s in vehicle["samples"] if 40.0 <= s["position_m"][0] <= 130.0]
    near = 0
    for s in zone:
        p = interpolate(points, s["t"])
        if p is not None and ((p[0] - s["position_m"][0]) ** 2 + (p[1] - s["position_m"][1]) ** 2) ** 0.5 < 2.0:
            near += 1
    return near / max(len(zone), 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--truth", required=True)
    ap.add_argument("--stderr")
    ap.add_argument("recordings", nargs="+")
    a = ap.parse_args()

    raw = {"/camera/detections": 0, "/radar/objects": 0}
    trajectories = []
    diagnostics = []
    for path in a.recordings:
        with open(path, "rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                if channel.topic in raw:
                    raw[channel.topic] += 1
                elif channel.topic == "/trajectories":
                    trajectories.append(json.loads(message.data)["trajectory"]["points"])
                elif channel.topic == "/diagnostics":
                    diagnostics.append(json.loads(message.data))
    with open(a.truth) as f:
        truth = json.load(f)
    crossed = [
        v
        for v in truth
        if any(s["position_m"][0] < 40.0 for s in v["samples"])
        and any(s["position_m"][0] > 130.0 for s in v["samples"])
    ]
    once = none = split = part = 0
    for v in crossed:
        covering = [c for c in (cover(tr, v) for tr in trajectories) if c > 0.1]
        if not covering:
            none += 1
        elif len(covering) > 1:
            split += 1
        elif covering[0] > 0.9:
            once += 1
        else:
            part += 1
    long = sum((tr[-1]["t"] - tr[0]["t"]) * 1e-9 > 5.0 for tr in trajectories if tr)
    print(
        f"  recorded: camera frames {raw['/camera/detections']}, radar lists {raw['/radar/objects']}, "
        f"trajectories {len(trajectories)} ({long} over 5 s); of {len(crossed)} vehicles that crossed the view "
        f"{once} followed once (one trajectory within 2 m over > 90 %), {split} by several, "
        f"{part} only in part, {none} by none"
    )
    # seconds after the first report (the old daemon stamps its reports with the wall clock,
    # today's in the data's time base)
    statuses = {}
    for d in diagnostics:
        for s in d["sensors"]:
            secs = (d["t"] - diagnostics[0]["t"]) * 1e-9
            statuses.setdefault(s["sensor"], []).append(f"+{secs:.0f}s:{s['status']}")
    for sensor, line in sorted(statuses.items()):
        print(f"  /diagnostics sensor {sensor}: {' '.join(line)}")
    if diagnostics:
        c = diagnostics[-1]["counters"]
        got = {k: v for k, v in c.items() if re.fullmatch(r"sensor\.\d+\.(received|clock_refused)", k)}
        print("  last /diagnostics counters: " + " ".join(f"{k}={v}" for k, v in sorted(got.items())))
    if a.stderr:
        with open(a.stderr, errors="replace") as f:
            health = [line for line in f if " health " in line]
        late_by = {}
        with open(a.stderr, errors="replace") as f:
            for m in re.finditer(r"late record dropped .*?sensor=sensor#(\d+)", f.read()):
                late_by[m.group(1)] = late_by.get(m.group(1), 0) + 1
        if late_by:
            print("  'late record dropped' warnings by sensor: " + " ".join(f"{k}: {v}" for k, v in sorted(late_by.items())))
        if health:
            late = re.search(r"late=(\d+)", health[-1])
            received = sum(
                v for k, v in (diagnostics[-1]["counters"] if diagnostics else {}).items()
                if re.fullmatch(r"sensor\.\d+\.received", k)
            )
            if late:
                n = int(late.group(1))
                share = f" ({100 * n / received:.0f} % of {received} received)" if received else ""
                print(f"  last health line: late={n}{share}")


if __name__ == "__main__":
    sys.exit(main())
