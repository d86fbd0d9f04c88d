"""The farm's overhead: the same job of whole frames rendered by a plain
`dusk-render animate`, by a farm of one worker with two threads, and by a
farm of two workers with one thread each, in alternating rounds on this
machine. Each farm run is timed from `dusk submit` to the last frame
fetched (the user's view), with the workers already idle and waiting.
Every farm frame is checked byte for byte against the local render.

    .venv/bin/python coordinator/benches/farm_overhead.py [--rounds 3] [--frames 0-19] [--size 640x640]
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
os.environ.setdefault("DUSK_BIN", str(ROOT / "target" / "release"))
sys.path.insert(0, str(ROOT / "tests"))

from farm import BIN, Coordinator, Worker, dusk, files  # noqa: E402

SCENE = ROOT / "scenes" / "keyframes.json"


def local(out: Path, frames: str, size: str) -> float:
    started = time.perf_counter()
    subprocess.run(
        [
            str(BIN / "dusk-render"),
            "animate",
            str(SCENE),
            "--out",
            str(out / "%04d.png"),
            "--frames",
            frames,
            "--size",
            size,
            "--threads",
            "2",
            "--quiet",
        ],
        check=True,
    )
    return time.perf_counter() - started


def farm(
    work: Path, out: Path, frames: str, size: str, workers: int, threads: int
) -> float:
    coordinator = Coordinator(work / "data").start()
    procs = [
        Worker(coordinator, f"w{i}", threads=threads).start() for i in range(workers)
    ]
    try:
        time.sleep(1.0)  # the workers are up and long-polling
        started = time.perf_counter()
        dusk(
            coordinator,
            "submit",
            str(SCENE),
            "--frames",
            frames,
            "--size",
            size,
            "--wait",
            "-q",
            "--out",
            str(out),
        )
        return time.perf_counter() - started
    finally:
        for w in procs:
            w.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--frames", default="0-19")
    parser.add_argument("--size", default="640x640")
    args = parser.parse_args()
    runs: dict[str, list[float]] = {"local": [], "farm 1×2": [], "farm 2×1": []}
    with tempfile.TemporaryDirectory(prefix="dusk-farm-bench-") as tmp:
        base = Path(tmp)
        for r in range(args.rounds):
            order = list(runs) if r % 2 == 0 else list(reversed(runs))
            for name in order:
                work = base / f"{name.replace(' ', '_')}_{r}"
                out = work / "frames"
                if name == "local":
                    seconds = local(out, args.frames, args.size)
                else:
                    workers, threads = (1, 2) if name == "farm 1×2" else (2, 1)
                    seconds = farm(work, out, args.frames, args.size, workers, threads)
                runs[name].append(seconds)
                print(f"round {r + 1}: {name:9} {seconds:7.2f} s", flush=True)
            reference = files(base / f"local_{r}" / "frames")
            for name in ("farm_1×2", "farm_2×1"):
                assert (
                    files(base / f"{name}_{r}" / "frames") == reference
                ), f"{name} differs"
                shutil.rmtree(base / f"{name}_{r}")
            shutil.rmtree(base / f"local_{r}")
    base_median = statistics.median(runs["local"])
    print(
        f"\nframes {args.frames} at {args.size} (byte-identical to local in every round)"
    )
    for name, seconds in runs.items():
        m = statistics.median(seconds)
        print(
            f"{name:9} median {m:7.2f} s  ratio to local {m / base_median:.3f}  runs "
            + ", ".join(f"{s:.2f}" for s in seconds)
        )


if __name__ == "__main__":
    main()
