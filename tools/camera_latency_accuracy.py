#!/usr/bin/env python3
"""The camera's latency, calibrated from the simulated camera's video, against the truth.

For each seed and latency: `sightline simulate --scenario session --camera-video` (the
simulated camera at `camera_latency_s`, through VP8 in Matroska), then `sightline
calibrate --camera file:VIDEO --json`, and the latency found against the one simulated
(with the fit's own standard error). Needs a build with the `camera` feature.

    cargo build --release --features camera && python3 tools/camera_latency_accuracy.py \
        [--seeds 5] [--first 1] [--latencies-ms 50,100] [--duration-s 30] [--param NAME=VALUE ...]
"""
import argparse
import json
import pathlib
import subprocess
import tempfile


def main():
    here = pathlib.Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first", type=int, default=1, help="the first seed")
    ap.add_argument("--latencies-ms", default="50,100")
    ap.add_argument("--duration-s", type=float, default=30.0)
    ap.add_argument("--param", action="append", default=[], help="more rig parameters")
    ap.add_argument("--bin", default=str(here / "target/release/sightline"))
    a = ap.parse_args()
    worst = 0.0
    print("seed latency_ms found_ms sigma_ms error_ms")
    with tempfile.TemporaryDirectory() as tmp:
        for latency in [float(x) for x in a.latencies_ms.split(",")]:
            for seed in range(a.first, a.first + a.seeds):
                log, video = pathlib.Path(tmp) / "s.log", pathlib.Path(tmp) / "s.mkv"
                params = [f"camera_latency_s={latency / 1000.0}"] + a.param
                cmd = [a.bin, "simulate", "--seed", str(seed), "--duration-s", str(a.duration_s),
                       "--camera-video", str(video), "--out", str(log)]
                for p in params:
                    cmd += ["--param", p]
                subprocess.run(cmd, check=True, capture_output=True)
                out = subprocess.run(
                    [a.bin, "calibrate", str(log), "--camera", f"file:{video}",
                     "--out", str(pathlib.Path(tmp) / "p.toml"), "--json"],
                    check=True, capture_output=True, text=True)
                found = json.loads(out.stdout)["camera_latency_ms"]
                if found is None:
                    print(f"{seed} {latency:.0f} not calibrated")
                    worst = float("inf")
                    continue
                err = found[0] - latency
                worst = max(worst, abs(err))
                print(f"{seed} {latency:.0f} {found[0]:.2f} {found[1]:.2f} {err:+.2f}")
    print(f"worst |error| {worst:.2f} ms")


if __name__ == "__main__":
    main()
