#!/usr/bin/env python3
"""Throughput of ``linksmith.simulate`` and ``linksmith.simulate_with_grad`` from Python,
with pylinkage stepping the same mechanisms for comparison.

    python python/benchmarks/simulate_bench.py [--atlas DIR] [--json]

Mechanisms come from an atlas (``--atlas DIR``, opened with ``linksmith.Atlas.open``; by
default a 3000-mechanism atlas, seed 0, generated into a temporary directory with
``linksmith.Atlas.generate``), taken evenly spaced over it: 300 and 1500 of them
(``--sizes``), each at 2000 crank angles over a full turn (``--angles``).

What is measured, each the median of 3 repetitions (``--reps``) after one small warm-up
call:

* ``simulate``: the wall time of ``linksmith.simulate(mechanisms, angles)`` as Python sees
  it, from the list of ``Mechanism`` objects to the finished ``[B, n, T, 2]`` float64
  numpy array (padded with NaN to the largest joint count), conversion included.
* ``simulate_with_grad``: ``linksmith.simulate_with_grad(mechanisms, angles,
  loss="chamfer", curve=...)``, the Chamfer distance from each target path to a 200-point
  ellipse and its gradient with respect to every joint position.
* ``numpy_full``: for scale, ``np.full`` of an array the size of ``simulate``'s result (the
  cost of just allocating and writing that much memory).
* ``pylinkage_step`` / ``pylinkage_step_fast``: pylinkage (pure Python unless numba is
  installed) stepping a subset (30 mechanisms, ``--pylinkage``) through the same 2000
  angles, built with ``linksmith.to_pylinkage(mechanism, angles)`` (not timed); the rate
  is per joint-solve, so it extrapolates to any count.

**Joint-solves** = the sum over the mechanisms of their non-ground joints (every joint
placed at each angle: the crank tip and every dyad joint; ground joints are not counted)
times the number of angles. Rates are joint-solves per second of wall time.

**Threads**: LinkSmith's batch calls run on a rayon pool. Each setting runs in a fresh
subprocess: ``threads=1`` with ``RAYON_NUM_THREADS=1`` (that rate *is* the per-core rate),
``threads=N`` with ``RAYON_NUM_THREADS=N`` for the N cores this process may use (its
per-core rate is the rate divided by N). pylinkage is single-threaded (per core = rate).

Prints a table; with ``--json`` one JSON line per figure instead:
``{"bench": "python_simulate", "metric": ..., "value": ..., "unit": ..., ...parameters}``.
The machine's load average at the start is recorded: figures from a shared, busy machine
are lower bounds.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import linksmith
import numpy as np

BENCH = "python_simulate"
CURVE_POINTS = 200


def cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def select(atlas: linksmith.Atlas, count: int) -> list:
    """``count`` mechanisms evenly spaced over the atlas (every joint count mixed in)."""
    if count > len(atlas):
        raise SystemExit(f"the atlas has {len(atlas)} mechanisms, {count} were asked for")
    return [atlas[int(k)] for k in np.linspace(0, len(atlas) - 1, count).round()]


def joint_solves(mechanisms: list, steps: int) -> int:
    """Joints placed over ``steps`` angles: every non-ground joint at every angle."""
    return sum(m.joints - sum(m.ground) for m in mechanisms) * steps


def angles_of(count: int) -> np.ndarray:
    """``count`` crank angles over a full turn, both ends included."""
    return np.linspace(0.0, 2.0 * np.pi, count)


def chamfer_curve() -> np.ndarray:
    """The curve the Chamfer loss measures against."""
    t = np.linspace(0.0, 2.0 * np.pi, CURVE_POINTS, endpoint=False)
    return np.c_[np.cos(t), 0.6 * np.sin(t)]


def median_time(run, reps: int) -> float:
    """Median wall time of ``run()`` over ``reps`` calls (its result dropped each time)."""
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - start)
        del result
    return statistics.median(times)


def locked_count(positions: np.ndarray, mechanisms: list) -> int:
    """Mechanisms with NaN among their own joints (they lock within the angles)."""
    return sum(bool(np.isnan(positions[b, : m.joints]).any()) for b, m in enumerate(mechanisms))


def worker(args: argparse.Namespace) -> None:
    """Times the LinkSmith calls in this process (its rayon pool as the environment sets
    it) and prints them as one JSON object."""
    atlas = linksmith.Atlas.open(args.atlas, verify=False)
    angles = angles_of(args.angles)
    curve = chamfer_curve()
    rows = []
    for size in args.sizes:
        mechanisms = select(atlas, size)
        solves = joint_solves(mechanisms, len(angles))
        # Warm-up: the thread pool, the code paths.
        linksmith.simulate(mechanisms[:10], angles)
        linksmith.simulate_with_grad(mechanisms[:10], angles, loss="chamfer", curve=curve)
        positions = linksmith.simulate(mechanisms, angles)
        locked = locked_count(positions, mechanisms)
        shape = positions.shape
        del positions
        simulate_s = median_time(lambda m=mechanisms: linksmith.simulate(m, angles), args.reps)
        grad_s = median_time(
            lambda m=mechanisms: linksmith.simulate_with_grad(
                m, angles, loss="chamfer", curve=curve
            ),
            args.reps,
        )
        full_s = median_time(lambda s=shape: np.full(s, np.nan), args.reps)
        common = {"mechanisms": size, "joint_solves": solves, "locked": locked}
        rows.append({"function": "simulate", "wall_s": simulate_s, **common})
        rows.append({"function": "simulate_with_grad", "wall_s": grad_s, **common})
        rows.append(
            {
                "function": "numpy_full",
                "wall_s": full_s,
                "output_shape": list(shape),
                "output_mb": round(math.prod(shape) * 8 / 1e6, 1),
                **common,
            }
        )
    print(json.dumps(rows))


def run_worker(args: argparse.Namespace, threads: int) -> list:
    """The worker's rows, run in a subprocess with ``RAYON_NUM_THREADS=threads``."""
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    command = [
        sys.executable,
        os.path.abspath(__file__),
        "--worker",
        "--atlas",
        args.atlas,
        "--angles",
        str(args.angles),
        "--reps",
        str(args.reps),
        "--sizes",
        ",".join(map(str, args.sizes)),
    ]
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"the benchmark worker failed:\n{done.stderr}")
    rows = json.loads(done.stdout.strip().splitlines()[-1])
    for row in rows:
        row["threads"] = threads
    return rows


