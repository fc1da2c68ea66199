#!/usr/bin/env python3
"""Re-process a fleet's recordings on Ray: `trajx-rs replay` and the Parquet export per recording.

Each recording is one Ray task that runs the `trajx-rs` binary twice (no Python
re-implementation of anything):

    trajx-rs replay <recording> --set ... --out <scratch>
    trajx-rs export --format parquet <scratch>/<replay>.mcap --out <dataset>

The replay records which raw recording it re-processed (file names, SHA-256) and with which
overrides in its MCAP metadata; the export writes them into the dataset's `recordings` table
and into every file's metadata (`trajx.recording`). The dataset is the trajx-dataset layout:
`<dataset>/<table>/site=<id>/date=<YYYY-MM-DD>/<recording>.parquet`, each file written to a
temporary name and renamed, so a killed task never leaves half a file, and a task that runs
twice (a retry after a lost worker) writes the same bytes again.

- A recording whose `recordings` file already holds the same input SHA-256 and the same
  `--set` list (and whose other two files exist) is skipped: a second run does no work, a
  changed `--set` re-makes every file.
- A task that fails (the binary exits non-zero, or its worker process dies) is retried
  (`--max-retries`, Ray's task retries); a recording still failing is reported with its error
  and the others go on.
- Progress: one line per finished recording. Summary (stdout, and JSON in `<out>/_fleet_summary.json` or `--summary`): done,
  skipped, failed with their errors, trajectories, samples, wall time, recordings/s,
  trajectories/s, and the time split (replay, export, and the rest: Ray's scheduling, start-up
  and idle slots).

Local machine (starts a local Ray instance with `--num-cpus` worker slots):

    python fleet/replay_fleet.py recordings/ --out dataset/ --set tracker.keep_alive_secs=1.5

A real cluster: start Ray on the head node and join the workers, every node with the same
`trajx-rs` binary at the same path (or on PATH) and the same Python environment
(fleet/requirements.txt):

    head$    ray start --head --port=6379
    worker$  ray start --address=<head-ip>:6379
    head$    python fleet/replay_fleet.py /shared/recordings --out /shared/dataset \\
                 --address auto --binary /opt/trajx/bin/trajx-rs

Recordings and dataset must be paths every node sees (a shared file system, or object storage
mounted as one, e.g. s3fs / gcsfuse / a CSI volume: `--out /mnt/s3/bucket/dataset`). The
readers then query the dataset where it lies, e.g. DuckDB
`read_parquet('s3://bucket/dataset/samples/*/*/*.parquet', hive_partitioning = true)` with
its httpfs extension, polars `scan_parquet('s3://...')`, Spark
`spark.read.parquet('s3a://bucket/dataset/samples')`. The driver hashes the inputs for the
up-to-date check, so it needs to read them too.
"""

import argparse
import ctypes
import glob
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid

import pyarrow.parquet as pq
import ray

TABLES = ("trajectories", "samples", "recordings")
# the last run's summary, beside the tables (a leading `_`: dataset readers skip it)
SUMMARY_NAME = "_fleet_summary.json"
PR_SET_PDEATHSIG = 1


