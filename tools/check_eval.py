#!/usr/bin/env python3
"""Independent check of `sightline eval`: registration error recomputed from
`sightline replay`'s CSV and the log's truth with pymap3d and plain `math`.

    sightline replay LOG --calibration P --filter F --frame-rate 60 \
        --display-latency-ms 16.667 --out frames.csv
    sightline eval LOG --calibration P --json > eval.json
    python3 tools/check_eval.py --log LOG --csv frames.csv --eval eval.json \
        --landmarks landmarks/hrl-254.geojson --filter F

It shares no code with Sightline:

  * Each CSV row is a display frame: its time, the quaternion ned_from_sensor the
    system displays, and the GPS position it uses.
  * The truth (qw qx qy qz lat lon height) is read from the log's `truth` lines and
    interpolated to the row's time (slerp for the orientation, linear for position).
  * A landmark's line of sight from a position: pymap3d.geodetic2aer, with the
    elevation raised by k*theta/2 (k = 0.13; theta the angle between the two
    ellipsoid normals), as NED (cos el cos az, cos el sin az, -sin el).
  * Landmarks: every feature whose class is not `standpoint`.
  * The display: the eye sees through the rig's own (the log header's `rig` JSON:
    `display_from_sensor_deg`, ZYX yaw pitch roll of the display in the sensor, and
    `display_hfov_deg`); the labels are drawn through the profile's (`--calibration`:
    `[alignment] display_from_sensor_deg`, `[display] hfov_deg`, else 40 deg). Without
    either, the display is the sensor and 40 deg.
  * A landmark is in view when its true line of sight, rotated into the true display
    frame, lands inside the 1280x720 pinhole image of the true field of view.
  * The error: the label's pixel (the estimated line of sight in the drawn display,
    projected through the drawn field of view), seen through the true display as a
    line of sight, against the true one. With the two displays the same, the angle
    between the true line of sight and q_true * q_est^-1 applied to the estimated one.
  * Rows within --warmup-s (2 s) of the first are not scored, as eval does not.
  * Median, p95, peak and RMS are compared with the eval JSON's stabilized run for
    --filter; tolerance 0.01 deg.

Exit status 0 when they agree, 1 when not, 2 for unusable input.
"""

import argparse
import bisect
import csv
import gzip
import json
import math
import sys

import pymap3d

K = 0.13
W, H, HFOV_DEG = 1280, 720, 40.0
TOL_DEG = 0.01


def qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def qconj(q):
    return (q[0], -q[1], -q[2], -q[3])


def rotate(q, v):
    w, x, y, z = qmul(qmul(q, (0.0, *v)), qconj(q))
    return (x, y, z)


def slerp(a, b, f):
    d = sum(x * y for x, y in zip(a, b))
    if d < 0:
        b, d = tuple(-x for x in b), -d
    if d > 0.9995:
        r = tuple(x + f * (y - x) for x, y in zip(a, b))
    else:
        th = math.acos(d)
        s = math.sin(th)
        r = tuple((math.sin((1 - f) * th) * x + math.sin(f * th) * y) / s for x, y in zip(a, b))
    n = math.sqrt(sum(x * x for x in r))
    return tuple(x / n for x in r)


def zyx(yaw_deg, pitch_deg, roll_deg):
    """The rotation matrix Rz(yaw) Ry(pitch) Rx(roll), rows."""
    y, p, r = (math.radians(a) for a in (yaw_deg, pitch_deg, roll_deg))
    cy, sy, cp, sp, cr, sr = math.cos(y), math.sin(y), math.cos(p), math.sin(p), math.cos(r), math.sin(r)
    return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))


def mat(m, v):
    return tuple(sum(m[i][k] * v[k] for k in range(3)) for i in range(3))


def mat_t(m, v):
    return tuple(sum(m[k][i] * v[k] for k in range(3)) for i in range(3))


def unit(v):
    n = math.sqrt(sum(x * x for x in v))
    return tuple(x / n for x in v)


def up(lat, lon):
    la, lo = math.radians(lat), math.radians(lon)
    return (math.cos(la) * math.cos(lo), math.cos(la) * math.sin(lo), math.sin(la))


def line_of_sight(lat, lon, h, lm):
    az, el, _ = pymap3d.geodetic2aer(lm[0], lm[1], lm[2], lat, lon, h)
    a, b = up(lat, lon), up(lm[0], lm[1])
    cross = (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    theta = math.atan2(math.sqrt(sum(c * c for c in cross)), sum(x * y for x, y in zip(a, b)))
    az, el = math.radians(az), math.radians(el) + K * theta / 2
    return (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el))


