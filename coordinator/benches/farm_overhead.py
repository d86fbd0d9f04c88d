"""The farm's overhead: the same job of whole frames rendered by a plain
`dusk-render animate`, by a farm of one worker with two threads, and by a
farm of two workers with one thread each, in alternating rounds on this
machine. Each farm run is timed from `dusk submit` to the last frame
fetched (the user's view), with the workers already idle and waiting,
and also by the store's own record (the job's creation to its end, when
its last frame was stored: the farm's view, without the client's start,
uploads and fetch).
Every farm frame is checked byte for byte against the local render.

With --postgres-s3 the same rounds also run the farm on PostgreSQL and S3
(started through deploy/local/services.py for the bench; a fresh database
and object prefix every run): one coordinator with one worker of two
threads ("pg+s3 1×2"), and two coordinator replicas with one worker of one
thread each, each worker preferring a different replica and the client
given both ("pg+s3 2×1").

    .venv/bin/python coordinator/benches/farm_overhead.py [--rounds 3] [--frames 0-19]
        [--size 640x640] [--postgres-s3]

The cost of verification by re-rendering: a farm of two workers with
`--verify-fraction 0` beside one with `--verify` (0.1 by default):

    .venv/bin/python coordinator/benches/farm_overhead.py --tile 80 --size 320x320 \
        --runs local,2x1,2x1-verified

A farm of tiled frames, against a plain `animate` and against another
build's workers (--before-bin: a folder with its `dusk-worker`):

    .venv/bin/python coordinator/benches/farm_overhead.py --scene scenes/cityscape.json \
        --size native --frames 150 --tile 128 --runs local,2x1,before-2x1 \
        --before-bin /tmp/before
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import os
import resource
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

sys.path.insert(0, str(ROOT / "deploy" / "local"))

from farm import BIN, Coordinator, Worker, dusk, files  # noqa: E402
from services import Postgres, S3Server  # noqa: E402

SCENE = ROOT / "scenes" / "keyframes.json"
# `dusk submit --tile` options (none: whole-frame tasks).
TILE: list[str] = []

TICKS = os.sysconf("SC_CLK_TCK")

# CPU seconds of each run by part (render, client, workers, coordinator,
# postgres, s3s-fs), for the breakdown printed at the end.
CPU: dict[str, list[dict[str, float]]] = {}
# Each farm run's span in the store: from the job's creation to its end
# (its last frame stored), without the client's start, uploads and fetch.
STORE_SPAN: dict[str, list[float]] = {}


def tree_cpu(pid: int) -> float:
    """CPU seconds of `pid` (all threads), its reaped children and its
    live children (a PostgreSQL postmaster counts its backends)."""

    def fields(p: int | str) -> list[str]:
        return Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()

    ticks = sum(int(x) for x in fields(pid)[11:15])
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            f = fields(entry)
        except OSError:
            continue
        if int(f[1]) == pid:
            ticks += int(f[11]) + int(f[12])
    return ticks / TICKS


def children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def snapshot(parts: dict[str, list[int]]) -> dict[str, float]:
    """CPU seconds so far of each part's processes, and of the children
    this script has waited for (the client, or a local render)."""
    out = {name: sum(tree_cpu(p) for p in pids) for name, pids in parts.items()}
    out["client or render"] = children_cpu()
    return out


def record(name: str, before: dict[str, float], after: dict[str, float]) -> None:
    CPU.setdefault(name, []).append({k: after[k] - before[k] for k in after})


def sized(size: str) -> list[str]:
    """The `--size` option, none for the scene's own size ("native")."""
    return [] if size == "native" else ["--size", size]


def local(out: Path, frames: str, size: str) -> float:
    before = snapshot({})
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
            *sized(size),
            "--threads",
            "2",
            "--quiet",
        ],
        check=True,
    )
    seconds = time.perf_counter() - started
    record("local", before, snapshot({}))
    return seconds