def pylinkage_rows(args: argparse.Namespace, atlas: linksmith.Atlas) -> list:
    """pylinkage's ``step`` and ``step_fast`` over a subset, and how far its paths are from
    LinkSmith's (relative to each mechanism's size)."""
    try:
        import pylinkage
    except ImportError:
        note("pylinkage is not installed: skipping its figures (pip install pylinkage)")
        return []
    import importlib.util

    angles = angles_of(args.angles)
    steps = len(angles)
    linkages, mechanisms, skipped = [], [], 0
    build_start = time.perf_counter()
    for mechanism in select(atlas, min(args.pylinkage, len(atlas))):
        try:
            linksmith.to_pylinkage(mechanism, angles)
        except ValueError:  # it locks within the angles
            skipped += 1
            continue
        mechanisms.append(mechanism)
    build_s = (time.perf_counter() - build_start) / max(len(mechanisms), 1)
    if not mechanisms:
        return []
    expected = [linksmith.simulate(m, angles)[0] for m in mechanisms]
    solves = joint_solves(mechanisms, steps)
    numba = importlib.util.find_spec("numba") is not None
    rows = []
    for function, stepper in (
        ("pylinkage_step", lambda linkage: np.array(list(linkage.step(steps)), dtype=float)),
        ("pylinkage_step_fast", lambda linkage: np.asarray(linkage.step_fast(steps))),
    ):
        times, worst = [], 0.0
        for _ in range(args.reps):
            linkages = [linksmith.to_pylinkage(m, angles) for m in mechanisms]
            start = time.perf_counter()
            paths = [stepper(linkage) for linkage in linkages]
            times.append(time.perf_counter() - start)
            for got, want in zip(paths, expected):
                gap = np.nanmax(np.abs(got.transpose(1, 0, 2) - want))
                worst = max(worst, float(gap) / max(float(np.abs(want).max()), 1.0))
        rows.append(
            {
                "function": function,
                "threads": 1,
                "mechanisms": len(mechanisms),
                "joint_solves": solves,
                "wall_s": statistics.median(times),
                "skipped_locking": skipped,
                "max_relative_gap": worst,
                "pylinkage": pylinkage.__version__,
                "numba": numba,
                "to_pylinkage_s_per_mechanism": build_s,
            }
        )
    return rows


