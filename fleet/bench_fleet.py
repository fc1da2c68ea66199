#!/usr/bin/env python3
"""The fleet job's benchmark (make fleet-bench; not a test): recordings/s and trajectories/s
against the number of Ray worker slots, with one simulated hour per recording, and the split
of the slots' time between replay, export and the rest (Ray's scheduling and worker start-up,
hashing, the task's own Python, idle slots at the end).

    bench_fleet.py --binary target/release/trajx-rs --recordings 4 --duration-secs 3600 \\
        --workers 1 2 --out out/fleet-bench

Ray's overhead is (slots x the job's wall time - replay - export) / (replay + export): the
capacity the job paid for beyond the work itself (scheduling, worker start-up, the tasks' own
Python, slots idle at the end); `+start` adds the local Ray's start-up (slots x its seconds).
Every run starts a fresh local Ray (its start-up is in the wall time and the rates, as for a
user) and re-makes every file (--force). rec/s and traj/s are over the wall time.
"""

import argparse
import json
import os
import sys
import time

import ray

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import make_recordings  # noqa: E402
import replay_fleet  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--binary", required=True)
    ap.add_argument("--recordings", type=int, default=4)
    ap.add_argument("--duration-secs", type=float, default=3600.0)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", default="out/fleet-bench")
    a = ap.parse_args()
    binary = os.path.abspath(a.binary)
    rec_dir = os.path.join(a.out, "recordings")
    t = time.perf_counter()
    with make_recordings.ThreadPoolExecutor(2) as ex:
        recs = list(
            ex.map(
                lambda k: make_recordings.record(binary, rec_dir, k, ["site-a", "site-b"][k % 2], a.duration_secs),
                range(a.recordings),
            )
        )
    print(f"{len(recs)} recordings of {a.duration_secs:.0f} s simulated in {time.perf_counter() - t:.1f} s", flush=True)
    rows = []
    for w in a.workers:
        t0 = time.perf_counter()
        ray.init(num_cpus=w, include_dashboard=False, log_to_driver=False)
        init_secs = time.perf_counter() - t0
        try:
            args = replay_fleet.parser().parse_args(
                [rec_dir, "--out", os.path.join(a.out, f"dataset-{w}"), "--binary", binary, "--force"]
            )
            s = replay_fleet.run(args)
        finally:
            ray.shutdown()
        wall = s["wall_secs"] + init_secs
        work = s["replay_secs"] + s["export_secs"]
        overhead = w * s["wall_secs"] - work
        rows.append(
            {
                "workers": w,
                "wall_secs": wall,
                "ray_init_secs": init_secs,
                "recordings_per_sec": s["done"] / wall,
                "trajectories_per_sec": s["trajectories"] / wall,
                "replay_secs": s["replay_secs"],
                "export_secs": s["export_secs"],
                "overhead_secs": overhead,
                "overhead_pct": 100.0 * overhead / work if work > 0 else float("nan"),
                "overhead_with_start_pct": 100.0 * (overhead + w * init_secs) / work if work > 0 else float("nan"),
                "trajectories": s["trajectories"],
                "failed": s["failed"],
            }
        )
    print()
    print(f"{len(recs)} recordings x {a.duration_secs:.0f} s simulated, {os.cpu_count()} CPUs")
    print(
        f"{'workers':>7} {'wall s':>8} {'Ray start s':>11} {'rec/s':>7} {'traj/s':>8} {'replay s':>9} "
        f"{'export s':>9} {'overhead s':>10} {'overhead':>9} {'+start':>7}"
    )
    for r in rows:
        print(
            f"{r['workers']:>7} {r['wall_secs']:>8.1f} {r['ray_init_secs']:>11.1f} {r['recordings_per_sec']:>7.3f} "
            f"{r['trajectories_per_sec']:>8.1f} {r['replay_secs']:>9.1f} {r['export_secs']:>9.1f} "
            f"{r['overhead_secs']:>10.1f} {r['overhead_pct']:>8.1f}% {r['overhead_with_start_pct']:>6.1f}%"
        )
    with open(os.path.join(a.out, "bench.json"), "w") as f:
        json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
