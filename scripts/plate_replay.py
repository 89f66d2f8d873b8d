#!/usr/bin/env python3
"""Independent replay of plate layerings on the 26 published LInK alphabet solutions.

For every letter: `linksmith layers MECH --json` (plates on), then the motion is re-simulated
with `../shared/tools/lsref.py`'s own solver and every part is replayed as a rigid outline (a
bar: the segment between its holes; a plate: the convex polygon of its holes) at `--steps`
angles of the crank-angle range:

* two parts on one layer that share no joint must never overlap (separating-axis test of the
  two convex outlines, touching counts as overlap);
* a free joint's pin runs through every layer of its span; a part on one of those layers that
  does not hold the joint must never cover the pin (inside or on the outline).

lsref's own `layers` check knows only bars, so it reports links inside one plate that cross
each other (one rigid piece, not a collision); this check treats the plate as the one body it
is. Prints one JSON line per letter and a summary line; exit 1 on any violation.

    python3 scripts/plate_replay.py [--bin target/release/linksmith] [--steps 400]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SHARED = os.path.join(ROOT, "..", "shared")
sys.path.insert(0, os.path.join(SHARED, "tools"))
import lsref  # noqa: E402
import numpy as np  # noqa: E402


def hull(points):
    """Convex hull (counter-clockwise, Andrew's monotone chain) of a few points."""
    pts = sorted(set(map(tuple, points)))
    if len(pts) <= 2:
        return [np.array(p) for p in pts]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return [np.array(p) for p in lower[:-1] + upper[:-1]]


def axes(poly):
    """Edge normals of a convex outline (a segment contributes its normal and its direction)."""
    out = []
    n = len(poly)
    for i in range(n if n > 2 else 1):
        e = poly[(i + 1) % n] - poly[i]
        out.append(np.array([-e[1], e[0]]))
        if n == 2:
            out.append(e)
    return out


def overlap(a, b, tol):
    """Do two convex outlines (lists of points) overlap or touch (within `tol`)?"""
    for axis in axes(a) + axes(b):
        norm = np.linalg.norm(axis)
        if norm == 0:
            continue
        axis = axis / norm
        pa = [p @ axis for p in a]
        pb = [p @ axis for p in b]
        if max(pa) < min(pb) - tol or max(pb) < min(pa) - tol:
            return False
    return True


def covers(poly, point, tol):
    """Is `point` inside or within `tol` of the convex outline?"""
    return overlap(poly, [point], tol)


def replay(mech, layering, steps):
    a0, a1 = mech.get("crank_angle_range", [0, 2 * np.pi])
    X = lsref.simulate(mech, np.linspace(a0, a1, steps))
    if X is None:
        return ["the mechanism locks over its crank-angle range"]
    parts = layering["parts"]
    edges = [tuple(e) for e in mech["edges"]]
    lengths = [np.linalg.norm(X[0, i] - X[0, j]) for i, j in edges]
    tol = 1e-6 * float(np.median(lengths))
    bad = []
    for t in range(steps):
        outlines = [hull([X[t, j] for j in p["joints"]]) for p in parts]
        for a in range(len(parts)):
            for b in range(a + 1, len(parts)):
                pa, pb = parts[a], parts[b]
                if pa["layer"] != pb["layer"] or set(pa["joints"]) & set(pb["joints"]):
                    continue
                if overlap(outlines[a], outlines[b], tol):
                    bad.append(f"step {t}: parts {pa['joints']} and {pb['joints']} overlap on layer {pa['layer']}")
        for pin in layering.get("pins", []):
            j, (u, v) = pin["joint"], pin["span"]
            for p, outline in zip(parts, outlines):
                if j in p["joints"] or not (u <= p["layer"] <= v):
                    continue
                if covers(outline, X[t, j], tol):
                    bad.append(f"step {t}: part {p['joints']} on layer {p['layer']} covers pin {j} (span {[u, v]})")
    # Every link is in exactly one part.
    held = sorted(link for p in parts for link in p["links"])
    if held != list(range(len(edges))):
        bad.append(f"links and parts disagree: {held}")
    return bad


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "linksmith"))
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--time-limit", default="2")
    args = parser.parse_args()
    data = json.load(open(os.path.join(SHARED, "benchmarks", "link-alphabet-solutions.json")))
    total_layers = total_plates = failures = 0
    with tempfile.TemporaryDirectory() as tmp:
        for solution in data["solutions"]:
            mech = dict(solution["mechanism"])
            mech["crank_angle_range"] = solution["crank_angle_range"]
            path = os.path.join(tmp, "m.json")
            json.dump(mech, open(path, "w"))
            run = subprocess.run([args.bin, "layers", path, "--json", "--time-limit", args.time_limit],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            if run.returncode != 0:
                print(json.dumps({"letter": solution["letter"], "error": run.stderr.strip()}))
                failures += 1
                continue
            layering = json.loads(run.stdout)
            bad = replay(mech, layering, args.steps)
            plates = sum(p["kind"] == "plate" for p in layering["parts"])
            total_layers += layering["layers"]
            total_plates += plates
            failures += bool(bad)
            print(json.dumps({"letter": solution["letter"], "layers": layering["layers"], "plates": plates,
                              "parts": len(layering["parts"]), "violations": bad[:5], "violation_count": len(bad)}))
    print(json.dumps({"letters": len(data["solutions"]), "total_layers": total_layers, "plates": total_plates,
                      "letters_with_violations": failures, "steps": args.steps}))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
