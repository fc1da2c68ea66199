"""Independent check of trajx-map's geoReference conversions with PROJ (pyproj).

Reads JSON cases from argv[1]: [{"proj": str, "offset": [x, y, hdg], "map": [[x, y], ...]}],
prints JSON [[[lon, lat], ...], ...]: WGS84 of each map point per PROJ, after applying the header
offset (rotate by hdg, then add x, y).
"""
import json
import math
import sys

from pyproj import Transformer

cases = json.load(open(sys.argv[1]))
out = []
for c in cases:
    t = Transformer.from_crs(c["proj"], "EPSG:4326", always_xy=True)
    ox, oy, hdg = c["offset"]
    pts = []
    for x, y in c["map"]:
        e = math.cos(hdg) * x - math.sin(hdg) * y + ox
        n = math.sin(hdg) * x + math.cos(hdg) * y + oy
        lon, lat = t.transform(e, n)
        pts.append([lon, lat])
    out.append(pts)
print(json.dumps(out))
