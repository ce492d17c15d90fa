#!/usr/bin/env python3
"""Calibration and tracking on rigs they were not tuned on: the sweep of issue 13.

For each seed k of the `hard` preset (each rig's parameters drawn per seed within the
ranges of crates/sightline-sim/src/preset.rs), at compass latency
50 + 100·k/19 ms: simulate the calibration scenario and a session, calibrate from the
first with `sightline calibrate`, evaluate the second with `sightline eval` against the
landmark file the user holds, and compare what calibration found with the truth the
simulator recorded (its ideal profile and the `bias-truth` events).

    cargo build --release && python3 tools/sweep.py [--seeds 0-19] [--json OUT] [--keep DIR]
        [--paper-gains 0.03,0.05,0.08,0.12,0.18,0.25]

Prints a Markdown table per seed and the criteria of issue 13's "Done when". With
--paper-gains, also the paper filter at each compass gain g_c on each seed's session, and
the gain that does best there — chosen with the session's truth, so no tuning of the
printed filter's one gain can do better on that rig.
"""
import argparse
import gzip
import json
import math
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release" / "sightline"


def run(*args):
    out = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"sightline {' '.join(map(str, args))}: {out.stderr.strip()}")
    return out.stdout


def header_params(log):
    with gzip.open(log, "rt") as f:
        for line in f:
            if not line.startswith("#"):
                break
            if line.startswith("# rig: "):
                return json.loads(line[len("# rig: "):])
    return {}


def bias_truth(log):
    with gzip.open(log, "rt") as f:
        for line in f:
            parts = line.split()
            if len(parts) >= 6 and parts[1] == "event" and parts[2] == "bias-truth":
                return [float(x) for x in parts[3:6]]
    return None


def toml_value(path, section, key):
    current = None
    for line in pathlib.Path(path).read_text().splitlines():
        line = line.strip()
        if line.startswith("["):
            current = line.strip("[]")
        elif current == section and line.startswith(key + " "):
            return json.loads(line.split("=", 1)[1].strip())
    return None


def one(seed, work, paper_gains=()):
    latency_ms = 50.0 + 100.0 * seed / 19.0
    params = ["--param", "preset=hard", "--param", f"compass_latency_s={latency_ms / 1000.0}"]
    cal, ses = work / f"cal-{seed}.log.gz", work / f"ses-{seed}.log.gz"
    ideal, profile = work / f"ideal-{seed}.toml", work / f"cal-{seed}.toml"
    run("simulate", "--scenario", "calibration", "--seed", seed, *params, "--out", cal,
        "--ideal-profile", ideal)
    run("simulate", "--scenario", "session", "--seed", seed, *params, "--out", ses)
    found = json.loads(run("calibrate", cal, "--out", profile, "--json"))
    rig = header_params(cal)
    truth_bias = bias_truth(cal)
    density = rig.get("gyro_noise_density_dps_rthz", 0.0)
    per_sample = math.hypot(rig.get("gyro_noise_dps", 0.0), density * math.sqrt(rig["gyro_rate_hz"]))
    still = found.get("still_s") or 0.0
    # Three standard errors of a still mean: σ/√T for a density σ (°/s/√Hz).
    three_se = 3.0 * per_sample / math.sqrt(rig["gyro_rate_hz"] * still) if still else float("inf")
    bias_err = None
    if found.get("bias_dps") and truth_bias:
        bias_err = max(abs(a - b) for a, b in zip(found["bias_dps"], truth_bias))
    rows = {}
    for name, prof in [("calibrated", profile), ("ideal", ideal)]:
        ev = json.loads(run("eval", ses, "--calibration", prof, "--json"))
        for r in ev["runs"]:
            if r["mode"] == "stabilized":
                rows[(name, r["filter"])] = r["registration"]
    gains = {}
    for g in paper_gains:
        ev = json.loads(run("eval", ses, "--calibration", profile, "--json", "--gain-compass", g))
        gains[g] = next(r["registration"]["typical_deg"] for r in ev["runs"]
                        if r["mode"] == "stabilized" and r["filter"] == "paper")
    # The gyro's delivery delay (from a burst's last sample to its receipt) cannot be
    # told from the stamps: the tracker compares compass words against gyro samples
    # that late, so the latency it needs, and calibration finds, is the compass's less
    # that delay.
    delay_ms = 1000.0 * rig.get("gyro_burst_delay_s", 0.0)
    return {
        "seed": seed,
        "latency_compass_ms": latency_ms,
        "latency_truth_ms": latency_ms - delay_ms,
        "latency_ms": found.get("latency_ms"),
        "bias_error_dps": bias_err,
        "bias_bound_dps": max(0.01, three_se),
        "noise_density": density,
        "turntable_used": found["turntable_steps_used"],
        "turntable": found["turntable_steps"],
        "sightings_used": found["sightings_used"],
        "sightings": found["sightings"],
        "survey_error_m": rig.get("survey_error_m"),
        "registration": {f"{a}/{b}": v for (a, b), v in rows.items()},
        "paper_by_gain": gains,
        "notes": found["notes"],
    }


