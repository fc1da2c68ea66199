#!/usr/bin/env python3
"""The fleet job's tests (make fleet-test), on one local Ray instance with two worker slots:

1. 8 simulated recordings (two sites, different seeds) through the job give the same bytes,
   file for file, as `trajx-rs replay` + `export --format parquet` run one after another
   without Ray.
2. A worker process killed by its pid mid-job costs a retry (two attempts of that
   recording), not a lost or duplicated recording: the dataset equals the clean run's. The
   fault is the test's alone: the job runs a shim in place of the binary (`write_shim`),
   whose first `replay` hands its worker's pid to the test and hangs; the production driver
   has no fault hook.
3. A second run with the same parameters does no work (no file rewritten); a changed `--set`
   re-makes every file and the recordings table holds the new parameters.
4. A recording the binary cannot read is reported as failed with its error, after its
   retries, while the others are done.

usage: test_fleet.py --binary target/debug/trajx-rs [--work DIR]
"""

import argparse
import glob
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading

import duckdb
import ray

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import make_recordings  # noqa: E402
import replay_fleet  # noqa: E402

SET = ["tracker.keep_alive_secs=1.5"]
SET_CHANGED = ["tracker.keep_alive_secs=1.5", "finalise.trim_fraction=0.2"]


def files_of(dataset):
    """Relative path -> bytes of every file under the dataset (the summary is not one)."""
    out = {}
    for f in glob.glob(os.path.join(dataset, "**", "*"), recursive=True):
        if os.path.isfile(f) and os.path.basename(f) != replay_fleet.SUMMARY_NAME:
            out[os.path.relpath(f, dataset)] = open(f, "rb").read()
    hidden = [f for f in glob.glob(os.path.join(dataset, "**", ".*"), recursive=True)]
    assert not hidden, f"temporary files left: {hidden}"
    return out


SHIM = """#!{python} -S
# test_fleet.py's shim in place of trajx-rs: the job's first `replay`, over all worker
# processes, writes its recording id to {fault}/hung, hands the pid of the worker process
# that started it (its parent) to the test through {fault}/pid.fifo and hangs, so the test's
# kill lands mid-task (the worker's PR_SET_PDEATHSIG then ends the shim too); every other
# call, the retry included, is the binary itself.
import os, signal, sys

args = sys.argv[1:]
if "replay" in args:
    try:
        fd = os.open({hung!r}, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        fd = None
    if fd is not None:
        recording = args[args.index("replay") + 1]
        os.write(fd, os.path.splitext(os.path.basename(recording))[0].encode())
        os.close(fd)
        with open({fifo!r}, "w") as f:
            f.write(f"{{os.getppid()}}\\n")
        while True:
            signal.pause()
os.execv({binary!r}, [{binary!r}, *args])
"""


def write_shim(fault, binary):
    """The hang-once shim around `binary` (see SHIM) in the folder `fault`, with its FIFO;
    returns the shim's path."""
    os.makedirs(fault)
    fifo = os.path.join(fault, "pid.fifo")
    os.mkfifo(fifo)
    shim = os.path.join(fault, "trajx-rs-hang-once")
    with open(shim, "w") as f:
        f.write(SHIM.format(python=sys.executable, fault=fault, hung=os.path.join(fault, "hung"), fifo=fifo, binary=binary))
    os.chmod(shim, 0o755)
    return shim


def job(recordings, dataset, binary, parameters=SET, **kw):
    argv = [*recordings, "--out", dataset, "--binary", binary]
    for p in parameters:
        argv += ["--set", p]
    for k, v in kw.items():
        argv += [f"--{k.replace('_', '-')}", v]
    return replay_fleet.run(replay_fleet.parser().parse_args(argv))


def serial(recordings, dataset, binary, parameters=SET):
    """The same work one recording after another, without Ray."""
    for r in recordings:
        scratch = tempfile.mkdtemp()
        cmd = [binary, "--log", "warn", "replay", r, "--out", scratch]
        for p in parameters:
            cmd += ["--set", p]
        subprocess.run(cmd, check=True, capture_output=True)
        (mcap,) = glob.glob(os.path.join(scratch, "*.mcap"))
        subprocess.run(
            [binary, "--log", "warn", "export", "--format", "parquet", mcap, "--out", dataset],
            check=True,
            capture_output=True,
        )
        shutil.rmtree(scratch)