def sha256_file(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def find_recordings(inputs):
    """MCAP files named directly, or found under folders (sorted, hidden names skipped)."""
    out = []
    for p in inputs:
        if os.path.isdir(p):
            found = sorted(glob.glob(os.path.join(p, "**", "*.mcap"), recursive=True))
            out.extend(f for f in found if not any(part.startswith(".") for part in f.split(os.sep)))
        else:
            out.append(p)
    seen = set()
    unique = []
    for p in out:
        a = os.path.abspath(p)
        if a not in seen:
            seen.add(a)
            unique.append(a)
    return unique


def recording_id(path):
    return os.path.splitext(os.path.basename(path))[0]


def stamps(dataset, rid):
    """The `trajx.recording` stamps of a recording's existing `recordings` files."""
    out = []
    for f in glob.glob(os.path.join(dataset, "recordings", "site=*", "date=*", rid + ".parquet")):
        try:
            md = pq.read_metadata(f).metadata or {}
            s = json.loads(md[b"trajx.recording"].decode())
        except (OSError, KeyError, ValueError) as e:  # unreadable: re-make it
            print(f"note: {f}: {e}; re-making it", file=sys.stderr)
            continue
        out.append((f, s))
    return out


def up_to_date(dataset, rid, sha, parameters):
    for f, s in stamps(dataset, rid):
        if s.get("source_sha256") != sha or s.get("parameters") != parameters:
            continue
        part = os.path.relpath(os.path.dirname(f), os.path.join(dataset, "recordings"))
        if all(os.path.exists(os.path.join(dataset, t, part, rid + ".parquet")) for t in TABLES):
            return True
    return False


def _child_setup():
    """The child's set-up after fork: SIGKILL when the worker process that started it dies
    (Linux `prctl(PR_SET_PDEATHSIG)`), so a killed worker leaves no replay running. libc is
    loaded here, before the fork; the child only calls into it."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:
        return None
    return lambda: libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def _run(cmd, what, child_setup):
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=child_setup)
    secs = time.perf_counter() - t
    if p.returncode != 0:
        tail = (p.stderr or p.stdout).strip().splitlines()[-5:]
        raise RuntimeError(f"trajx-rs {what} exited with {p.returncode}: " + " | ".join(tail))
    return p.stdout, secs


def process_recording(path, parameters, dataset, binary, work_dir):
    """One recording: replay with the overrides, then the Parquet export; returns timings and
    counts. Raises on failure (Ray retries the task)."""
    t0 = time.perf_counter()
    rid = recording_id(path)
    if work_dir:
        attempts = os.path.join(work_dir, "attempts", rid)
        os.makedirs(attempts, exist_ok=True)
        open(os.path.join(attempts, f"{os.getpid()}-{uuid.uuid4().hex}"), "w").close()
    scratch = tempfile.mkdtemp(prefix=f"trajx-fleet-{rid}-")
    try:
        cmd = [binary, "--log", "warn", "replay", path, "--out", scratch]
        for kv in parameters:
            cmd += ["--set", kv]
        child_setup = _child_setup()
        out, replay_secs = _run(cmd, "replay", child_setup)
        m = re.search(r"^(\d+) trajectories$", out, re.M)
        trajectories = int(m.group(1)) if m else None
        replayed = sorted(glob.glob(os.path.join(scratch, "*.mcap")))
        if len(replayed) != 1:
            raise RuntimeError(f"replay of {path} wrote {len(replayed)} files, expected one")
        out, export_secs = _run(
            [binary, "--log", "warn", "export", "--format", "parquet", replayed[0], "--out", dataset],
            "export",
            child_setup,
        )
        m = re.search(r"(\d+) samples", out)
        samples = int(m.group(1)) if m else None
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return {
        "recording": rid,
        "path": path,
        "trajectories": trajectories,
        "samples": samples,
        "replay_secs": replay_secs,
        "export_secs": export_secs,
        "task_secs": time.perf_counter() - t0,
        "pid": os.getpid(),
        "node": os.uname().nodename,
    }


def attempts_of(work_dir):
    out = {}
    for d in glob.glob(os.path.join(work_dir, "attempts", "*")):
        out[os.path.basename(d)] = len(os.listdir(d))
    return out


def run(args):
    """The fleet job on an initialised Ray; returns the summary."""
    t_start = time.perf_counter()
    binary = os.path.abspath(args.binary) if os.sep in args.binary else (shutil.which(args.binary) or args.binary)
    dataset = os.path.abspath(args.out)
    os.makedirs(dataset, exist_ok=True)
    work_dir = os.path.abspath(args.work_dir) if args.work_dir else None
    recordings = find_recordings(args.recordings)
    ids = [recording_id(p) for p in recordings]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise SystemExit(f"recordings with the same file name would share dataset files: {dup}")
    parameters = list(args.set or [])
    todo, skipped = [], []
    for p in recordings:
        if not args.force and up_to_date(dataset, recording_id(p), sha256_file(p), parameters):
            skipped.append(recording_id(p))
        else:
            todo.append(p)
    print(f"{len(recordings)} recordings: {len(todo)} to process, {len(skipped)} up to date", flush=True)
    if __name__ != "__main__":
        # imported (by a test or another driver): ship the task's code by value, so workers
        # need not import this file
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    task = ray.remote(num_cpus=1)(process_recording).options(
        max_retries=args.max_retries, retry_exceptions=True
    )
    pending = {
        task.remote(p, parameters, dataset, binary, work_dir): p for p in todo
    }
    done, failed = [], []
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        ref = ready[0]
        p = pending.pop(ref)
        n = len(done) + len(failed) + 1
        try:
            r = ray.get(ref)
            done.append(r)
            print(
                f"[{n}/{len(todo)}] {r['recording']}: {r['trajectories']} trajectories, "
                f"{r['samples']} samples (replay {r['replay_secs']:.2f} s, export {r['export_secs']:.2f} s)",
                flush=True,
            )
        except (ray.exceptions.RayError, RuntimeError) as e:
            msg = str(e).strip().splitlines()
            msg = next((line for line in reversed(msg) if line.strip()), repr(e))
            failed.append({"recording": recording_id(p), "error": msg})
            print(f"[{n}/{len(todo)}] {recording_id(p)}: FAILED: {msg}", flush=True)
    wall = time.perf_counter() - t_start
    replay = sum(r["replay_secs"] for r in done)
    export = sum(r["export_secs"] for r in done)
    tasks = sum(r["task_secs"] for r in done)
    slots = int(ray.cluster_resources().get("CPU", 1))
    trajectories = sum(r["trajectories"] or 0 for r in done)
    summary = {
        "recordings": len(recordings),
        "done": len(done),
        "skipped": len(skipped),
        "failed": failed,
        "trajectories": trajectories,
        "samples": sum(r["samples"] or 0 for r in done),
        "parameters": parameters,
        "wall_secs": wall,
        "recordings_per_sec": len(done) / wall if wall > 0 else 0.0,
        "trajectories_per_sec": trajectories / wall if wall > 0 else 0.0,
        "worker_slots": slots,
        "replay_secs": replay,
        "export_secs": export,
        "task_other_secs": tasks - replay - export,
        # the slots' time not spent in a task: scheduling, worker start-up, idle slots at the end
        "ray_overhead_secs": max(0.0, wall * min(slots, max(len(todo), 1)) - tasks),
        "per_recording": sorted(done, key=lambda r: r["recording"]),
        "skipped_recordings": skipped,
    }
    if work_dir:
        summary["attempts"] = attempts_of(work_dir)
    print(
        f"done {summary['done']}, skipped {summary['skipped']}, failed {len(failed)}; "
        f"{trajectories} trajectories in {wall:.1f} s ({summary['recordings_per_sec']:.2f} recordings/s, "
        f"{summary['trajectories_per_sec']:.1f} trajectories/s); replay {replay:.1f} s, export {export:.1f} s, "
        f"Ray and the rest {summary['ray_overhead_secs'] + summary['task_other_secs']:.1f} s over {slots} slot(s)",
        flush=True,
    )
    path = args.summary or os.path.join(dataset, SUMMARY_NAME)
    with open(path + ".tmp", "w") as f:
        json.dump(summary, f, indent=1)
    os.replace(path + ".tmp", path)
    return summary


def parser():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("recordings", nargs="+", help="MCAP recordings, or folders searched for *.mcap")
    ap.add_argument("--out", required=True, help="the dataset's root folder")
    ap.add_argument("--set", action="append", metavar="KEY=VALUE", help="configuration override for the replay (repeatable)")
    ap.add_argument("--binary", default=os.environ.get("TRAJX_RS", "trajx-rs"), help="the trajx-rs binary on every node (default: $TRAJX_RS or trajx-rs on PATH)")
    ap.add_argument("--address", help="Ray cluster address (`auto`, `<head-ip>:6379`, `ray://...`); default: start a local Ray")
    ap.add_argument("--num-cpus", type=int, help="worker slots of the local Ray (default: the CPUs)")
    ap.add_argument("--max-retries", type=int, default=3, help="retries of a failed task (default 3)")
    ap.add_argument("--force", action="store_true", help="re-make recordings that are up to date")
    ap.add_argument("--summary", help=f"write the summary here (JSON; default <out>/{SUMMARY_NAME})")
    ap.add_argument("--work-dir", help="shared folder for per-attempt markers (the summary then counts attempts)")
    return ap


def main(argv=None):
    args = parser().parse_args(argv)
    if args.address:
        ray.init(address=args.address, log_to_driver=False)
    else:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        summary = run(args)
    finally:
        ray.shutdown()
    return 1 if summary["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