def pids(procs: list[Coordinator] | list[Worker]) -> list[int]:
    return [p.proc.pid for p in procs if p.proc is not None]


def timed_submit(
    coordinator: Coordinator,
    label: str,
    parts: dict[str, list[int]],
    frames: str,
    size: str,
    out: Path,
) -> float:
    """Seconds from `dusk submit --wait` to the last frame fetched into
    `out`, the workers already up; the CPU of `parts` is recorded under
    `label`."""
    time.sleep(1.0)  # the workers are up and long-polling
    before = snapshot(parts)
    started = time.perf_counter()
    dusk(
        coordinator,
        "submit",
        str(SCENE),
        "--frames",
        frames,
        *sized(size),
        *TILE,
        "--wait",
        "-q",
        "--out",
        str(out),
    )
    seconds = time.perf_counter() - started
    record(label, before, snapshot(parts))
    job = coordinator.job(1)  # a fresh farm: its only job
    STORE_SPAN.setdefault(label, []).append(job["ended"] - job["created"])
    return seconds


def farm(
    work: Path,
    out: Path,
    frames: str,
    size: str,
    workers: int,
    threads: int,
    label: str,
    bin: Path | None = None,
    verify: float = 0.0,
) -> float:
    coordinator = Coordinator(
        work / "data", args=["--verify-fraction", str(verify)]
    ).start()
    procs = [
        Worker(coordinator, f"w{i}", threads=threads, bin=bin).start()
        for i in range(workers)
    ]
    parts = {"workers": pids(procs), "coordinator": pids([coordinator])}
    try:
        return timed_submit(coordinator, label, parts, frames, size, out)
    finally:
        for w in procs:
            w.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)


_runs = itertools.count()


def farm_shared(
    work: Path,
    out: Path,
    frames: str,
    size: str,
    workers: int,
    threads: int,
    pg: Postgres,
    s3: S3Server,
) -> float:
    """A farm on PostgreSQL and S3: one coordinator replica a worker."""
    name = f"farm_{os.getpid()}_{next(_runs)}"
    pg.psql(f"CREATE DATABASE {name}", "postgres")
    shared = [
        "--database",
        pg.url.rsplit("/", 1)[0] + "/" + name,
        "--objects",
        f"s3://{s3.bucket}/{name}",
    ]
    replicas: list[Coordinator] = []
    procs: list[Worker] = []
    try:
        for i in range(workers):
            tokens = []
            if replicas:
                first = replicas[0].data
                tokens = [
                    "--client-token-file",
                    str(first / "client.token"),
                    "--worker-token-file",
                    str(first / "worker.token"),
                ]
            replicas.append(
                Coordinator(
                    work / f"replica{i}", args=[*shared, "--replica", f"r{i}", *tokens]
                ).start()
            )
        urls = [r.url for r in replicas]
        data = replicas[0].data
        for i in range(workers):
            # Worker i prefers replica i and fails over to the others.
            preferred = ",".join(urls[i:] + urls[:i])
            view = Coordinator(data, url=preferred)
            procs.append(Worker(view, f"w{i}", threads=threads).start())
        assert pg.pid is not None and s3.proc is not None
        parts = {
            "workers": pids(procs),
            "coordinator": pids(replicas),
            "postgres": [pg.pid],
            "s3s-fs": [s3.proc.pid],
        }
        return timed_submit(
            Coordinator(data, url=",".join(urls)),
            f"pg+s3 {workers}×{threads}",
            parts,
            frames,
            size,
            out,
        )
    finally:
        for w in procs:
            w.kill(signal.SIGTERM)
        for r in replicas:
            r.kill(signal.SIGTERM)
        pg.psql(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)", "postgres")