def seeds(text):
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--json")
    ap.add_argument("--keep", help="keep the logs and profiles in this folder")
    ap.add_argument("--paper-gains", help="compass gains g_c to run the paper filter at, comma-separated")
    args = ap.parse_args()
    paper_gains = [float(g) for g in args.paper_gains.split(",")] if args.paper_gains else []
    if not BIN.exists():
        sys.exit(f"{BIN}: build it first (cargo build --release)")
    work = pathlib.Path(args.keep or tempfile.mkdtemp(prefix="sightline-sweep-"))
    work.mkdir(parents=True, exist_ok=True)
    results = [one(s, work, paper_gains) for s in seeds(args.seeds)]
    fmt = lambda v, f="{:.2f}": "–" if v is None else f.format(v)
    print("| seed | latency: compass, less the gyro's delay / found, ms | bias error / bound, °/s | turntable steps used | sightings used |"
          " robust typical / p95 / peak | paper typical / p95 / peak | robust with the ideal profile, typical / peak |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in results:
        reg = r["registration"]
        rob, pap, ide = reg.get("calibrated/robust", {}), reg.get("calibrated/paper", {}), reg.get("ideal/robust", {})
        print(f"| {r['seed']} | {r['latency_compass_ms']:.1f}, {r['latency_truth_ms']:.1f} / {fmt(r['latency_ms'], '{:.1f}')} |"
              f" {fmt(r['bias_error_dps'], '{:.4f}')} / {r['bias_bound_dps']:.4f} |"
              f" {r['turntable_used']}/{r['turntable']} | {r['sightings_used']}/{r['sightings']} |"
              f" {fmt(rob.get('typical_deg'))} / {fmt(rob.get('p95_deg'))} / {fmt(rob.get('peak_deg'))} |"
              f" {fmt(pap.get('typical_deg'))} / {fmt(pap.get('p95_deg'))} / {fmt(pap.get('peak_deg'))} |"
              f" {fmt(ide.get('typical_deg'))} / {fmt(ide.get('peak_deg'))} |")
    # The criteria (issue 13, "Done when"), each seed's best stabilized filter.
    lat_ok = all(r["latency_ms"] is not None and abs(r["latency_ms"] - r["latency_truth_ms"]) <= 2.0 for r in results)
    bias_ok = all(r["bias_error_dps"] is not None and r["bias_error_dps"] <= r["bias_bound_dps"] for r in results)
    steps = sum(r["turntable_used"] for r in results) / max(1, sum(r["turntable"] for r in results))
    best = []
    for r in results:
        reg = r["registration"]
        cands = [reg[k] for k in ("calibrated/robust", "calibrated/paper", "calibrated/vqf") if k in reg]
        best.append(min(cands, key=lambda x: x["typical_deg"]))
    reg_ok = all(b["typical_deg"] <= 0.3 and b["peak_deg"] <= 1.0 for b in best)
    ratio = max(r["registration"]["calibrated/paper"]["typical_deg"] / r["registration"]["calibrated/robust"]["typical_deg"]
                for r in results)
    print()
    worst_lat = max(abs((r["latency_ms"] or 1e9) - r["latency_truth_ms"]) for r in results)
    print(f"- latency within ±2 ms on every seed: {'yes' if lat_ok else 'no'} (worst {worst_lat:.1f} ms)")
    print(f"- gyro bias within max(0.01 °/s, 3 SE) of the still period's true mean on every seed: {'yes' if bias_ok else 'no'}")
    print(f"- turntable steps used: {100 * steps:.1f} % (≥ 95 % asked)")
    print(f"- best filter typical ≤ 0.3° and peak ≤ 1.0° on every seed: {'yes' if reg_ok else 'no'}"
          f" (worst typical {max(b['typical_deg'] for b in best):.2f}°, worst peak {max(b['peak_deg'] for b in best):.2f}°)")
    print(f"- paper filter's typical over ours, worst seed: {ratio:.2f} (≤ 1.5 asked)")
    if paper_gains:
        print()
        print("| seed | ours (robust) typical | paper typical at g_c = " + " / ".join(f"{g:g}" for g in paper_gains)
              + " | best g_c | best over ours |")
        print("|---:|---:|---:|---:|---:|")
        worst = 0.0
        for r in results:
            ours = r["registration"]["calibrated/robust"]["typical_deg"]
            by = r["paper_by_gain"]
            g_best = min(by, key=by.get)
            worst = max(worst, by[g_best] / ours)
            print(f"| {r['seed']} | {ours:.3f} | " + " / ".join(f"{by[g]:.3f}" for g in paper_gains)
                  + f" | {g_best:g} | {by[g_best] / ours:.2f} |")
        print(f"\n- the paper filter at each seed's best g_c (chosen with its truth), over ours, worst seed: {worst:.2f} (≤ 1.5 asked)")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
