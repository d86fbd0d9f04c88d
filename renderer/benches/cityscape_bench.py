"""The cityscape, this build against a baseline build, side by side (issue 17).

Renders frames of scenes/cityscape.json at full size on 2 threads with this
build's defaults and with the baseline commit's binary and its own
scenes/cityscape.json (built once into .bench/, git-ignored), alternating
the two in every round. Reports per frame: the median seconds of each and
their ratio, the projected time of the whole animation, the true RMSE of
both against a converged reference of a crop (many samples, marched fog
with many steps, rendered by this build), and the mean and 99th-percentile
8-bit difference between the two images.

    .venv/bin/python renderer/benches/cityscape_bench.py --rounds 2
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / ".bench"
FRAMES_IN_ANIMATION = 510


@dataclass
class Build:
    name: str
    binary: Path
    scene: Path


def baseline(commit: str) -> Build:
    """The baseline commit's renderer and cityscape, built once."""
    folder = BENCH / commit
    binary, scene = folder / "dusk-render", folder / "cityscape.json"
    if not (folder / "assets").exists():
        # The scene's meshes, from the same commit, beside it.
        folder.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(
            ["git", "archive", commit, "scenes/assets"],
            cwd=ROOT,
            check=True,
            capture_output=True,
        ).stdout
        subprocess.run(
            ["tar", "-x", "--strip-components=1", "-C", str(folder)],
            input=archive,
            check=True,
        )
    if binary.exists() and scene.exists():
        return Build(commit, binary, scene)
    folder.mkdir(parents=True, exist_ok=True)
    source = BENCH / f"src-{commit}"
    if not source.exists():
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(source), commit],
            cwd=ROOT,
            check=True,
        )
    target = BENCH / "target-baseline"
    subprocess.run(
        ["cargo", "build", "--release", "--locked", "-p", "dusk-renderer"],
        cwd=source,
        env={**_env(), "CARGO_TARGET_DIR": str(target)},
        check=True,
    )
    binary.write_bytes((target / "release" / "dusk-render").read_bytes())
    binary.chmod(0o755)
    scene.write_text((source / "scenes" / "cityscape.json").read_text())
    subprocess.run(
        ["git", "worktree", "remove", "--force", str(source)], cwd=ROOT, check=True
    )
    return Build(commit, binary, scene)


def _env() -> dict[str, str]:
    import os

    return dict(os.environ)


def frame_time(scene: Path, frame: int) -> float:
    animation = json.loads(scene.read_text())["animation"]
    return animation["startTimeOfDay"] + frame * animation["timeIncrement"]


def render(build: Build, frame: int, out: Path, extra: list[str]) -> float:
    """Renders one frame (or a crop, with `extra`); its wall seconds."""
    started = time.perf_counter()
    subprocess.run(
        [str(build.binary), "render", str(build.scene), "-o", str(out)]
        + ["--time", repr(frame_time(build.scene, frame)), "--threads", "2", "-q"]
        + extra,
        check=True,
    )
    return time.perf_counter() - started


def read_exr(path: Path) -> np.ndarray:
    import OpenEXR  # type: ignore[import-not-found]

    with OpenEXR.File(str(path)) as f:
        channels = f.channels()
        if "RGB" in channels:
            return np.asarray(channels["RGB"].pixels, dtype=np.float64)
        return np.stack(
            [np.asarray(channels[c].pixels, dtype=np.float64) for c in "RGB"], axis=-1
        )


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def diff8(a: Path, b: Path) -> tuple[float, float]:
    x = np.asarray(Image.open(a).convert("RGB"), dtype=np.int32)
    y = np.asarray(Image.open(b).convert("RGB"), dtype=np.int32)
    d = np.abs(x - y).max(axis=2)
    return float(d.mean()), float(np.percentile(d, 99))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="aee46dd")
    parser.add_argument("--frames", default="0,150,300,450")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--crop", default="448,448,128,128", help="X,Y,W,H")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench-cityscape")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    here = Build(
        "this build",
        ROOT / "target" / "release" / "dusk-render",
        ROOT / "scenes" / "cityscape.json",
    )
    base = baseline(args.baseline)
    frames = [int(f) for f in args.frames.split(",")]
    seconds: dict[tuple[str, int], list[float]] = {}
    for _ in range(args.rounds):
        for frame in frames:
            for build in (base, here):
                out = args.out / f"{build.name.replace(' ', '_')}-{frame:04d}.png"
                seconds.setdefault((build.name, frame), []).append(
                    render(build, frame, out, [])
                )
    crop = ["--tile", args.crop]
    reference_settings = [
        "--set", "render.aa=8", "--set", "render.passes=4",
        "--set", "sky.fogMethod=\"march\"", "--set", "sky.fogSamples=256",
        "--set", "render.seed=7",
    ]  # fmt: skip
    print(
        "| frame | baseline s | this build s | ratio | projected 510 frames | true RMSE baseline | this build | ratio | 8-bit mean diff | p99 |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for frame in frames:
        ref_exr = args.out / f"reference-{frame:04d}.exr"
        if not ref_exr.exists():
            # The scene's adaptive settings would stop the reference early.
            unset = [
                "--set", "render.targetError=null",
                "--set", "render.minPasses=null", "--set", "render.maxPasses=null",
            ]  # fmt: skip
            render(
                here, frame, args.out / "reference.png",
                crop + reference_settings + unset + ["--hdr", str(ref_exr)],
            )  # fmt: skip
        truth = read_exr(ref_exr)
        errors = []
        for build in (base, here):
            exr = args.out / f"{build.name.replace(' ', '_')}-crop-{frame:04d}.exr"
            render(build, frame, args.out / "crop.png", crop + ["--hdr", str(exr)])
            errors.append(rmse(read_exr(exr), truth))
        b, h = (statistics.median(seconds[(n, frame)]) for n in (base.name, here.name))
        mean, p99 = diff8(
            args.out / f"{args.baseline}-{frame:04d}.png",
            args.out / f"this_build-{frame:04d}.png",
        )
        print(
            f"| {frame} | {b:.2f} | {h:.2f} | {h / b:.3f} | {h * FRAMES_IN_ANIMATION / 60:.0f} min"
            f" | {errors[0]:.3e} | {errors[1]:.3e} | {errors[1] / errors[0]:.2f} | {mean:.2f} | {p99:.0f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
