#!/usr/bin/env python3
"""Independent check of a trajx-rs Parquet dataset with pyarrow, polars and DuckDB.

Reads the dataset under ROOT (tables trajectories, samples, recordings in Hive partitions
site=/date=) with all three libraries, and compares it with what the MCAP recordings hold
(read with the PyPI `mcap` reader) and what `trajx-rs export` wrote as CSV:

- the three readers agree on every table's rows and on the partition columns;
- every file's key-value metadata names its table, its columns (with units and
  descriptions, also as Arrow field metadata) and the recording stamp;
- DuckDB's counts (trajectories, samples, per track) equal the MCAP's /trajectories
  messages, and every sample's values (time, Setup / Map / WGS84 position, velocity,
  heading, covariance, provenance, sensors, road / lane / s / t) equal the MCAP's, bit
  for bit;
- every sample equals its row of the per-sample CSV (samples.csv) bit for bit;
- the highD neighbour columns (dhw, thw, ttc, preceding / following / side ids) equal an
  independent computation from the samples table by highD's definitions at each sample's
  own time (the other vehicles interpolated to it, none extrapolated; `neighbours_oracle`),
  and, at the samples that fall on a highD frame's time, the highD-style tracks.csv
  (highD's 0 = none is null here);
- the trajectories' class votes equal the MCAP's;
- the recordings row names the site, the source files and their SHA-256 (hashlib).

usage: check_dataset.py ROOT --mcap A.mcap [B.mcap ...] --csv DIR [--site-id ID]
                        [--source RAW.mcap ...] [--parameters K=V ...]
Prints a JSON summary; exit status 1 on any difference.
"""

import argparse
import csv
import glob
import hashlib
import json
import math
import os
import sys

import duckdb
import polars as pl
import pyarrow.dataset as ds
import pyarrow.parquet as pq
from mcap.reader import make_reader

TABLES = ["trajectories", "samples", "recordings"]
errors = []


def fail(msg):
    if len(errors) < 40:
        errors.append(msg)


def same(a, b):
    """Equal floats bit for bit (NaN never occurs); None equals None."""
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, float) or isinstance(b, float):
        return float(a) == float(b) and math.copysign(1, float(a)) == math.copysign(1, float(b))
    return a == b


def mcap_records(paths):
    """(track_id, t_ns) -> (record, index) and per-track sample counts, from /trajectories."""
    by_key, per_track, site = {}, {}, {}
    for p in paths:
        with open(p, "rb") as f:
            reader = make_reader(f)
            for m in reader.iter_metadata():
                if m.name == "site":
                    site = dict(m.metadata)
            for _, channel, message in reader.iter_messages(topics=["/trajectories"]):
                rec = json.loads(message.data)
                tr = rec["trajectory"]
                per_track[tr["track_id"]] = len(tr["points"])
                for i, pt in enumerate(tr["points"]):
                    by_key[(tr["track_id"], pt["t"])] = (rec, i)
    return by_key, per_track, site


def check_readers(root):
    counts = {}
    for t in TABLES:
        a = ds.dataset(os.path.join(root, t), format="parquet", partitioning="hive").to_table()
        p = pl.scan_parquet(os.path.join(root, t, "**", "*.parquet"), hive_partitioning=True).collect()
        d = duckdb.sql(
            f"SELECT count(*) FROM read_parquet('{root}/{t}/*/*/*.parquet', hive_partitioning = true)"
        ).fetchall()[0][0]
        if not (a.num_rows == p.height == d):
            fail(f"{t}: pyarrow {a.num_rows}, polars {p.height}, duckdb {d} rows")
        for col in ("site", "date"):
            if col not in a.column_names or col not in p.columns:
                fail(f"{t}: partition column {col} missing")
        if a.num_rows:
            pa_sites = sorted(set(a.column("site").to_pylist()))
            pl_sites = sorted(set(p["site"].cast(pl.String).to_list()))
            if pa_sites != pl_sites:
                fail(f"{t}: partition sites pyarrow {pa_sites}, polars {pl_sites}")
        counts[t] = d
        for f in glob.glob(os.path.join(root, t, "*", "*", "*.parquet")):
            md = pq.read_metadata(f).metadata
            kv = {k.decode(): v.decode() for k, v in md.items()}
            if kv.get("trajx.dataset.table") != t:
                fail(f"{f}: table metadata {kv.get('trajx.dataset.table')}")
            cols = json.loads(kv["trajx.dataset.columns"])
            schema = pq.read_schema(f)
            if [c["name"] for c in cols] != schema.names:
                fail(f"{f}: metadata columns differ from the file's")
            for field in schema:
                if not (field.metadata or {}).get(b"description"):
                    fail(f"{f}: field {field.name} without a description")
            json.loads(kv["trajx.recording"])
    return counts


