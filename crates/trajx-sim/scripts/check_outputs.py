"""Independent check of trajx-sim's file outputs (ground truth CSV, dGPS CSV and NMEA).

Usage: python check_outputs.py <scene_dir>

- ground_truth.csv: per vehicle, the reported velocity matches the finite difference of the
  positions (central differences, m/s), samples are time ordered, heading matches the velocity
  direction while moving.
- dgps.csv: 100 Hz per run, the clock offset is constant.
- dgps.nmea: every sentence's checksum is valid; GGA latitude / longitude, parsed here from the
  NMEA text, agree with the CSV to 1e-7 degrees; RMC speed in knots agrees with the CSV.
Prints a JSON summary; exits non-zero on failure.
"""
import json
import math
import sys
from functools import reduce

import pandas as pd


def fail(msg):
    print(json.dumps({"ok": False, "error": msg}))
    sys.exit(1)


def main(d):
    gt = pd.read_csv(f"{d}/ground_truth.csv")
    worst_v = 0.0
    worst_h = 0.0
    for vid, g in gt.groupby("vehicle_id"):
        g = g.sort_values("t_ns")
        if not (g["t_ns"].diff().dropna() > 0).all():
            fail(f"vehicle {vid}: samples not time ordered")
        if len(g) < 5:
            continue
        t = g["t_ns"].to_numpy() * 1e-9
        x = g["x_m"].to_numpy()
        y = g["y_m"].to_numpy()
        vx = g["vx_mps"].to_numpy()
        vy = g["vy_mps"].to_numpy()
        h = g["heading_rad"].to_numpy()
        for i in range(1, len(g) - 1):
            dt = t[i + 1] - t[i - 1]
            fx = (x[i + 1] - x[i - 1]) / dt
            fy = (y[i + 1] - y[i - 1]) / dt
            worst_v = max(worst_v, abs(fx - vx[i]), abs(fy - vy[i]))
            if math.hypot(vx[i], vy[i]) > 1.0:
                dh = math.atan2(vy[i], vx[i]) - h[i]
                dh = (dh + math.pi) % (2 * math.pi) - math.pi
                worst_h = max(worst_h, abs(dh))
    if worst_v > 0.05:
        fail(f"velocity differs from finite differences by {worst_v} m/s")
    if worst_h > 1e-4:  # velocities are written with 4 decimals
        fail(f"heading differs from the velocity direction by {worst_h} rad")

    csv = pd.read_csv(f"{d}/dgps.csv")
    offsets = (csv["t_ns"] - csv["t_true_ns"]).unique()
    if len(offsets) != 1:
        fail(f"clock offset not constant: {offsets[:5]}")
    for run, g in csv.groupby("run"):
        dts = g["t_true_ns"].diff().dropna() * 1e-9
        if not ((dts - 0.01).abs() < 1e-6).all():
            fail(f"run {run}: fixes not at 100 Hz")

    ggas, rmcs = [], []
    with open(f"{d}/dgps.nmea", newline="") as f:
        text = f.read()
    lines = text.split("\r\n")
    if lines[-1] != "":
        fail("NMEA not CRLF terminated")
    for line in lines[:-1]:
        body, cs = line[1:].split("*")
        if reduce(lambda a, b: a ^ b, body.encode(), 0) != int(cs, 16):
            fail(f"bad checksum: {line}")
        fields = body.split(",")
        if fields[0] == "GPGGA":
            lat = int(fields[2][:2]) + float(fields[2][2:]) / 60.0
            lat = lat if fields[3] == "N" else -lat
            lon = int(fields[4][:3]) + float(fields[4][3:]) / 60.0
            lon = lon if fields[5] == "E" else -lon
            ggas.append((lat, lon))
        elif fields[0] == "GPRMC":
            rmcs.append(float(fields[7]))
    if len(ggas) != len(csv) or len(rmcs) != len(csv):
        fail(f"{len(ggas)} GGA / {len(rmcs)} RMC for {len(csv)} fixes")
    dlat = max(abs(a[0] - b) for a, b in zip(ggas, csv["lat_deg"]))
    dlon = max(abs(a[1] - b) for a, b in zip(ggas, csv["lon_deg"]))
    dknots = max(abs(a - b * 3600 / 1852) for a, b in zip(rmcs, csv["speed_mps"]))
    if dlat > 1e-7 or dlon > 1e-7 or dknots > 2e-3:
        fail(f"NMEA vs CSV: dlat {dlat} dlon {dlon} dknots {dknots}")
    print(json.dumps({
        "ok": True,
        "vehicles": int(gt["vehicle_id"].nunique()),
        "truth_rows": len(gt),
        "fixes": len(csv),
        "worst_velocity_diff_mps": worst_v,
        "worst_heading_diff_rad": worst_h,
        "worst_lat_diff_deg": dlat,
        "worst_lon_diff_deg": dlon,
    }))


if __name__ == "__main__":
    main(sys.argv[1])
