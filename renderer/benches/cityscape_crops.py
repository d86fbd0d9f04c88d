"""The cityscape's crop error, this build's settings against a baseline's.

For each frame, renders `make bench-cityscape`'s crop with the baseline
build (as that bench builds it) and with this build under each variant
(`NAME=PATH=JSON;PATH=JSON...`, empty for the scene's defaults), and
prints each variant's true error relative to the baseline's: linear (the
EXR against the bench's converged reference) and displayed (the 8-bit PNG
against the reference's, in 8-bit levels). References missing from the
bench's folder are rendered as the bench renders them (about a minute a
frame).

    .venv/bin/python renderer/benches/cityscape_crops.py --frames 0,150,300,450 \\
        default= passes3-12="render.minPasses=3;render.maxPasses=12"
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from cityscape_bench import ROOT, Build, baseline, frame_time, read_exr, render, rmse

REFERENCE = [
    "--set", "render.aa=8", "--set", "render.passes=4",
    "--set", "sky.fogMethod=\"march\"", "--set", "sky.fogSamples=256",
    "--set", "render.seed=7", "--set", "render.targetError=null",
    "--set", "render.minPasses=null", "--set", "render.maxPasses=null",
]  # fmt: skip


def levels(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)


def crop(
    build: Build, frame: int, name: str, out: Path, extra: list[str]
) -> tuple[Path, Path]:
    """Renders the crop; its EXR and 8-bit PNG."""
    exr, png = out / f"{name}-{frame:04d}.exr", out / f"{name}-{frame:04d}.png"
    render(build, frame, png, extra + ["--hdr", str(exr)])
    return exr, png


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="aee46dd")
    parser.add_argument("--frames", default="0,150,300,450")
    parser.add_argument("--crop", default="448,448,128,128", help="X,Y,W,H")
    parser.add_argument("--bench", type=Path, default=ROOT / "out" / "bench-cityscape")
    parser.add_argument("variants", nargs="+", help="NAME=PATH=JSON;PATH=JSON...")
    args = parser.parse_args()
    out = args.bench / "crops"
    out.mkdir(parents=True, exist_ok=True)
    here = Build(
        "this build",
        ROOT / "target" / "release" / "dusk-render",
        ROOT / "scenes" / "cityscape.json",
    )
    base = baseline(args.baseline)
    tile = ["--tile", args.crop]
    for frame in (int(f) for f in args.frames.split(",")):
        ref_exr = args.bench / f"reference-{frame:04d}.exr"
        ref_png = out / f"reference-{frame:04d}.png"
        if not (ref_exr.exists() and ref_png.exists()):
            render(here, frame, ref_png, tile + REFERENCE + ["--hdr", str(ref_exr)])
        truth, shown = read_exr(ref_exr), levels(ref_png)
        exr, png = crop(base, frame, "baseline", out, tile)
        linear, displayed = rmse(read_exr(exr), truth), rmse(levels(png), shown)
        row = [
            f"{frame}: {args.baseline} linear {linear:.3e}, displayed {displayed:.2f} levels"
        ]
        for variant in args.variants:
            name, _, sets = variant.partition("=")
            extra = tile + [a for s in sets.split(";") if s for a in ("--set", s)]
            exr, png = crop(here, frame, name, out, extra)
            row.append(
                f"{name} {rmse(read_exr(exr), truth) / linear:.3f}"
                f" / {rmse(levels(png), shown) / displayed:.3f}"
            )
        print(" | ".join(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
