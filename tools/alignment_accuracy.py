#!/usr/bin/env python3
"""The display's alignment and field of view against the simulated rig's truth.

For each seed: `sightline simulate --scenario calibration` with a display pitched and
rolled on its sensors and a field of view not the viewer's 40° (`--pitch`, `--roll`,
`--hfov`), `--spaam N` pixel sightings per landmark, optionally `--preset hard`; then
`sightline calibrate --json`, and the fitted pitch, roll and field of view against the
truth (with the fit's own standard errors).

    cargo build --release && python3 tools/alignment_accuracy.py [--seeds 10] [--first 1] [--spaam 12] [--preset hard]
"""
import argparse
import json
import pathlib
import subprocess
import tempfile


def main():
    here = pathlib.Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first", type=int, default=1, help="the first seed")
    ap.add_argument("--spaam", type=int, default=12)
    ap.add_argument("--pitch", type=float, default=1.5)
    ap.add_argument("--roll", type=float, default=1.5)
    ap.add_argument("--hfov", type=float, default=42.0)
    ap.add_argument("--preset", default=None)
    ap.add_argument("--bin", default=str(here / "target/release/sightline"))
    a = ap.parse_args()
    worst = {"pitch": 0.0, "roll": 0.0, "hfov": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(a.first, a.first + a.seeds):
            log = pathlib.Path(tmp) / f"cal-{seed}.log.gz"
            params = [
                f"display_from_sensor_deg=[0,{a.pitch},{a.roll}]",
                f"display_hfov_deg={a.hfov}",
                f"spaam_points={a.spaam}",
            ] + ([f"preset={a.preset}"] if a.preset else [])
            cmd = [a.bin, "simulate", "--scenario", "calibration", "--seed", str(seed), "--out", str(log)]
            for p in params:
                cmd += ["--param", p]
            subprocess.run(cmd, check=True, capture_output=True)
            out = subprocess.run(
                [a.bin, "calibrate", str(log), "--out", str(log) + ".toml", "--json"],
                check=True, capture_output=True, text=True,
            ).stdout
            s = json.loads(out)
            got = {"pitch": s["display_pitch_deg"], "roll": s["display_roll_deg"], "hfov": s["display_hfov_deg"]}
            truth = {"pitch": a.pitch, "roll": a.roll, "hfov": a.hfov}
            row = []
            for k in ("pitch", "roll", "hfov"):
                if got[k] is None:
                    row.append(f"{k} not fitted")
                    worst[k] = float("inf")
                    continue
                err = got[k][0] - truth[k]
                worst[k] = max(worst[k], abs(err))
                row.append(f"{k} {got[k][0]:.3f} ({err:+.3f}, σ {got[k][1]:.3f})")
            print(f"seed {seed:2d}: " + "; ".join(row) + f"; {s['alignment_rms_px']:.1f} px RMS")
    print("worst error: " + ", ".join(f"{k} {v:.3f}°" for k, v in worst.items()))


if __name__ == "__main__":
    main()
