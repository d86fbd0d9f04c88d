"""The cityscape's two looks side by side, and what each part of the
physical one costs (issue 19).

Renders frames of scenes/cityscape_seed.json and scenes/cityscape.json at
full size on 2 threads with this build's release renderer, plus two
variants of the physical look, each without one of its parts: a constant
ambient instead of sky light, and a black planet ground. Every round
renders every variant of every frame in turn, so that the machine's noise
falls on all alike. Reports per frame the median seconds of each and the
ratio to the seed look, and the whole animation's projected minutes.

    .venv/bin/python renderer/benches/looks_bench.py --rounds 3
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"
FRAMES_IN_ANIMATION = 510

#: (name, scene file, overrides) of each variant.
VARIANTS: list[tuple[str, str, list[str]]] = [
    ("seed", "cityscape_seed.json", []),
    ("physical", "cityscape.json", []),
    (
        "physical, constant ambient",
        "cityscape.json",
        ["--set", "ambientLight=[0.3, 0.3, 0.3]"],
    ),
    ("physical, black ground", "cityscape.json", ["--set", "sky.groundAlbedo=0"]),
]


def frame_time(scene: Path, frame: int) -> float:
    animation = json.loads(scene.read_text())["animation"]
    return float(animation["startTimeOfDay"] + frame * animation["timeIncrement"])


def render(binary: Path, scene: Path, frame: int, extra: list[str], out: Path) -> float:
    """Renders one frame; its wall seconds."""
    started = time.perf_counter()
    subprocess.run(
        [str(binary), "render", str(scene), "-o", str(out), "-q"]
        + ["--time", repr(frame_time(scene, frame)), "--threads", "2"]
        + extra,
        check=True,
    )
    return time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", default="0,150,300,450")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench-looks")
    parser.add_argument(
        "--binary", type=Path, default=ROOT / "target" / "release" / "dusk-render"
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    frames = [int(f) for f in args.frames.split(",")]
    seconds: dict[tuple[str, int], list[float]] = {}
    for _ in range(args.rounds):
        for frame in frames:
            for name, file, extra in VARIANTS:
                out = (
                    args.out
                    / f"{name.replace(' ', '_').replace(',', '')}-{frame:04d}.png"
                )
                took = render(args.binary, SCENES / file, frame, extra, out)
                seconds.setdefault((name, frame), []).append(took)
    names = [name for name, _, _ in VARIANTS]
    print("| frame | " + " | ".join(f"{n} s" for n in names) + " | physical ÷ seed |")
    print("|---|" + "---|" * len(names) + "---|")
    totals = {n: 0.0 for n in names}
    for frame in frames:
        medians = {n: statistics.median(seconds[(n, frame)]) for n in names}
        for n in names:
            totals[n] += medians[n]
        cells = " | ".join(f"{medians[n]:.2f}" for n in names)
        print(f"| {frame} | {cells} | {medians['physical'] / medians['seed']:.3f} |")
    projected = " | ".join(
        f"{totals[n] / len(frames) * FRAMES_IN_ANIMATION / 60:.1f} min" for n in names
    )
    print(
        f"| 510 frames (mean of these) | {projected} | {totals['physical'] / totals['seed']:.3f} |"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
