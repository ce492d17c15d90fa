#!/usr/bin/env python3
"""The robust filter's parameters chosen without the trial they are scored on (issue 13).

BROAD's TCM2-style logs (../shared/data/broad/*.tcm2.log.gz): for each of the six
undisturbed rotation trials in turn, the filter's parameters are fitted on the other 19
trials (a coordinate search from the defaults, multiplying each parameter by 2 or 1/2
while the mean total RMSE over those 19 falls), then scored on the left-out trial. The
mean of the six left-out scores is what the filter would do on a rotation trial it was
never given.

    cargo build --release && python3 tools/broad_cv.py [--data DIR] [--json OUT]
"""
import argparse
import concurrent.futures
import json
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release" / "sightline"

# What the search may change (the robust filter's compass-fusion parameters; the rest
# describe disturbances the rotation trials do not have).
PARAMS = {
    "compass_heading_tau_rest_s": 0.6,
    "compass_heading_tau_moving_s": 6.0,
    "compass_tilt_tau_rest_s": 0.6,
    "compass_tilt_tau_moving_s": 3.0,
    "motion_scale_dps": 20.0,
    "huber_deg": 4.0,
    "bias_integral_tau_s": 10.0,
}


def rmse(log, params):
    args = [str(BIN), "replay", str(log), "--filter", "robust", "--json"]
    for k, v in params.items():
        args += ["--robust", f"{k}={v}"]
    out = subprocess.run(args, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{' '.join(args)}: {out.stderr.strip()}")
    return json.loads(out.stdout)["broad"]["total_deg"]


def mean_rmse(logs, params, pool):
    return sum(pool.map(lambda log: rmse(log, params), logs)) / len(logs)


def fit(logs, pool, passes=2):
    params = dict(PARAMS)
    best = mean_rmse(logs, params, pool)
    for _ in range(passes):
        improved = False
        for name in PARAMS:
            for factor in (0.5, 2.0):
                trial = dict(params, **{name: params[name] * factor})
                score = mean_rmse(logs, trial, pool)
                if score < best - 1e-4:
                    params, best, improved = trial, score, True
        if not improved:
            break
    return params, best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "broad"))
    ap.add_argument("--json")
    args = ap.parse_args()
    if not BIN.exists():
        sys.exit(f"{BIN}: build it first (cargo build --release)")
    logs = sorted(pathlib.Path(args.data).glob("*.tcm2.log.gz"))
    if len(logs) != 20:
        sys.exit(f"{args.data}: expected BROAD's 20 TCM2-style logs, found {len(logs)}")
    rotation = [l for l in logs if "_rotation" in l.name]
    results = []
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        defaults = {l.name: rmse(l, PARAMS) for l in rotation}
        for held in rotation:
            train = [l for l in logs if l != held]
            params, train_score = fit(train, pool)
            score = rmse(held, params)
            results.append({"held_out": held.name, "score_deg": score, "default_deg": defaults[held.name],
                            "train_mean_deg": train_score, "params": params})
            print(f"{held.name}: {score:.2f}° left out (defaults {defaults[held.name]:.2f}°; "
                  f"the other 19 {train_score:.2f}°) with {params}", flush=True)
    mean = sum(r["score_deg"] for r in results) / len(results)
    mean_default = sum(r["default_deg"] for r in results) / len(results)
    print(f"\nmean total RMSE on the left-out rotation trials: {mean:.2f}° "
          f"(the defaults on the same trials: {mean_default:.2f}°; issue 13 asks 2.0° or better)")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