def check(cond, what):
    if not cond:
        raise AssertionError(what)
    print(f"ok: {what}", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--binary", required=True)
    ap.add_argument("--work")
    a = ap.parse_args()
    binary = os.path.abspath(a.binary)
    work = os.path.abspath(a.work) if a.work else tempfile.mkdtemp(prefix="trajx-fleet-test-")
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    rec_dir = os.path.join(work, "recordings")
    sites = "site-a,site-b"
    recs = []
    with make_recordings.ThreadPoolExecutor(2) as ex:
        recs = list(ex.map(lambda k: make_recordings.record(binary, rec_dir, k, sites.split(",")[k % 2], 20.0), range(8)))
    print(f"{len(recs)} recordings in {rec_dir}", flush=True)

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        # 1. Ray (two worker slots) against one after another without Ray
        clean = os.path.join(work, "clean")
        s = job([rec_dir], clean, binary)
        check(s["done"] == 8 and not s["failed"], f"8 recordings done on Ray: {s['done']}, failed {s['failed']}")
        check(len({r["pid"] for r in s["per_recording"]}) == 2, "two worker processes shared the work")
        base = os.path.join(work, "serial")
        serial(recs, base, binary)
        a_files, b_files = files_of(clean), files_of(base)
        check(len(a_files) == 24, f"3 tables x 8 recordings: {len(a_files)} files")
        check(a_files == b_files, "Ray's Parquet files equal the serial run's, byte for byte")
        sites_seen = {p.split(os.sep)[1] for p in a_files}
        check(sites_seen == {"site=site-a", "site=site-b"}, f"two site partitions: {sorted(sites_seen)}")

        # 2. a worker killed by its pid mid-job
        killed = os.path.join(work, "killed")
        fault = os.path.join(work, "fault")
        shim = write_shim(fault, binary)
        fifo = os.path.join(fault, "pid.fifo")
        victim = {}

        def kill_when_told():
            with open(fifo) as f:  # blocks until the hanging task writes its pid
                pid = int(f.read().strip())
            victim["pid"] = pid
            os.kill(pid, signal.SIGKILL)

        t = threading.Thread(target=kill_when_told, daemon=True)
        t.start()
        s = job([rec_dir], killed, shim, work_dir=os.path.join(work, "attempts-killed"))
        t.join()
        hung = open(os.path.join(fault, "hung")).read()
        check("pid" in victim and victim["pid"] != os.getpid(), f"worker {victim.get('pid')} running {hung} was killed")
        check(victim["pid"] not in {r["pid"] for r in s["per_recording"]}, "the killed worker finished nothing")
        check(s["done"] == 8 and not s["failed"], f"all 8 done after the kill: {s['done']}, failed {s['failed']}")
        attempts = s["attempts"]
        check(attempts[hung] == 2 and all(n == 1 for r, n in attempts.items() if r != hung),
              f"one retry for {hung}, one attempt for the others: {attempts}")
        check(files_of(killed) == a_files, "the dataset after the kill equals the clean run's")

        # 3. up-to-date recordings are skipped; a changed --set re-makes everything
        stat = {p: os.stat(os.path.join(clean, p)).st_mtime_ns for p in a_files}
        s = job([rec_dir], clean, binary)
        check(s["done"] == 0 and s["skipped"] == 8, f"second run does no work: done {s['done']}, skipped {s['skipped']}")
        check(stat == {p: os.stat(os.path.join(clean, p)).st_mtime_ns for p in a_files}, "no file rewritten")
        s = job([rec_dir], clean, binary, parameters=SET_CHANGED)
        check(s["done"] == 8 and s["skipped"] == 0, f"changed --set re-makes all 8: done {s['done']}")
        changed = files_of(clean)
        check(changed.keys() == a_files.keys(), "the same 24 files, replaced in place")
        check(all(changed[p] != a_files[p] for p in changed if p.startswith("recordings")), "every recordings file re-made")
        params = duckdb.sql(
            f"SELECT DISTINCT parameters FROM read_parquet('{clean}/recordings/*/*/*.parquet', hive_partitioning = true)"
        ).fetchall()
        check(params == [(SET_CHANGED,)], f"the recordings table holds the new parameters: {params}")

        # 4. a recording that cannot be read fails, with its error, after its retries
        bad_dir = os.path.join(work, "bad")
        os.makedirs(bad_dir)
        bad = os.path.join(bad_dir, "broken.mcap")
        with open(bad, "wb") as f:
            f.write(b"not an mcap file")
        s = job([bad, recs[0]], os.path.join(work, "with-bad"), binary, max_retries="1", work_dir=os.path.join(work, "attempts-bad"))
        check(s["done"] == 1 and len(s["failed"]) == 1 and s["failed"][0]["recording"] == "broken",
              f"the broken recording failed, the other is done: {s['failed']}")
        check("replay" in s["failed"][0]["error"], f"its error is reported: {s['failed'][0]['error']}")
        check(s["attempts"]["broken"] == 2, f"it was retried once: {s['attempts']}")
    finally:
        ray.shutdown()
    shutil.rmtree(work, ignore_errors=True)
    print("fleet tests passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
