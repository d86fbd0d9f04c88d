#!/usr/bin/env python3
"""Plots `dusk-render convergence` CSVs: true and estimated RMSE against
render time, log-log, one panel per scene.

    .venv/bin/python renderer/benches/plot_sample_convergence.py OUT.png A.csv [B.csv ...]
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(argv: list[str]) -> int:
    target, sources = Path(argv[0]), [Path(a) for a in argv[1:]]
    fig, axes = plt.subplots(
        1, len(sources), figsize=(5.5 * len(sources), 4.5), squeeze=False
    )
    for ax, source in zip(axes[0], sources):
        rows = sorted(csv.DictReader(source.open()), key=lambda r: float(r["seconds"]))
        seconds = [float(r["seconds"]) for r in rows]
        ax.loglog(
            seconds,
            [float(r["true_rmse"]) for r in rows],
            marker="o",
            label="true RMSE",
        )
        ax.loglog(
            seconds,
            [float(r["estimated_rmse"]) for r in rows],
            marker="x",
            linestyle="--",
            label="estimated",
        )
        for r, s in zip(rows, seconds):
            ax.annotate(
                f"aa {r['aa']}, g {r['glossy_samples']}",
                (s, float(r["true_rmse"])),
                textcoords="offset points",
                xytext=(4, 4),
                fontsize=7,
            )
        ax.set_title(source.stem.replace("convergence_", ""), fontsize=10)
        ax.set_xlabel("seconds per frame (2 threads)")
        ax.set_ylabel("RMSE, linear radiance")
        ax.grid(True, which="both", linewidth=0.3)
        ax.legend()
    fig.suptitle("dusk: error against render time, and the renderer's own estimate")
    fig.tight_layout()
    fig.savefig(target, dpi=110)
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
