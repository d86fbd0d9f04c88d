"""A job's view (`GET /v1/jobs/{id}`, what every waiting client polls)
against the job's size, for several coordinator builds side by side.

Each round starts every build in turn (the order alternates round by
round) on a fresh data folder, or a fresh PostgreSQL database with
`--database`, submits one job of each size (16×16 one-tile frames of
scenes/minimal.json), and times `--gets` views of each, and as many GETs
of the job list's first page (`?limit=1`: that job, without frames); a
build's figure for a size is the median over its rounds of each round's
median. The view holds the job's counts and its first 1,000 frames, so
past 1,000 frames only the counts can grow with the job.

    python3 coordinator/benches/job_view.py --bin before=DIR --bin after=DIR
        [--frames 1000,10000,100000] [--gets 20] [--rounds 3]
        [--database postgres://USER@HOST:PORT/DB]

DIR holds a `dusk-coordinator`. With `--database`, every run creates a
database on that server (with `psql`) and drops it after.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def request(url: str, token: str, body: object | None = None) -> object:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(
        url, data=data, method="GET" if body is None else "POST"
    )
    req.add_header("Authorization", f"Bearer {token}")
    if data is not None:
        req.add_header("Content-Type", "application/json")
    with urllib.request.urlopen(req, timeout=600) as r:
        return json.loads(r.read())


def timed(url: str, token: str, gets: int) -> float:
    """The median of `gets` GETs of `url`, in ms."""
    times = []
    for _ in range(gets):
        start = time.perf_counter()
        request(url, token)
        times.append((time.perf_counter() - start) * 1000)
    return statistics.median(times)


def psql(base: str, sql: str) -> None:
    subprocess.run(["psql", "-q", "-d", base, "-c", sql], check=True)


def run(
    binary: Path, sizes: list[int], gets: int, database: str | None, n: int
) -> dict[int, tuple[float, float]]:
    """One build's medians (ms) by job size, on a fresh store: of the
    job's view, and of the job list's first page (the job alone, its
    counts without frames)."""
    work = Path(tempfile.mkdtemp(prefix="job-view-"))
    args = ["--data", str(work), "--listen", "127.0.0.1:0"]
    name = f"job_view_{os.getpid()}_{n}"
    if database:
        psql(database, f"CREATE DATABASE {name}")
        args += ["--database", f"{database.rsplit('/', 1)[0]}/{name}"]
    env = {k: v for k, v in os.environ.items() if not k.startswith("DUSK_")}
    log = open(work / "coordinator.log", "w")
    proc = subprocess.Popen(
        [str(binary / "dusk-coordinator"), *args],
        stdout=subprocess.PIPE,
        stderr=log,
        env=env,
        text=True,
    )
    try:
        assert proc.stdout is not None
        url = f"http://{proc.stdout.readline().strip()}"
        token = (work / "client.token").read_text().strip()
        scene = json.loads((ROOT / "scenes" / "minimal.json").read_text())
        out = {}
        for frames in sizes:
            job = request(
                f"{url}/v1/jobs",
                token,
                {
                    "scene": scene,
                    "overrides": {
                        "width": 16,
                        "height": 16,
                        "numFrames": frames,
                        "timeIncrement": 0.001,
                    },
                },
            )[
                "id"
            ]  # type: ignore[index]
            view = request(f"{url}/v1/jobs/{job}", token)
            assert view["frames_total"] == frames, view  # type: ignore[index]
            listed = request(f"{url}/v1/jobs?limit=1", token)
            assert listed["jobs"][0]["id"] == job, listed  # type: ignore[index]
            out[frames] = (
                timed(f"{url}/v1/jobs/{job}", token, gets),
                timed(f"{url}/v1/jobs?limit=1", token, gets),
            )
        return out
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        log.close()
        shutil.rmtree(work, ignore_errors=True)
        if database:
            psql(database, f"DROP DATABASE {name}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bin", action="append", required=True, help="LABEL=DIR")
    p.add_argument("--frames", default="1000,10000,100000")
    p.add_argument("--gets", type=int, default=20)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--database")
    a = p.parse_args()
    builds = [(label, Path(d)) for label, d in (b.split("=", 1) for b in a.bin)]
    sizes = [int(f) for f in a.frames.split(",")]
    results: dict[str, list[dict[int, tuple[float, float]]]] = {
        label: [] for label, _ in builds
    }
    n = 0
    for r in range(a.rounds):
        order = builds if r % 2 == 0 else builds[::-1]
        for label, binary in order:
            n += 1
            got = run(binary, sizes, a.gets, a.database, n)
            results[label].append(got)
            print(
                f"round {r + 1} {label}: "
                + ", ".join(
                    f"{f}: view {v:.2f} ms, list {l:.2f} ms"
                    for f, (v, l) in got.items()
                ),
                flush=True,
            )
    labels = [label for label, _ in builds]
    print("| frames | " + " | ".join(f"view, {x} | list, {x}" for x in labels) + " |")
    print("|---|" + "---|---|" * len(builds))
    for f in sizes:
        cells = []
        for label in labels:
            for i in (0, 1):
                runs = [r[f][i] for r in results[label]]
                each = ", ".join(f"{x:.1f}" for x in runs)
                cells.append(f"{statistics.median(runs):.2f} ms ({each})")
        print(f"| {f:,} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
