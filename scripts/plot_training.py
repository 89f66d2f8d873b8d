#!/usr/bin/env python3
"""Plot validation curves from `linksmith train` logs (log.csv in each model directory).

    python3 scripts/plot_training.py --out docs/img/ablation.png \
        ghop=/path/to/ablation-ghop gcn=/path/to/ablation-gcn gin=/path/to/ablation-gin

Needs matplotlib (`pip install matplotlib`); a documentation aid, not part of the product.
"""
import argparse
import csv
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    with open(os.path.join(path, "log.csv")) as f:
        return list(csv.DictReader(f))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("runs", nargs="+", help="label=model_dir")
    parser.add_argument("--out", required=True)
    parser.add_argument("--title", default="Validation CLIP(full curve, mechanism) loss")
    args = parser.parse_args()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for run in args.runs:
        label, path = run.split("=", 1)
        rows = read(path)
        steps = [int(r["step"]) for r in rows]
        axes[0].plot(steps, [float(r["clip_full_mechanism"]) for r in rows], label=label, marker="o", ms=3)
        axes[1].plot(steps, [float(r["recall_full_at_10"]) for r in rows], label=label, marker="o", ms=3)
    axes[0].set_title(args.title, fontsize=10)
    axes[0].set_xlabel("training step")
    axes[0].set_ylabel("loss (lower is better)")
    axes[1].set_title("Validation recall@10 of the true mechanism (2048 rows)", fontsize=10)
    axes[1].set_xlabel("training step")
    axes[1].set_ylabel("recall@10")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    tmp = args.out + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