def check_against_mcap(root, mcaps):
    by_key, per_track, site = mcap_records(mcaps)
    con = duckdb.connect()
    con.execute(
        f"CREATE VIEW samples AS SELECT * FROM read_parquet('{root}/samples/*/*/*.parquet', hive_partitioning = true)"
    )
    con.execute(
        f"CREATE VIEW trajectories AS SELECT * FROM read_parquet('{root}/trajectories/*/*/*.parquet', hive_partitioning = true)"
    )
    n_traj = con.execute("SELECT count(*) FROM trajectories").fetchone()[0]
    if n_traj != len(per_track):
        fail(f"trajectories: duckdb {n_traj}, mcap {len(per_track)}")
    for tid, n in con.execute("SELECT track_id, num_samples FROM trajectories").fetchall():
        if per_track.get(tid) != n:
            fail(f"track {tid}: num_samples {n}, mcap {per_track.get(tid)}")
    votes = {}
    for rec, _ in by_key.values():
        tr = rec["trajectory"]
        votes[tr["track_id"]] = (tr["class"], tr["class_votes"])
    classes = ["car", "bus", "truck", "motorcycle", "unknown"]
    for row in con.execute(
        "SELECT track_id, class, class_vote_share, "
        + ", ".join(f"class_votes_{c}" for c in classes)
        + " FROM trajectories"
    ).fetchall():
        cls, v = votes.get(row[0], (None, {}))
        total = sum(v.get(c, 0.0) for c in classes)
        want = [cls, v[cls] / total if total > 0 else None, *(v.get(c) for c in classes)]
        for k, (a, b) in enumerate(zip(row[1:], want)):
            ok = same(a, b) if k != 1 or a is None or b is None else abs(a - b) <= 1e-12
            if not ok:
                fail(f"track {row[0]} class / votes column {k}: parquet {a!r}, mcap {b!r}")
                break
    per = dict(con.execute("SELECT track_id, count(*) FROM samples GROUP BY track_id").fetchall())
    if per != per_track:
        fail("samples per track differ from the mcap's")
    rows = con.execute(
        "SELECT track_id, t_ns, epoch_ns(time_utc), x_m, y_m, map_x_m, map_y_m, latitude_deg, "
        "longitude_deg, altitude_m, vx_mps, vy_mps, heading_rad, var_x_m2, cov_xy_m2, var_y_m2, "
        "var_vx_m2ps2, var_vy_m2ps2, cov_x_vx_m2ps, cov_x_vy_m2ps, cov_y_vx_m2ps, cov_y_vy_m2ps, "
        "cov_vx_vy_m2ps2, kind, camera, radar, road_id, lane_id, s_m, t_m, heading_rel_rad "
        "FROM samples"
    ).fetchall()
    if len(rows) != len(by_key):
        fail(f"samples: duckdb {len(rows)}, mcap {len(by_key)}")
    for r in rows:
        got = by_key.get((r[0], r[1]))
        if got is None:
            fail(f"sample {r[0]}@{r[1]} is not in the mcap")
            continue
        rec, i = got
        p = rec["trajectory"]["points"][i]
        c = p["covariance"]
        mp = rec.get("map_positions_m")
        geo = rec.get("wgs84")
        lane = p.get("lane")
        want = [
            p["t"], p["t"], p["position_m"][0], p["position_m"][1],
            mp[i][0] if mp else None, mp[i][1] if mp else None,
            geo[i]["latitude_deg"] if geo else None, geo[i]["longitude_deg"] if geo else None,
            geo[i]["altitude_m"] if geo else None,
            p["velocity_mps"][0], p["velocity_mps"][1], p["heading_rad"],
            c[0][0], c[0][1], c[1][1], c[2][2], c[3][3], c[0][2], c[0][3], c[1][2], c[1][3], c[2][3],
            p["kind"], p["sensors"]["camera"], p["sensors"]["radar"],
            lane["road_id"] if lane else None, lane["lane_id"] if lane else None,
            lane["s_m"] if lane else None, lane["t_m"] if lane else None,
            lane["heading_rel_rad"] if lane else None,
        ]
        for k, (a, b) in enumerate(zip(r[1:], want)):
            if not same(a, b):
                fail(f"sample {r[0]}@{r[1]} column {k + 1}: parquet {a!r}, mcap {b!r}")
                break
    return con, site, len(rows)


