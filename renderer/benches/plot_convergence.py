#!/usr/bin/env python3
"""Plots `dusk-render sky-convergence`'s CSV: error against time per
evaluation, log-log, one line per method.

    .venv/bin/python renderer/benches/plot_convergence.py out/sky_convergence.csv out/sky_convergence.png
"""

from __future__ import annotations

import csv
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(argv: list[str]) -> int:
    source, target = Path(argv[0]), Path(argv[1])
    rows = list(csv.DictReader(source.open()))
    by_method: dict[str, list[dict[str, str]]] = defaultdict(list)
    for row in rows:
        by_method[row["method"]].append(row)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharex=True)
    panels = [
        ("max_rel_lum_day", "max relative luminance error, sun ≥ 3°"),
        ("p95_rel_lum_twilight", "95th percentile relative luminance error, twilight"),
    ]
    for ax, (column, title) in zip(axes, panels):
        for method, points in by_method.items():
            x = [float(p["ns_per_eval"]) for p in points]
            y = [max(float(p[column]), 1e-7) for p in points]
            labels = [
                f"{p['view']}×{p['light']}" if p["light"] != "0" else p["view"]
                for p in points
            ]
            ax.loglog(x, y, marker="o", label=method)
            for xi, yi, label in zip(x, y, labels):
                ax.annotate(
                    label,
                    (xi, yi),
                    textcoords="offset points",
                    xytext=(4, 4),
                    fontsize=7,
                )
        ax.axhline(
            0.01 if column.endswith("day") else 0.03,
            color="grey",
            linestyle="--",
            linewidth=0.8,
        )
        ax.set_xlabel("nanoseconds per sky evaluation (one thread)")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", linewidth=0.3)
        ax.legend()
    fig.suptitle(
        "dusk sky integrators: error against run time (reference: 2048 graded steps, exact light depth)"
    )
    fig.tight_layout()
    fig.savefig(target, dpi=110)
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
