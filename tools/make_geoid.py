#!/usr/bin/env python3
"""Write assets/geoid/egm96-15.bin.gz from PROJ's EGM96 15' grid (egm96_15.gtx).

The .gtx comes with Debian's proj-data package (/usr/share/proj/egm96_15.gtx, or
`apt-get download proj-data` and `dpkg-deb -x`). Its header: four big-endian f64
(south latitude, west longitude, latitude step, longitude step, degrees) and two
big-endian i32 (rows, columns); then rows x columns big-endian f32 geoid heights in
metres, row 0 the southernmost. Written here: the same grid (721 rows from 90 S to 90 N,
1440 columns from 180 W eastward, 0.25 degrees apart) in centimetres, each row as
differences from the column before (the first from 0), as little-endian i16, gzip-
compressed (0.9 MB; the heights themselves, -107..+86 m, would take 1.7).
"""
import argparse
import gzip
import struct

p = argparse.ArgumentParser()
p.add_argument("--gtx", default="/usr/share/proj/egm96_15.gtx")
p.add_argument("--out", default="assets/geoid/egm96-15.bin.gz")
a = p.parse_args()
b = open(a.gtx, "rb").read()
lat0, lon0, dlat, dlon, rows, cols = struct.unpack(">4d2i", b[:40])
assert (lat0, lon0, dlat, dlon, rows, cols) == (-90.0, -180.0, 0.25, 0.25, 721, 1440), (lat0, lon0, dlat, dlon, rows, cols)
heights = struct.unpack(f">{rows * cols}f", b[40 : 40 + 4 * rows * cols])
cm = [round(h * 100.0) for h in heights]
deltas = []
for r in range(rows):
    row = cm[r * cols : (r + 1) * cols]
    deltas.extend(v - w for v, w in zip(row, [0] + row[:-1]))
assert all(-32768 <= d <= 32767 for d in deltas)
with gzip.GzipFile(a.out, "wb", compresslevel=9, mtime=0) as f:
    f.write(struct.pack(f"<{rows * cols}h", *deltas))
print(f"{a.out}: {rows} x {cols}, {min(heights):.2f} .. {max(heights):.2f} m")
