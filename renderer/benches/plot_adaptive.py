#!/usr/bin/env python3
"""Plots `dusk-render convergence --targets` CSVs: true RMSE against render
cost for fixed pass counts (one line per aa) and adaptive sampling (one line
per aa×minPasses-maxPasses, a point per target), one panel per frame, with
today's fixed setting (aa 3, 2 passes) marked and the 1.1× line drawn.
The cost axis is rays cast (primary, shadow, reflected, refracted), which
render time follows in one scene; wall seconds on a shared machine are too
noisy to compare runs a few seconds long (they are in the CSV).

    .venv/bin/python renderer/benches/plot_adaptive.py OUT.png A.csv [B.csv ...]
"""

from __future__ import annotations

import csv
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

Row = dict[str, str]


def series(rows: list[Row]) -> dict[str, list[Row]]:
    """Rows grouped into lines: fixed by aa, adaptive by aa and bounds."""
    lines: dict[str, list[Row]] = defaultdict(list)
    for r in rows:
        if r["kind"] == "fixed":
            lines[f"fixed aa {r['aa']}"].append(r)
        else:
            key = f"adaptive aa {r['aa']}, passes {r['min_passes']}-{r['max_passes']}"
            lines[key].append(r)
    return lines


def cost(r: Row) -> float:
    """Millions of rays the run cast."""
    return float(r["rays"]) / 1e6


def panel(ax: plt.Axes, source: Path) -> None:
    rows = list(csv.DictReader(source.open()))
    for name, line in series(rows).items():
        line.sort(key=lambda r: cost(r))
        fixed = name.startswith("fixed")
        ax.loglog(
            [cost(r) for r in line],
            [float(r["true_rmse"]) for r in line],
            marker="o" if fixed else "s",
            linestyle="-" if fixed else "--",
            label=name,
        )
        for r in line:
            label = f"{r['passes']}" if fixed else f"{float(r['target']):g}"
            ax.annotate(
                label,
                (cost(r), float(r["true_rmse"])),
                textcoords="offset points",
                xytext=(3, 3),
                fontsize=6,
            )
    today = [
        r
        for r in rows
        if r["kind"] == "fixed" and r["aa"] == "3" and r["passes"] == "2"
    ]
    if today:
        t = today[0]
        ax.axhline(
            1.1 * float(t["true_rmse"]), color="grey", linewidth=0.8, linestyle=":"
        )
        ax.plot(
            cost(t),
            float(t["true_rmse"]),
            marker="*",
            markersize=12,
            color="black",
            linestyle="none",
            label="today: aa 3 × 2 passes (1.1× dotted)",
        )
    ax.set_title(
        f"cityscape frame {rows[0]['frame']} (time {float(rows[0]['time']):.2f} h)",
        fontsize=10,
    )
    ax.set_xlabel("million rays per frame (render time follows)")
    ax.set_ylabel("true RMSE, linear radiance")
    ax.grid(True, which="both", linewidth=0.3)
    ax.legend(fontsize=7)


def main(argv: list[str]) -> int:
    target, sources = Path(argv[0]), [Path(a) for a in argv[1:]]
    fig, axes = plt.subplots(
        1, len(sources), figsize=(6.5 * len(sources), 5), squeeze=False
    )
    for ax, source in zip(axes[0], sources):
        panel(ax, source)
    fig.suptitle(
        "dusk: fixed pass counts against adaptive sampling (labels: passes, or target)"
    )
    fig.tight_layout()
    fig.savefig(target, dpi=110)
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