def note(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def figures(rows: list, args: argparse.Namespace, context: dict) -> list:
    """The JSON figures of the rows."""
    out = []
    for row in rows:
        params = {k: v for k, v in row.items() if k != "wall_s"}
        params.update(angles=args.angles, reps=args.reps, **context)
        function, threads = row["function"], row["threads"]
        base = {"bench": BENCH}
        out.append(
            {**base, "metric": f"{function}_wall_s", "value": row["wall_s"], "unit": "s", **params}
        )
        if function == "numpy_full":
            continue
        rate = row["joint_solves"] / row["wall_s"]
        out.append(
            {
                **base,
                "metric": f"{function}_joint_solves_per_s",
                "value": rate,
                "unit": "joint-solves/s",
                **params,
            }
        )
        out.append(
            {
                **base,
                "metric": f"{function}_joint_solves_per_s_per_core",
                "value": rate / threads,
                "unit": "joint-solves/s/core",
                **params,
            }
        )
    return out


def table(rows: list, args: argparse.Namespace, context: dict) -> str:
    """The rows as a readable table."""
    lines = [
        (
            f"linksmith {context['linksmith']} on {context['cores']} cores (load average "
            f"{context['load_avg_1m']:.2f} at the start), {args.angles} angles, median of "
            f"{args.reps}; atlas {context['atlas']}"
        ),
        "joint-solves = non-ground joints x angles; M = millions",
        "",
        (
            f"{'function':<22}{'threads':>8}{'mechs':>7}{'M solves':>10}{'wall s':>10}"
            f"{'M solves/s':>12}{'per core':>10}"
        ),
    ]
    for row in rows:
        solves = row["joint_solves"] / 1e6
        if row["function"] == "numpy_full":
            extra = f"   (np.full of the {row['output_mb']:.0f} MB result)"
            lines.append(
                f"{row['function']:<22}{row['threads']:>8}{row['mechanisms']:>7}{'':>10}"
                f"{row['wall_s']:>10.3f}{extra}"
            )
            continue
        rate = row["joint_solves"] / row["wall_s"] / 1e6
        lines.append(
            f"{row['function']:<22}{row['threads']:>8}{row['mechanisms']:>7}{solves:>10.2f}"
            f"{row['wall_s']:>10.3f}{rate:>12.3f}{rate / row['threads']:>10.3f}"
        )
    py = [r for r in rows if r["function"].startswith("pylinkage")]
    if py:
        r = py[0]
        lines += [
            "",
            (
                f"pylinkage {r['pylinkage']} (numba: {r['numba']}): paths within "
                f"{max(p['max_relative_gap'] for p in py):.1e} of LinkSmith's (relative); "
                f"{r['skipped_locking']} mechanisms skipped (locking); to_pylinkage "
                f"{r['to_pylinkage_s_per_mechanism'] * 1e3:.1f} ms per mechanism (not timed)"
            ),
        ]
    return "\n".join(lines)


def parse(argv: list) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--atlas", help="atlas directory (default: generate 3000 mechanisms)")
    parser.add_argument("--json", action="store_true", help="one JSON line per figure")
    parser.add_argument("--angles", type=int, default=2000, help="crank angles (2000)")
    parser.add_argument("--reps", type=int, default=3, help="repetitions, median taken (3)")
    parser.add_argument(
        "--sizes",
        type=lambda s: [int(v) for v in s.split(",")],
        default=[300, 1500],
        help="mechanism counts, comma-separated (300,1500)",
    )
    parser.add_argument(
        "--pylinkage", type=int, default=30, help="mechanisms pylinkage steps (30; 0: none)"
    )
    parser.add_argument(
        "--threads",
        type=lambda s: [int(v) for v in s.split(",")],
        default=None,
        help="rayon thread counts, comma-separated (1 and all cores)",
    )
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def main(argv: list) -> int:
    args = parse(argv)
    if args.worker:
        worker(args)
        return 0
    available = cores()
    threads = args.threads or sorted({1, available})
    context = {
        "cores": available,
        "load_avg_1m": round(os.getloadavg()[0], 2),
        "linksmith": linksmith.__version__,
    }
    with tempfile.TemporaryDirectory(prefix="linksmith-bench-") as scratch:
        if args.atlas is None:
            args.atlas = os.path.join(scratch, "atlas")
            note("generating a 3000-mechanism atlas (seed 0) ...")
            linksmith.Atlas.generate(args.atlas, 3000, seed=0)
            context["atlas"] = "generated: 3000 mechanisms, seed 0"
        else:
            context["atlas"] = os.path.abspath(args.atlas)
        atlas = linksmith.Atlas.open(args.atlas)
        rows = []
        for count in threads:
            note(f"linksmith, {count} thread(s) ...")
            rows += run_worker(args, count)
        if args.pylinkage > 0:
            note(f"pylinkage, {args.pylinkage} mechanisms ...")
            rows += pylinkage_rows(args, atlas)
    if args.json:
        for figure in figures(rows, args, context):
            print(json.dumps(figure))
    else:
        print(table(rows, args, context))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
