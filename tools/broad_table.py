#!/usr/bin/env python3
"""The tracker's accuracy on the shared BROAD trials, as a Markdown table.

Runs `sightline replay --json` (release build) on every `*.tcm2.log.gz` and
`*.imu.log.gz` in ../shared/data/broad, in each mode and with each filter, and prints
BROAD's total RMSE (degrees, over `movement 1`) per trial and per trial group.

    cargo build --release && python3 tools/broad_table.py [--data DIR] [--json OUT]
"""
import argparse
import json
import pathlib
import subprocess
import sys

RUNS = {
    "tcm2": [
        ("raw", ["--mode", "raw"]),
        ("paper", ["--filter", "paper"]),
        ("paper, no latency", ["--filter", "paper", "--compass-latency-ms", "0"]),
        ("robust", ["--filter", "robust"]),
        ("robust, no latency", ["--filter", "robust", "--compass-latency-ms", "0"]),
        ("vqf", ["--filter", "vqf"]),
    ],
    "imu": [
        ("raw", ["--mode", "raw"]),
        ("paper", ["--filter", "paper"]),
        ("robust", ["--filter", "robust"]),
        ("vqf", ["--filter", "vqf"]),
    ],
}

GROUPS = [
    ("undisturbed rotation", ["slow_rotation", "fast_rotation"]),
    ("undisturbed translation", ["slow_translation", "fast_translation"]),
    ("tapping, vibration", ["tapping", "vibration"]),
    ("magnets", ["magnet"]),
]


def group_of(name):
    for g, keys in GROUPS:
        if any(k in name for k in keys):
            return g
    return "other"


def main():
    here = pathlib.Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=str(here.parent / "shared" / "data" / "broad"))
    ap.add_argument("--bin", default=str(here / "target" / "release" / "sightline"))
    ap.add_argument("--json", help="also write every result here")
    ap.add_argument("--only", help="only these input kinds (tcm2, imu)")
    args = ap.parse_args()
    data = pathlib.Path(args.data)
    results = {}
    for kind, runs in RUNS.items():
        if args.only and kind not in args.only.split(","):
            continue
        logs = sorted(data.glob(f"*.{kind}.log.gz"))
        if not logs:
            sys.exit(f"no *.{kind}.log.gz in {data}")
        for log in logs:
            trial = log.name.split(".")[0]
            for label, extra in runs:
                out = subprocess.run(
                    [args.bin, "replay", str(log), "--json", *extra],
                    check=True, capture_output=True, text=True,
                )
                r = json.loads(out.stdout)
                results.setdefault(kind, {}).setdefault(trial, {})[label] = r["broad"]
    for kind, trials in results.items():
        labels = [l for l, _ in RUNS[kind]]
        print(f"\n**`*.{kind}.log.gz`**: total RMSE, degrees (BROAD's metric over `movement 1`)\n")
        print("| trial | " + " | ".join(labels) + " |")
        print("|---|" + "---:|" * len(labels))
        by_group = {}
        for trial, row in trials.items():
            vals = [row[l]["total_deg"] for l in labels]
            by_group.setdefault(group_of(trial), []).append(vals)
            print(f"| {trial} | " + " | ".join(f"{v:.2f}" for v in vals) + " |")
        for g, rows in list(by_group.items()) + [("**all**", [v for rs in by_group.values() for v in rs])]:
            means = [sum(col) / len(col) for col in zip(*rows)]
            print(f"| mean: {g} ({len(rows)}) | " + " | ".join(f"{v:.2f}" for v in means) + " |")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