def check_against_csv(con, csv_dir):
    # per-sample CSV: every value, as text parsed back (Rust prints shortest round-trip floats)
    rows = {
        (r[0], r[1]): r[2:]
        for r in con.execute(
            "SELECT track_id, t_ns, x_m, y_m, vx_mps, vy_mps, heading_rad, var_x_m2, cov_xy_m2, "
            "var_y_m2, var_vx_m2ps2, var_vy_m2ps2, kind, camera, radar, road_id, lane_id, s_m, t_m, "
            "heading_rel_rad FROM samples"
        ).fetchall()
    }
    n = 0
    with open(os.path.join(csv_dir, "samples.csv"), newline="") as f:
        for line in csv.DictReader(f):
            n += 1
            key = (int(line["track_id"]), int(line["t_ns"]))
            got = rows.get(key)
            if got is None:
                fail(f"samples.csv row {key} is not in the dataset")
                continue
            fl = lambda k: float(line[k]) if line[k] != "" else None
            want = [
                fl("x_m"), fl("y_m"), fl("vx_mps"), fl("vy_mps"), fl("heading_rad"), fl("var_x_m2"),
                fl("cov_xy_m2"), fl("var_y_m2"), fl("var_vx_m2ps2"), fl("var_vy_m2ps2"), line["kind"],
                line["camera"] == "1", line["radar"] == "1", line["road_id"] or None,
                int(line["lane_id"]) if line["lane_id"] else None, fl("s_m"), fl("t_m"),
                fl("heading_rel_rad"),
            ]
            for k, (a, b) in enumerate(zip(got, want)):
                if not same(a, b):
                    fail(f"samples.csv {key} field {k}: parquet {a!r}, csv {b!r}")
                    break
    if n != len(rows):
        fail(f"samples.csv has {n} rows, the dataset {len(rows)}")

    # highD neighbour columns against tracks.csv at the sample's frame
    tracks_csv = glob.glob(os.path.join(csv_dir, "*_tracks.csv"))
    if len(tracks_csv) != 1:
        fail(f"expected one *_tracks.csv in {csv_dir}, found {tracks_csv}")
        return n, 0
    highd = {}
    with open(tracks_csv[0], newline="") as f:
        for line in csv.DictReader(f):
            highd[(int(line["id"]), int(line["frame"]))] = line
    track_of = dict(con.execute("SELECT highd_id, track_id FROM trajectories WHERE highd_id IS NOT NULL").fetchall())
    track_of[0] = None
    t0 = con.execute("SELECT min(t_ns) FROM samples").fetchone()[0]
    fps = con.execute("SELECT DISTINCT highd_frame_rate_hz FROM recordings").fetchall()
    if len(fps) != 1:
        fail(f"highd_frame_rate_hz values: {fps}")
        return n, 0
    fps = fps[0][0]
    checked = 0
    for r in con.execute(
        "SELECT t.highd_id, s.highd_frame, s.dhw_m, s.thw_secs, s.ttc_secs, s.preceding_track_id, "
        "s.following_track_id, s.left_alongside_track_id, s.right_alongside_track_id, s.t_ns "
        "FROM samples s JOIN trajectories t USING (recording_id, track_id) WHERE s.highd_frame IS NOT NULL"
    ).fetchall():
        line = highd.get((r[0], r[1]))
        if line is None:
            fail(f"highD id {r[0]} frame {r[1]} is not in tracks.csv")
            continue
        if r[9] != t0 + round((r[1] - 1) * 1e9 / fps):
            continue  # the sample lies between frames: its values are at its own time
        checked += 1
        z = lambda k: None if float(line[k]) == 0.0 else float(line[k])
        has_prec = line["precedingId"] != "0"
        want = [
            float(line["dhw"]) if has_prec else None,
            z("thw") if has_prec else None,
            z("ttc") if has_prec else None,
            track_of[int(line["precedingId"])],
            track_of[int(line["followingId"])],
            track_of[int(line["leftAlongsideId"])],
            track_of[int(line["rightAlongsideId"])],
        ]
        for k, (a, b) in enumerate(zip(r[2:9], want)):
            if not same(a, b):
                fail(f"highD id {r[0]} frame {r[1]} column {k}: parquet {a!r}, tracks.csv {b!r}")
                break
    return n, checked