def angle(a, b):
    dot = sum(x * y for x, y in zip(a, b))
    cross = (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    return math.degrees(math.atan2(math.sqrt(sum(c * c for c in cross)), dot))


def percentile(v, p):
    x = p * (len(v) - 1)
    i = int(math.floor(x))
    j = min(i + 1, len(v) - 1)
    return v[i] + (x - i) * (v[j] - v[i])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--log", required=True)
    ap.add_argument("--csv", required=True)
    ap.add_argument("--eval", required=True)
    ap.add_argument("--landmarks", required=True)
    ap.add_argument("--filter", default="paper")
    ap.add_argument("--calibration", help="the profile eval drew through (its [alignment], [display])")
    ap.add_argument("--warmup-s", type=float, default=2.0,
                    help="rows within this long of the first are not scored (eval's --warmup-s)")
    args = ap.parse_args()
    opener = gzip.open if args.log.endswith(".gz") else open
    truth_t, truth = [], []
    rig = {}
    with opener(args.log, "rt") as f:
        for line in f:
            if line.startswith("# rig:"):
                rig = json.loads(line.split(":", 1)[1])
            p = line.split()
            if len(p) >= 9 and p[1] == "truth":
                truth_t.append(float(p[0]))
                truth.append(([float(x) for x in p[2:6]], [float(x) for x in p[6:9]]))
    if not truth:
        sys.exit("no truth with positions in the log")
    with open(args.landmarks) as f:
        gj = json.load(f)
    lms = [(ft["geometry"]["coordinates"][1], ft["geometry"]["coordinates"][0], ft["geometry"]["coordinates"][2])
           for ft in gj["features"] if ft["properties"].get("class") != "standpoint"]
    drawn_align, drawn_hfov = (0.0, 0.0, 0.0), HFOV_DEG
    if args.calibration:
        import tomllib
        with open(args.calibration, "rb") as f:
            prof = tomllib.load(f)
        drawn_align = tuple(prof.get("alignment", {}).get("display_from_sensor_deg", drawn_align))
        drawn_hfov = prof.get("display", {}).get("hfov_deg", drawn_hfov)
    seen_align = tuple(rig.get("display_from_sensor_deg") or drawn_align) if rig else drawn_align
    seen_hfov = rig.get("display_hfov_deg") or drawn_hfov
    same = seen_align == drawn_align and seen_hfov == drawn_hfov
    r_seen, r_drawn = zyx(*seen_align), zyx(*drawn_align)
    focal = (W / 2) / math.tan(math.radians(seen_hfov) / 2)
    focal_drawn = (W / 2) / math.tan(math.radians(drawn_hfov) / 2)
    print(f"display seen through: {seen_align} deg, {seen_hfov} deg; drawn through: {drawn_align} deg, {drawn_hfov} deg")
    errors = []
    first = None
    with open(args.csv) as f:
        for row in csv.DictReader(f):
            t = float(row["t_s"])
            first = t if first is None else first
            if t < first + args.warmup_s:
                continue
            i = bisect.bisect_left(truth_t, t)
            if i == 0 or i >= len(truth_t) or not row["lat_deg"]:
                continue
            t0, t1 = truth_t[i - 1], truth_t[i]
            fr = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
            qt = slerp(truth[i - 1][0], truth[i][0], fr)
            pt = [a + fr * (b - a) for a, b in zip(truth[i - 1][1], truth[i][1])]
            qe = (float(row["qw"]), float(row["qx"]), float(row["qy"]), float(row["qz"]))
            pe = (float(row["lat_deg"]), float(row["lon_deg"]), float(row["height_m"]))
            for lm in lms:
                dt = line_of_sight(*pt, lm)
                c = mat_t(r_seen, rotate(qconj(qt), dt))
                if c[0] <= 0:
                    continue
                u, v = W / 2 + focal * c[1] / c[0], H / 2 + focal * c[2] / c[0]
                if not (0 <= u <= W and 0 <= v <= H):
                    continue
                de = line_of_sight(*pe, lm)
                d = mat_t(r_drawn, rotate(qconj(qe), de))
                if same or d[0] <= 0:
                    seen = rotate(qt, mat(r_seen, d))
                else:
                    # The label's pixel, and the line of sight through it in the true display.
                    du, dv = focal_drawn * d[1] / d[0], focal_drawn * d[2] / d[0]
                    seen = rotate(qt, mat(r_seen, unit((1.0, du / focal, dv / focal))))
                errors.append(angle(seen, dt))
    if not errors:
        sys.exit("no landmark in view")
    errors.sort()
    ours = {
        "typical_deg": percentile(errors, 0.5),
        "p95_deg": percentile(errors, 0.95),
        "peak_deg": errors[-1],
        "rms_deg": math.sqrt(sum(e * e for e in errors) / len(errors)),
        "samples": len(errors),
    }
    with open(args.eval) as f:
        ev = json.load(f)
    run = next(r for r in ev["runs"] if r["mode"] == "stabilized" and r["filter"] == args.filter)
    theirs = run["registration"]
    ok = True
    for key in ("typical_deg", "p95_deg", "peak_deg", "rms_deg"):
        good = abs(ours[key] - theirs[key]) <= TOL_DEG
        ok &= good
        print(f"{key:12} eval {theirs[key]:8.4f}  independent {ours[key]:8.4f}  {'ok' if good else 'MISMATCH'}")
    print(f"samples      eval {theirs['samples']:8d}  independent {ours['samples']:8d}")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
