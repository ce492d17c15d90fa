#!/usr/bin/env python3
"""Calibration against the simulated rig's truth, over seeds and compass latencies.

For each seed and latency: `sightline simulate --scenario calibration --ideal-profile`,
then `sightline calibrate`, then compare the profile with the rig's ideal one: latency
error, gyro bias error (worst axis), and the heading error a still rig keeps after
calibration, RMS over all magnetic headings (every 1°).

    cargo build --release && python3 tools/calibration_accuracy.py [--seeds 10]
"""
import argparse
import math
import pathlib
import subprocess
import tempfile
import tomllib


def corrected(profile, m_deg):
    d = profile.get("declination", {}).get("deg", 0.0)
    h = (m_deg + d) % 360.0
    cmap = profile.get("compass_map", {})
    c = cmap.get("correction_deg", [])
    if not c:
        return h
    step = cmap.get("step_deg", 5.0)
    x = h / step
    i = int(math.floor(x)) % len(c)
    f = x - math.floor(x)
    return h + c[i] + f * (c[(i + 1) % len(c)] - c[i])


def heading_rms(a, b):
    errs = [((corrected(a, m) - corrected(b, m) + 180.0) % 360.0) - 180.0 for m in range(360)]
    return math.sqrt(sum(e * e for e in errs) / len(errs))


def main():
    here = pathlib.Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=str(here / "target" / "release" / "sightline"))
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for latency_ms in (60, 75, 92, 110, 130):
            for seed in range(1, args.seeds + 1):
                log, ideal, prof = tmp / "cal.log.gz", tmp / "ideal.toml", tmp / "profile.toml"
                subprocess.run([args.bin, "simulate", "--scenario", "calibration", "--seed", str(seed),
                                "--param", f"compass_latency_s={latency_ms / 1000}", "--out", str(log),
                                "--ideal-profile", str(ideal)], check=True, capture_output=True)
                subprocess.run([args.bin, "calibrate", str(log), "--out", str(prof)],
                               check=True, capture_output=True)
                p = tomllib.loads(prof.read_text())
                i = tomllib.loads(ideal.read_text())
                lat_err = p["latency"]["compass_ms"] - latency_ms
                bias_err = max(abs(a - b) for a, b in zip(p["gyro"]["bias_dps"], i["gyro"]["bias_dps"]))
                rows.append((latency_ms, seed, lat_err, bias_err, heading_rms(p, i)))
    print("| true latency | runs | latency error, worst | bias error, worst | heading RMS after calibration, mean / worst |")
    print("|---:|---:|---:|---:|---:|")
    for latency_ms in (60, 75, 92, 110, 130):
        r = [x for x in rows if x[0] == latency_ms]
        print(f"| {latency_ms} ms | {len(r)} | {max(abs(x[2]) for x in r):.2f} ms | "
              f"{max(x[3] for x in r):.4f} °/s | {sum(x[4] for x in r) / len(r):.3f}° / {max(x[4] for x in r):.3f}° |")


if __name__ == "__main__":
    main()