NEIGHBOUR_COLUMNS = [
    "preceding_track_id", "following_track_id",
    "left_preceding_track_id", "left_alongside_track_id", "left_following_track_id",
    "right_preceding_track_id", "right_alongside_track_id", "right_following_track_id",
]


def neighbours_oracle(con):
    """highD's neighbour columns recomputed from the samples table, by their definitions
    (trajx-dataset's crate docs): at each sample's time t, every other vehicle whose samples
    enclose t, interpolated linearly to t (its lane id from the nearer sample, s interpolated
    on the same road); same road and driving direction (sign of the vehicle's progress in s,
    else right-hand traffic by its lane's sign); preceding / following: nearest ahead / behind
    in the lane along s; a side lane's preceding / alongside / following by the other's
    extent along s. Compares every sample's values; returns (samples compared, samples
    with a preceding vehicle)."""
    length = dict(con.execute("SELECT track_id, coalesce(length_m, 0) FROM trajectories").fetchall())
    tracks = {}
    for tid, t, vx, vy, road, lane, s_m, *got in con.execute(
        "SELECT track_id, t_ns, vx_mps, vy_mps, road_id, lane_id, s_m, dhw_m, thw_secs, ttc_secs, "
        + ", ".join(NEIGHBOUR_COLUMNS) + " FROM samples ORDER BY track_id, t_ns"
    ).fetchall():
        tracks.setdefault(tid, []).append((t, vx, vy, road, lane, s_m, got))
    direction = {}
    for tid, pts in tracks.items():
        lanes = [p for p in pts if p[3] is not None]
        if lanes and lanes[0][3] == lanes[-1][3] and abs(lanes[-1][5] - lanes[0][5]) >= 0.5:
            direction[tid] = 1.0 if lanes[-1][5] > lanes[0][5] else -1.0
        elif lanes:
            direction[tid] = 1.0 if lanes[0][4] < 0 else -1.0
        else:
            direction[tid] = 1.0

    def state(tid, t):
        pts = tracks[tid]
        if t < pts[0][0] or t > pts[-1][0]:
            return None
        lo, hi = 0, len(pts)
        while lo < hi:  # first sample after t
            mid = (lo + hi) // 2
            if pts[mid][0] <= t:
                lo = mid + 1
            else:
                hi = mid
        b = pts[lo - 1]
        if b[0] == t or lo == len(pts):
            return b[1], b[2], b[3], b[4], b[5]
        a = pts[lo]
        w = (t - b[0]) / (a[0] - b[0])
        near = b if t - b[0] <= a[0] - t else a
        s_m = near[5]
        if b[3] is not None and a[3] is not None and b[3] == a[3]:
            s_m = b[5] + w * (a[5] - b[5])
        return b[1] + w * (a[1] - b[1]), b[2] + w * (a[2] - b[2]), near[3], near[4], s_m

    def adjacent(lane, d, side):
        step = side if d > 0 else -side
        nxt = lane + step
        return nxt + step if nxt == 0 else nxt

    compared = with_prec = 0
    for tid, pts in tracks.items():
        d = direction[tid]
        for t, vx, vy, road, lane, s_m, got in pts:
            compared += 1
            want = [None] * 11
            if road is not None:
                prec = foll = None
                side = [[None] * 3 for _ in range(2)]
                for oid in tracks:
                    if oid == tid or direction[oid] != d:
                        continue
                    st = state(oid, t)
                    if st is None or st[2] != road:
                        continue
                    ovx, ovy, _, olane, os_m = st
                    dist = d * (os_m - s_m)
                    if olane == lane:
                        if dist > 0 and (prec is None or dist < prec[0]):
                            prec = (dist, oid, math.hypot(ovx, ovy))
                        if dist < 0 and (foll is None or dist > foll[0]):
                            foll = (dist, oid)
                        continue
                    if olane == adjacent(lane, d, 1):
                        si = 0
                    elif olane == adjacent(lane, d, -1):
                        si = 1
                    else:
                        continue
                    slot = 0 if dist - length[oid] >= 0 else (2 if dist <= -length[tid] else 1)
                    if side[si][slot] is None or abs(dist) < side[si][slot][0]:
                        side[si][slot] = (abs(dist), oid)
                speed = math.hypot(vx, vy)
                if prec is not None:
                    dhw = prec[0] - length[prec[1]]
                    want[0] = dhw
                    want[1] = dhw / speed if speed > 0.1 else None
                    want[2] = dhw / (speed - prec[2]) if speed - prec[2] > 1e-3 and dhw > 0 else None
                    want[3] = prec[1]
                want[4] = foll[1] if foll else None
                for si in range(2):
                    for j in range(3):
                        want[5 + 3 * si + j] = side[si][j][1] if side[si][j] else None
            if want[0] is not None:
                with_prec += 1
            for k, (a, b) in enumerate(zip(got, want)):
                close = (a is None and b is None) or (
                    a is not None and b is not None and abs(a - b) <= 1e-9 * max(1.0, abs(b))
                )
                if not close:
                    fail(f"track {tid}@{t} neighbour column {k}: parquet {a!r}, by definition {b!r}")
                    break
    return compared, with_prec


