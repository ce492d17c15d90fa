#!/usr/bin/env python3
"""The results page's numbers: the paper's three-mode comparison on the simulated rig.

For each seed: simulate the calibration scenario, `sightline calibrate` it, simulate a
120 s session of the same rig (head pans up to 100 deg/s), `sightline eval --json` it
with the profile. Prints a Markdown table over the seeds; `--figures DIR` also writes
seed 1's plots there; `--long` adds the 5-hour soak (`simulate --scenario long`) with
its error per 10 minutes.

    cargo build --release && python3 tools/results.py --seeds 5 --figures docs/figures --long
"""
import argparse
import json
import pathlib
import subprocess
import tempfile


def sh(*args):
    return subprocess.run([str(a) for a in args], check=True, capture_output=True, text=True)


def main():
    here = pathlib.Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=str(here / "target" / "release" / "sightline"))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--figures")
    ap.add_argument("--long", action="store_true")
    args = ap.parse_args()
    b = args.bin
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for seed in range(1, args.seeds + 1):
            cal, prof, ses = tmp / "cal.log.gz", tmp / f"p{seed}.toml", tmp / "s.log.gz"
            sh(b, "simulate", "--scenario", "calibration", "--seed", seed, "--out", cal)
            sh(b, "calibrate", cal, "--out", prof)
            sh(b, "simulate", "--scenario", "session", "--seed", seed, "--out", ses)
            extra = ["--plots", args.figures] if (args.figures and seed == 1) else []
            j = json.loads(sh(b, "eval", ses, "--calibration", prof, "--json", *extra).stdout)
            for r in j["runs"]:
                key = r["mode"] if r["mode"] != "stabilized" else f"stabilized ({r['filter']})"
                runs.setdefault(key, []).append(r["registration"])
        print(f"Registration error on the simulated rig, {args.seeds} seeds × 120 s, 60 Hz frames "
              "seen one frame after rendering, every landmark in the 40° view (degrees):\n")
        print("| mode | typical (median) | p95 | p99 | peak | RMS |")
        print("|---|---:|---:|---:|---:|---:|")
        for key, rs in runs.items():
            mean = lambda k: sum(r[k] for r in rs) / len(rs)
            worst = lambda k: max(r[k] for r in rs)
            print(f"| {key} | {mean('typical_deg'):.3f} (worst {worst('typical_deg'):.3f}) | {mean('p95_deg'):.3f} | "
                  f"{mean('p99_deg'):.3f} | {mean('peak_deg'):.3f} (worst {worst('peak_deg'):.3f}) | {mean('rms_deg'):.3f} |")
        if args.long:
            cal, prof, lg = tmp / "cal.log.gz", tmp / "p1.toml", tmp / "long.log.gz"
            sh(b, "simulate", "--scenario", "long", "--seed", 1, "--out", lg)
            out = subprocess.run(["/usr/bin/time", "-v", b, "eval", lg, "--calibration", prof, "--json"],
                                 check=True, capture_output=True, text=True)
            rss = next(l for l in out.stderr.splitlines() if "Maximum resident" in l).split()[-1]
            j = json.loads(out.stdout)
            rep = subprocess.run(["/usr/bin/time", "-v", b, "replay", lg, "--calibration", prof],
                                 check=True, capture_output=True, text=True)
            rss_replay = next(l for l in rep.stderr.splitlines() if "Maximum resident" in l).split()[-1]
            print(f"\nThe 5-hour `long` scenario (seed 1, its distortion drifting 6°/h, calibrated once "
                  f"at the start): eval peak memory {int(rss) // 1024} MB (it keeps every error for the "
                  f"percentiles), replay {int(rss_replay) // 1024} MB. Per hour (typical / peak):\n")
            keys = [r for r in j["runs"]]
            print("| hour | " + " | ".join(r["mode"] if r["mode"] != "stabilized" else f"stabilized ({r['filter']})" for r in keys) + " |")
            print("|---|" + "---:|" * len(keys))
            for hour in range(5):
                cells = []
                for r in keys:
                    iv = [x for x in r["intervals"] if hour * 3600 <= x["t0_s"] < (hour + 1) * 3600]
                    if not iv:
                        cells.append("-")
                        continue
                    med = sorted(x["typical_deg"] for x in iv)[len(iv) // 2]
                    cells.append(f"{med:.2f} / {max(x['peak_deg'] for x in iv):.2f}")
                print(f"| {hour}–{hour + 1} h | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
