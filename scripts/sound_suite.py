#!/usr/bin/env python3
"""Run `linksmith synth --json` on every curve of a benchmark suite and re-check each result
independently with `../shared/tools/lsref.py` (re-simulation and re-scoring, and `sound`: full
turn at 100,000 angles, transmission angle, extent), then print a summary as JSON.

    python3 scripts/sound_suite.py micp8 --out /tmp/run -- --max-extent 3 --min-transmission 15 --front --seed 1
    python3 scripts/sound_suite.py alphabet --out /tmp/run -- --seed 1

Everything after `--` goes to `linksmith synth`. OD/CD are in the curves' own units (micp8) or
normalised by the letter's RMS radius (the alphabet letters have unit RMS radius).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SHARED = os.path.join(ROOT, "..", "shared")
sys.path.insert(0, os.path.join(SHARED, "tools"))
import lsref  # noqa: E402
import numpy as np  # noqa: E402

CLOSED_LETTERS = set("ABDOPQ")


def suite_curves(name, out):
    """(curve name, csv path, closed or None) for every curve of the suite."""
    if name == "micp8":
        folder = os.path.join(SHARED, "benchmarks", "micp8")
        return [(f[:-4], os.path.join(folder, f), True) for f in sorted(os.listdir(folder)) if f.endswith(".csv")]
    data = json.load(open(os.path.join(SHARED, "benchmarks", "alphabet.json")))
    curves = []
    for letter in data["letters"]:
        path = os.path.join(out, f"letter-{letter}.csv")
        with open(path, "w") as f:
            for x, y in data["curves"][letter]:
                f.write(f"{x},{y}\n")
        curves.append((letter, path, letter in CLOSED_LETTERS))
    return curves


def quantile(values, q):
    """The q-quantile by linear interpolation between order statistics (numpy's default)."""
    return float(np.quantile(np.asarray(values, dtype=float), q))


def sound(solution, target):
    """(turns at 100k angles, min transmission at 4000 angles, extent) by lsref's own code."""
    m = solution["mechanism"]
    a0, a1 = m.get("crank_angle_range", [0, 2 * np.pi])
    turns = lsref.simulate(m, np.linspace(a0, a1, 100000)) is not None
    X, worst = lsref.joint_angles(m, np.linspace(a0, a1, 4000))
    if X is None:
        return False, 0.0, float("inf")
    return turns, min(worst) if worst else 90.0, lsref.extent_ratio(X, target)


def main():
    argv = sys.argv[1:]
    extra = []
    if "--" in argv:
        extra = argv[argv.index("--") + 1:]
        argv = argv[: argv.index("--")]
    parser = argparse.ArgumentParser()
    parser.add_argument("suite", choices=["micp8", "alphabet"])
    parser.add_argument("--out", required=True)
    parser.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "linksmith"))
    parser.add_argument("--only", default=None, help="comma-separated curve names to run (default: all)")
    parser.add_argument("--best-only", action="store_true",
                        help="re-check only each curve's best solution (faster; the summary's soundness covers only those)")
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    rows = []
    only = set(args.only.split(",")) if args.only else None
    for name, path, closed in suite_curves(args.suite, args.out):
        if only is not None and name not in only:
            continue
        out_json = os.path.join(args.out, f"{name}.json")
        cmd = [args.bin, "synth", "--target", path, "--json", "--out", os.path.join(args.out, name),
               "--closed" if closed else "--open"] + extra
        started = time.monotonic()
        run = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wall = time.monotonic() - started
        if run.returncode != 0:
            print(f"{name}: synth failed: {run.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
            rows.append({"curve": name, "failed": True})
            continue
        open(out_json, "w").write(run.stdout)
        result = json.loads(run.stdout)
        target = lsref._load_curve(path)
        entries = []
        for kind, sols in (("solution", result["solutions"]), ("front", result.get("front", []))):
            if args.best_only:
                sols = sols[:1] if kind == "solution" else []
            for sol in sols:
                check = lsref.verify_solution(target, sol, closed)
                turns, trans, extent = sound(sol, target)
                entries.append({
                    "kind": kind, "joints": len(sol["mechanism"]["positions"]),
                    "cd": None if check is None else check[0], "od": None if check is None else check[1],
                    "reported_od": sol["od"], "turns": turns, "min_transmission": trans, "extent": extent,
                    "reported_transmission": sol.get("min_transmission_deg"),
                    "reported_extent": sol.get("extent_ratio"),
                })
        best = entries[0]
        small = [e for e in entries if e["joints"] <= 7 and e["od"] is not None]
        row = {
            "curve": name, "cd": best["cd"], "od": best["od"], "joints": best["joints"],
            "seconds": result["timings"]["total_s"], "wall_seconds": wall,
            "all_turn": all(e["turns"] for e in entries),
            "worst_transmission": min(e["min_transmission"] for e in entries),
            "worst_extent": max(e["extent"] for e in entries),
            "entries": len(entries),
            "best_small_od": min(e["od"] for e in small) if small else None,
            "best_small_joints": min(small, key=lambda e: e["od"])["joints"] if small else None,
        }
        rows.append(row)
        print(json.dumps(row), file=sys.stderr)
    ok = [r for r in rows if not r.get("failed")]
    small = [r["best_small_od"] for r in ok if r["best_small_od"] is not None]
    summary = {
        "suite": args.suite, "flags": " ".join(extra), "curves": len(rows), "failed": len(rows) - len(ok),
        "mean_cd": statistics.mean(r["cd"] for r in ok) if ok else None,
        "mean_od": statistics.mean(r["od"] for r in ok) if ok else None,
        "median_seconds": statistics.median(r["seconds"] for r in ok) if ok else None,
        "p90_seconds": quantile([r["seconds"] for r in ok], 0.9) if ok else None,
        "median_wall_seconds": statistics.median(r["wall_seconds"] for r in ok) if ok else None,
        "entries": sum(r["entries"] for r in ok),
        "all_turn_100k": all(r["all_turn"] for r in ok),
        "worst_transmission_deg": min(r["worst_transmission"] for r in ok) if ok else None,
        "worst_extent": max(r["worst_extent"] for r in ok) if ok else None,
        "mean_best_front_le7_od": statistics.mean(small) if small else None,
        "front_le7_curves": len(small),
        "rows": rows,
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