def check_recordings(con, root, sources, site_id, parameters):
    rec = con.execute(
        f"SELECT site, site_id, source_files, source_sha256, parameters, num_trajectories, num_samples "
        f"FROM read_parquet('{root}/recordings/*/*/*.parquet', hive_partitioning = true)"
    ).fetchall()
    if len(rec) != 1:
        fail(f"expected one recording, found {len(rec)}")
        return
    site, sid, files, sha, params, _, _ = rec[0]
    h = hashlib.sha256()
    for s in sources:
        with open(s, "rb") as f:
            h.update(f.read())
    if sha != h.hexdigest():
        fail(f"source_sha256 {sha}, hashlib {h.hexdigest()}")
    if files != [os.path.basename(s) for s in sources]:
        fail(f"source_files {files}")
    if site_id is not None and not (site == sid == site_id):
        fail(f"site partition {site}, site_id {sid}, expected {site_id}")
    if parameters is not None and list(params) != parameters:
        fail(f"parameters {params}, expected {parameters}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("--mcap", nargs="+", required=True)
    ap.add_argument("--csv", required=True)
    ap.add_argument("--site-id")
    ap.add_argument("--source", nargs="+")
    ap.add_argument("--parameters", nargs="*")
    a = ap.parse_args()
    counts = check_readers(a.root)
    con, site, n_samples = check_against_mcap(a.root, a.mcap)
    if a.site_id is not None and site.get("site_id") != a.site_id:
        fail(f"mcap metadata site_id {site.get('site_id')!r}, expected {a.site_id!r}")
    con.execute(
        f"CREATE VIEW recordings AS SELECT * FROM read_parquet('{a.root}/recordings/*/*/*.parquet', hive_partitioning = true)"
    )
    csv_rows, highd_checked = check_against_csv(con, a.csv)
    oracle_compared, oracle_with_preceding = neighbours_oracle(con)
    check_recordings(con, a.root, a.source or a.mcap, a.site_id, a.parameters)
    with_neighbour = con.execute("SELECT count(*) FROM samples WHERE dhw_m IS NOT NULL").fetchone()[0]
    print(
        json.dumps(
            {
                "rows": counts,
                "samples_compared_with_mcap": n_samples,
                "samples_compared_with_csv": csv_rows,
                "highd_frames_compared": highd_checked,
                "neighbours_compared_with_definition": oracle_compared,
                "neighbours_with_preceding_by_definition": oracle_with_preceding,
                "samples_with_preceding": with_neighbour,
                "errors": errors,
            }
        )
    )
    sys.exit(1 if errors else 0)


if __name__ == "__main__":
    main()
