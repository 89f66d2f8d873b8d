#!/usr/bin/env python3
"""Write the `benchmarks/shapes` suite: ten target curves of LinkSmith's own, each from a
closed-form equation, so `linksmith eval --suite benchmarks/shapes` works from a clone.

    python3 scripts/make_shapes.py        # rewrites benchmarks/shapes/*.csv

Eight closed paths and two open strokes, 120 points each, about -2..2. They are not the
paper's benchmarks (micp8 and the LINK-ABC alphabet are read from ../shared for
measurement only); they cover the kinds of path users ask for: a straight stretch with a
return (D), a cusp (heart, teardrop), a self-crossing (figure eight), a dwell-like flat
(bean), nearly circular (egg), three lobes, and open arcs.
"""
import math
import os

N = 120
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benchmarks", "shapes")


def closed(f):
    return [f(2 * math.pi * i / N) for i in range(N)]


def open_stroke(f):
    return [f(i / (N - 1)) for i in range(N)]


SHAPES = {
    # A straight stretch closed by an arc: the classic straight-line-linkage path.
    "d-shape": closed(lambda t: (2 * math.cos(t), 0.55 * math.sin(t) if math.sin(t) > 0 else 0.04 * math.sin(t))),
    "egg": closed(lambda t: (1.6 * math.cos(t) * (1 + 0.18 * math.cos(t)), 1.1 * math.sin(t))),
    "figure-eight": closed(lambda t: (1.8 * math.sin(t), 0.9 * math.sin(t) * math.cos(t) * 2)),
    "heart": closed(lambda t: (0.11 * 16 * math.sin(t) ** 3,
                               0.11 * (13 * math.cos(t) - 5 * math.cos(2 * t) - 2 * math.cos(3 * t) - math.cos(4 * t)))),
    "limacon": closed(lambda t: ((0.8 + 1.2 * math.cos(t)) * math.cos(t), (0.8 + 1.2 * math.cos(t)) * math.sin(t))),
    # Kidney bean: the top dips between two shoulders.
    "bean": closed(lambda t: (1.7 * math.cos(t), 0.9 * math.sin(t) - 0.6 * max(0.0, math.sin(t)) ** 3)),
    "teardrop": closed(lambda t: (1.8 * math.sin(t / 2) ** 2 - 0.9, 1.1 * math.sin(t) * math.sin(t / 2))),
    "three-lobes": closed(lambda t: ((1.4 + 0.35 * math.cos(3 * t)) * math.cos(t), (1.4 + 0.35 * math.cos(3 * t)) * math.sin(t))),
    "arc": open_stroke(lambda s: (2 * math.cos(math.pi * (0.15 + 0.7 * s)), 2 * math.sin(math.pi * (0.15 + 0.7 * s)) - 1)),
    "s-stroke": open_stroke(lambda s: (3.6 * s - 1.8, 0.8 * math.sin(2 * math.pi * s))),
}


def main():
    os.makedirs(OUT, exist_ok=True)
    for name, points in SHAPES.items():
        with open(os.path.join(OUT, f"{name}.csv"), "w") as f:
            f.write("x,y\n")
            for x, y in points:
                f.write(f"{x:.6f},{y:.6f}\n")
    print(f"wrote {len(SHAPES)} curves to {os.path.normpath(OUT)}")


if __name__ == "__main__":
    main()