def main() -> None:
    global SCENE, TILE
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--frames", default="0-19")
    parser.add_argument("--size", default="640x640")
    parser.add_argument(
        "--postgres-s3",
        action="store_true",
        help="also run the farm on PostgreSQL and S3 (1 and 2 replicas)",
    )
    parser.add_argument("--scene", type=Path, default=SCENE)
    parser.add_argument("--tile", help="dusk submit --tile (default: whole frames)")
    parser.add_argument(
        "--runs",
        default="local,1x2,2x1",
        help="which runs, of local, 1x2, 2x1, before-1x2, before-2x1, 2x1-verified",
    )
    parser.add_argument(
        "--verify",
        type=float,
        default=0.1,
        help="--verify-fraction of the 2x1-verified run (the others run with 0)",
    )
    parser.add_argument(
        "--before-bin",
        type=Path,
        help="the folder of another build's dusk-worker, for the before-* runs",
    )
    args = parser.parse_args()
    SCENE = args.scene.resolve()
    TILE = ["--tile", args.tile] if args.tile else []
    names = {
        "local": "local",
        "1x2": "farm 1×2",
        "2x1": "farm 2×1",
        "before-1x2": "before 1×2",
        "before-2x1": "before 2×1",
        "2x1-verified": "verified 2×1",
    }
    runs: dict[str, list[float]] = {names[r]: [] for r in args.runs.split(",")}
    if args.postgres_s3:
        runs |= {"pg+s3 1×2": [], "pg+s3 2×1": []}
    if any(n.startswith("before") for n in runs) and args.before_bin is None:
        parser.error("the before-* runs need --before-bin")
    print(f"load average {os.getloadavg()}", flush=True)
    assert "local" in runs, "the other runs are checked against the local one"
    with contextlib.ExitStack() as stack:
        base = Path(
            stack.enter_context(tempfile.TemporaryDirectory(prefix="dusk-farm-bench-"))
        )
        pg = s3 = None
        if args.postgres_s3:
            pg = stack.enter_context(Postgres(base / "pg"))
            s3 = stack.enter_context(S3Server(base / "s3"))
            os.environ.update(s3.env())
        for r in range(args.rounds):
            order = list(runs) if r % 2 == 0 else list(reversed(runs))
            for name in order:
                work = base / f"{name.replace(' ', '_')}_{r}"
                out = work / "frames"
                workers, threads = (1, 2) if name.endswith("1×2") else (2, 1)
                if name == "local":
                    seconds = local(out, args.frames, args.size)
                elif name.startswith("pg+s3"):
                    assert pg is not None and s3 is not None
                    seconds = farm_shared(
                        work, out, args.frames, args.size, workers, threads, pg, s3
                    )
                else:
                    bin = args.before_bin if name.startswith("before") else None
                    verify = args.verify if name.startswith("verified") else 0.0
                    seconds = farm(
                        work,
                        out,
                        args.frames,
                        args.size,
                        workers,
                        threads,
                        name,
                        bin,
                        verify,
                    )
                runs[name].append(seconds)
                print(
                    f"round {r + 1}: {name:9} {seconds:7.2f} s "
                    f"(load {os.getloadavg()[0]:.2f})",
                    flush=True,
                )
            reference = files(base / f"local_{r}" / "frames")
            for name in runs:
                if name == "local":
                    continue
                folder = base / f"{name.replace(' ', '_')}_{r}"
                assert files(folder / "frames") == reference, f"{name} differs"
                shutil.rmtree(folder)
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
    print("\nthe farm's own span (job created to its last frame stored), medians")
    for name, spans in STORE_SPAN.items():
        m = statistics.median(spans)
        print(
            f"{name:9} median {m:7.2f} s  ratio to local {m / base_median:.3f}  runs "
            + ", ".join(f"{s:.2f}" for s in spans)
        )
    print("\nCPU seconds a run, medians (timed span only)")
    for name, rows in CPU.items():
        keys = sorted({k for r in rows for k in r})
        print(
            f"{name:9} "
            + ", ".join(
                f"{k} {statistics.median(r.get(k, 0.0) for r in rows):.2f}"
                for k in keys
            )
        )


if __name__ == "__main__":
    main()
