"""Independent geodesy reference for trajx-geometry's tests, computed with pyproj (PROJ).

Reads JSON from stdin: a list of {"lat_deg", "lon_deg", "height_m", "zone", "south"}.
Writes JSON to stdout: for each point {"easting_m", "northing_m", "ecef_m": [x, y, z]}.
"""

import json
import sys

from pyproj import Transformer

pts = json.load(sys.stdin)
to_ecef = Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
out = []
cache = {}
for p in pts:
    key = (p["zone"], p["south"])
    if key not in cache:
        epsg = (32700 if p["south"] else 32600) + p["zone"]
        cache[key] = Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)
    e, n = cache[key].transform(p["lon_deg"], p["lat_deg"])
    x, y, z = to_ecef.transform(p["lon_deg"], p["lat_deg"], p["height_m"])
    out.append({"easting_m": e, "northing_m": n, "ecef_m": [x, y, z]})
json.dump(out, sys.stdout)
