#!/usr/bin/env python3
"""A synthetic terrain to try `--dem` with: the analytic hills of tests/terrain.rs as the
SRTM tile N46E007.hgt (3 arc-seconds, 1201x1201 big-endian 16-bit samples) and a site
around them (hills.geojson: a standpoint and landmarks given as [lon, lat], standing on
the DEM's ground, and a summit with its height).

  python3 tools/hills_dem.py --out /tmp/hills
  sightline render --landmarks /tmp/hills/hills.geojson --dem /tmp/hills/N46E007.hgt \\
      --heading 95 --pitch 2 --hfov-deg 60 --occluded dim --out frame.png

Every height is made up here (no real DEM is downloaded or shipped).
"""
import argparse
import json
import math
import os
import struct

M_PER_DEG = 6_371_008.8 * math.pi / 180.0
LAT0, LON0 = 46.1, 7.1


def xy_to_latlon(x, y):
    return LAT0 + y / M_PER_DEG, LON0 + x / (M_PER_DEG * math.cos(math.radians(LAT0)))


def hills(lat, lon):
    """The same ground as tests/terrain.rs: a plain at 400 m, a ridge 8 km east, a peak."""
    x = (lon - LON0) * M_PER_DEG * math.cos(math.radians(LAT0))
    y = (lat - LAT0) * M_PER_DEG
    ridge = 1200.0 * (1.0 - 0.3 * math.sin(y / 2500.0)) * math.exp(-0.5 * ((x - 8000.0) / 1200.0) ** 2)
    peak = 2500.0 * math.exp(-math.hypot(x - 15000.0, y - 3000.0) / 2000.0)
    knoll = 900.0 * math.exp(-0.5 * ((x + 6000.0) ** 2 + (y + 7000.0) ** 2) / 1500.0 ** 2)
    return 400.0 + ridge + peak + knoll


def feature(fid, name, cls, x, y, height=None, priority=None):
    lat, lon = xy_to_latlon(x, y)
    coords = [round(lon, 6), round(lat, 6)] + ([height] if height is not None else [])
    props = {"id": fid, "name": name, "class": cls}
    if priority is not None:
        props["priority"] = priority
    return {"type": "Feature", "geometry": {"type": "Point", "coordinates": coords}, "properties": props}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="folder to write N46E007.hgt and hills.geojson into")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    n = 1201
    with open(os.path.join(args.out, "N46E007.hgt"), "wb") as f:
        for r in range(n):
            lat = 47.0 - r / 1200.0
            row = [round(hills(lat, 7.0 + c / 1200.0)) for c in range(n)]
            f.write(struct.pack(">%dh" % n, *row))
    site = {
        "type": "FeatureCollection",
        "sightline": {"title": "Synthetic hills (tools/hills_dem.py)"},
        "features": [
            feature("stand", "Standpoint", "standpoint", 0.0, 0.0),
            feature("hut", "Alp Hut", "building", 4000.0, 600.0, priority=6),
            feature("chapel", "Chapel behind the ridge", "chapel", 11000.0, -4000.0, priority=7),
            # 60 m tall on the ridge crest: its top clears the ridge.
            feature("mast", "Ridge Mast", "tower", 8000.0, -2500.0, round(hills(*xy_to_latlon(8000.0, -2500.0)) + 60.0, 1), priority=6),
            feature("summit", "Summit", "peak", 15000.0, 3000.0, 2900.0, priority=9),
        ],
    }
    with open(os.path.join(args.out, "hills.geojson"), "w") as f:
        json.dump(site, f, indent=1)
        f.write("\n")
    print(f"{args.out}: N46E007.hgt and hills.geojson")


if __name__ == "__main__":
    main()
