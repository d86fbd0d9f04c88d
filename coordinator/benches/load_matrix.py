"""The coordinator's load bench (`coordinator/benches/load.rs`) on each of
its stacks, side by side: SQLite + data folder (the default), PostgreSQL
with one replica and objects in the data folder, PostgreSQL with one
replica and S3, and PostgreSQL with two replicas sharing a data folder or
S3; each with 4 and
32 simulated workers, in alternating order, several rounds; medians.

PostgreSQL and the S3 server (s3s-fs) are started for the run through
deploy/local/services.py (a cluster of their own in a temporary folder,
fsync on) and stopped at the end. Every PostgreSQL run gets a fresh
database (the bench creates and drops it) and every S3 run a fresh bucket:
s3s-fs lists a prefix by walking its whole bucket folder, and leaves the
folders of deleted objects behind, so a bucket used before makes every
LIST slower. The CPU time of the bench process (coordinator and simulated
workers apart), of PostgreSQL (the postmaster and its backends) and of
s3s-fs is counted per task.

    .venv/bin/python coordinator/benches/load_matrix.py [--rounds 3] [--tasks 2000]
        [--workers 4,32] [--configs sqlite,pg,pg2,pg-s3,pg2-s3] [--json FILE]
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import shutil
import itertools
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "local"))

from services import Postgres, S3Server  # noqa: E402

# Each configuration: a label and the bench's arguments (PG and S3 are
# placeholders filled in once the servers are up).
CONFIGS: dict[str, tuple[str, list[str]]] = {
    "sqlite": ("SQLite + data folder", []),
    "pg": ("PostgreSQL, 1 replica, data folder", ["--database", "{pg}"]),
    "pg2": (
        "PostgreSQL, 2 replicas, shared data folder",
        ["--database", "{pg}", "--replicas", "2"],
    ),
    "pg-s3": (
        "PostgreSQL, 1 replica, S3",
        ["--database", "{pg}", "--objects", "s3://{bucket}/bench"],
    ),
    "pg2-s3": (
        "PostgreSQL, 2 replicas, S3",
        ["--database", "{pg}", "--objects", "s3://{bucket}/bench", "--replicas", "2"],
    ),
}

RUN_TIMEOUT = 600.0


def bench_binary() -> Path:
    """Builds the load bench and returns its executable. The release
    profile (which the bench profile only inherits) shares its
    dependencies with `make build`'s."""
    out = subprocess.run(
        [
            "cargo",
            "build",
            "--release",
            "-p",
            "dusk-coordinator",
            "--bench",
            "load",
            "--locked",
            "--message-format=json",
        ],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    for line in out.splitlines():
        message = json.loads(line)
        if (
            message.get("reason") == "compiler-artifact"
            and message.get("target", {}).get("name") == "load"
            and message.get("executable")
        ):
            return Path(message["executable"])
    raise RuntimeError("cargo built no load bench")


def fresh_bucket(s3: S3Server, n: int) -> str:
    """A new, empty bucket (a folder of s3s-fs's)."""
    name = f"load-{n:03d}"
    (s3.data / name).mkdir()
    return name


def remove_bucket(s3: S3Server, name: str) -> None:
    """The bucket's folder and s3s-fs's metadata files of its objects."""
    shutil.rmtree(s3.data / name, ignore_errors=True)
    encoded = base64.urlsafe_b64encode(name.encode()).decode().rstrip("=")
    for f in s3.data.glob(f".bucket-{encoded}.*"):
        f.unlink(missing_ok=True)


def s3_errors(s3: S3Server) -> int:
    """The 500 answers s3s-fs has logged: its LIST fails when an object
    under the prefix is deleted while it walks the bucket (the client
    retries)."""
    try:
        return s3.log.read_text(errors="replace").count("status: 500")
    except OSError:
        return 0


def run_once(
    binary: Path, args: list[str], env: dict[str, str], pg_set: list[str]
) -> dict[str, Any]:
    extra = [a for s in pg_set for a in ("--pg-set", s)] if "--database" in args else []
    result = subprocess.run(
        [str(binary), *args, *extra, "--json"],
        env=env,
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT,
        check=False,
    )
    if result.returncode != 0:
        raise RuntimeError(
            f"load {' '.join(args)} failed ({result.returncode}):\n"
            f"{result.stdout}\n{result.stderr}"
        )
    lines = result.stdout.strip().splitlines()
    data: dict[str, Any] = json.loads(lines[-1])
    data["text"] = "\n".join(lines[:-1])
    return data


def median(runs: list[dict[str, Any]], key: str, sub: str | None = None) -> float:
    values = [float(r[sub][key] if sub else r[key]) for r in runs]
    return statistics.median(values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--tasks", type=int, default=2000)
    parser.add_argument("--workers", default="4,32", help="comma-separated")
    parser.add_argument(
        "--configs",
        default=",".join(CONFIGS),
        help="comma-separated: " + ", ".join(CONFIGS),
    )
    parser.add_argument(
        "--pg-set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a setting for the PostgreSQL runs' databases (profiling)",
    )
    parser.add_argument("--json", type=Path, help="write every run's figures here")
    args = parser.parse_args()
    workers = [int(w) for w in args.workers.split(",")]
    configs = args.configs.split(",")
    for c in configs:
        if c not in CONFIGS:
            parser.error(f"--configs: unknown {c!r} (known: {', '.join(CONFIGS)})")

    binary = bench_binary()
    runs: dict[tuple[str, int], list[dict[str, Any]]] = {
        (c, w): [] for c in configs for w in workers
    }
    loads: list[tuple[float, float, float]] = [os.getloadavg()]
    tmp = Path(tempfile.mkdtemp(prefix="dusk-load-matrix-"))
    buckets = itertools.count(1)
    try:
        with Postgres(tmp / "pg") as pg, S3Server(tmp / "s3") as s3:
            env = dict(os.environ, **s3.env(), RUST_LOG="warn", RUST_BACKTRACE="0")
            print(
                f"PostgreSQL {pg.major_version()} at {pg.url} (fsync on), "
                f"s3s-fs at {s3.endpoint}; {binary.name}; load {loads[0]}",
                flush=True,
            )
            for r in range(args.rounds):
                order = [(c, w) for w in workers for c in configs]
                if r % 2:
                    order.reverse()
                for c, w in order:
                    bucket = fresh_bucket(s3, next(buckets))
                    assert pg.pid is not None and s3.proc is not None
                    bench_args = [
                        a.format(pg=pg.url, bucket=bucket) for a in CONFIGS[c][1]
                    ] + [
                        "--workers",
                        str(w),
                        "--tasks",
                        str(args.tasks),
                        "--watch",
                        f"postgres={pg.pid}",
                        "--watch",
                        f"s3s-fs={s3.proc.pid}",
                    ]
                    started = time.monotonic()
                    errors = s3_errors(s3)
                    try:
                        data = run_once(binary, bench_args, env, args.pg_set)
                    finally:
                        remove_bucket(s3, bucket)
                    data["s3_500s"] = s3_errors(s3) - errors
                    data["round"] = r + 1
                    data["load"] = os.getloadavg()
                    runs[(c, w)].append(data)
                    print(
                        f"round {r + 1}: {c:7} {w:3} workers {data['tasks_per_second']:6.0f} "
                        f"tasks/s  lease p50 {data['lease_p50_ms']:6.2f} ms "
                        f"p99 {data['lease_p99_ms']:7.2f} ms  "
                        f"({time.monotonic() - started:.0f} s, load {data['load'][0]:.2f}"
                        f"{', S3 500s: ' + str(data['s3_500s']) if data['s3_500s'] else ''}"
                        f"{', frames finished by the sweep: ' + str(data['frames_finished_by_sweep']) if data.get('frames_finished_by_sweep') else ''})",
                        flush=True,
                    )
                loads.append(os.getloadavg())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    print(f"\nload averages (1, 5, 15 min) at the start and after each round: {loads}")
    print(
        f"\nmedians of {args.rounds} rounds, {args.tasks} tasks each "
        "(ratio: to SQLite + data folder with as many workers)\n"
    )
    print(
        "| stack | workers | tasks/s | ratio | lease p50 ms | p99 ms | upload p50 ms "
        "| p99 ms | runs (tasks/s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for w in workers:
        for c in configs:
            rs = runs[(c, w)]
            tps = median(rs, "tasks_per_second")
            base = runs.get(("sqlite", w))
            ratio = f"{tps / median(base, 'tasks_per_second'):.2f}" if base else "—"
            each = ", ".join(f"{x['tasks_per_second']:.0f}" for x in rs)
            print(
                f"| {CONFIGS[c][0]} | {w} | {tps:.0f} | {ratio} "
                f"| {median(rs, 'lease_p50_ms'):.1f} | {median(rs, 'lease_p99_ms'):.1f} "
                f"| {median(rs, 'upload_p50_ms'):.1f} | {median(rs, 'upload_p99_ms'):.1f} "
                f"| {each} |"
            )
    print("\nper task, PostgreSQL (medians)\n")
    print(
        "| stack | workers | transactions | write transactions | WAL flushes "
        "| WAL bytes | bytes uploaded |"
    )
    print("|---|---|---|---|---|---|---|")
    for w in workers:
        for c in configs:
            rs = runs[(c, w)]
            if rs[0]["postgres"] is None:
                continue
            print(
                f"| {CONFIGS[c][0]} | {w} "
                f"| {median(rs, 'transactions_per_task', 'postgres'):.2f} "
                f"| {median(rs, 'write_transactions_per_task', 'postgres'):.2f} "
                f"| {median(rs, 'wal_flushes_per_task', 'postgres'):.2f} "
                f"| {median(rs, 'wal_bytes_per_task', 'postgres'):.0f} "
                f"| {median(rs, 'bytes_uploaded_per_task'):.0f} |"
            )
    parts = list(next(iter(runs.values()))[0]["cpu_ms_per_task"])
    print(
        "\nCPU ms per task, first lease to last frame written (medians; "
        "wall ms a task × 2 cores is what the machine had)\n"
    )
    print("| stack | workers | wall ms | " + " | ".join(parts) + " | sum |")
    print("|---|---|---|" + "---|" * (len(parts) + 1))
    for w in workers:
        for c in configs:
            rs = runs[(c, w)]
            cpu = [median(rs, p, "cpu_ms_per_task") for p in parts]
            print(
                f"| {CONFIGS[c][0]} | {w} "
                f"| {median(rs, 'wall_ms_per_task_to_written'):.2f} | "
                + " | ".join(f"{x:.2f}" for x in cpu)
                + f" | {sum(cpu):.2f} |"
            )
    if args.json:
        args.json.write_text(
            json.dumps(
                {f"{c} {w}": rs for (c, w), rs in runs.items()} | {"loads": loads},
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
