#!/usr/bin/env python3
"""Walking: registration on rigs that walk through local magnetic anomalies and a GPS outage.

For each seed of the `walk` preset (the `hard` preset's rig for that seed, and a walker
drawn per seed: crates/sightline-sim/src/preset.rs): simulate the calibration scenario
(the rig on its turntable at the standpoint) and calibrate from it with `sightline
calibrate`; then simulate the `walk` scenario (four minutes: legs at walking speed between
pauses to look around) three ways — the street as drawn (anomalies up to 8°, a 20 s GPS
outage), the same walk with no anomaly and no outage, and with anomalies but no outage —
and evaluate each with `sightline eval` and the profile calibration found.

    cargo build --release && python3 tools/walk_sweep.py [--seeds 0-19] [--json OUT] [--keep DIR]

Prints a Markdown table per seed (stabilized typical / p95 / peak per engine, and the
robust filter's bound coverage and width) and the worst seeds.
"""
import argparse
import json
import pathlib
import sys
import tempfile

from sweep import BIN, run, seeds

# The three streets: as the preset draws it, quiet, and anomalies without the outage.
STREETS = {
    "as drawn": [],
    "no anomaly, no outage": ["--param", "anomaly_max_deg=0", "--param", "gps_outage_s=0"],
    "anomalies, no outage": ["--param", "gps_outage_s=0"],
}


def one(seed, work):
    params = ["--param", "preset=walk"]
    cal, profile = work / f"cal-{seed}.log.gz", work / f"cal-{seed}.toml"
    run("simulate", "--scenario", "calibration", "--seed", seed, *params, "--out", cal)
    run("calibrate", cal, "--out", profile, "--json")
    rows = {}
    for street, extra in STREETS.items():
        log = work / f"walk-{seed}-{len(rows)}.log.gz"
        run("simulate", "--scenario", "walk", "--seed", seed, *params, *extra, "--out", log)
        ev = json.loads(run("eval", log, "--calibration", profile, "--json"))
        for r in ev["runs"]:
            if r["mode"] == "stabilized":
                rows[(street, r["filter"])] = {**r["registration"], "bound": r.get("bound")}
    return {"seed": seed, "registration": {f"{a}/{b}": v for (a, b), v in rows.items()}}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--json")
    ap.add_argument("--keep", help="keep the logs and profiles in this folder")
    args = ap.parse_args()
    if not BIN.exists():
        sys.exit(f"{BIN}: build it first (cargo build --release)")
    work = pathlib.Path(args.keep or tempfile.mkdtemp(prefix="sightline-walk-"))
    work.mkdir(parents=True, exist_ok=True)
    results = [one(s, work) for s in seeds(args.seeds)]
    fmt = lambda v: "–" if v is None else f"{v:.2f}"
    trio = lambda r: f"{fmt(r.get('typical_deg'))} / {fmt(r.get('p95_deg'))} / {fmt(r.get('peak_deg'))}"
    for street in STREETS:
        print(f"\n{street}: stabilized registration, degrees (typical / p95 / peak)\n")
        print("| seed | ours (robust) | paper | VQF | robust bound: coverage, width |")
        print("|---:|---:|---:|---:|---:|")
        for r in results:
            reg = r["registration"]
            rob = reg.get(f"{street}/robust", {})
            b = rob.get("bound") or {}
            cover = f"{100 * b['coverage']:.1f} %, {b['width_ratio']:.1f}×" if b else "–"
            print(f"| {r['seed']} | {trio(rob)} | {trio(reg.get(f'{street}/paper', {}))} |"
                  f" {trio(reg.get(f'{street}/vqf', {}))} | {cover} |")
        robs = [r["registration"].get(f"{street}/robust", {}) for r in results]
        robs = [x for x in robs if x]
        if robs:
            print(f"\n- ours, worst seed: typical {max(x['typical_deg'] for x in robs):.2f}°,"
                  f" peak {max(x['peak_deg'] for x in robs):.2f}°;"
                  f" mean typical {sum(x['typical_deg'] for x in robs) / len(robs):.2f}°")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
