"""Chaos soak (`make soak ROUNDS=N`): tiled animations rendered in rounds
while the farm is broken under them, each round checked end to end.

Rounds alternate between the two stacks:
- sqlite: one coordinator on the embedded store, its data folder (the
  database, the objects, the spool) on a small tmpfs;
- postgres: two coordinator replicas over one PostgreSQL (a cluster of
  the round's own, on loopback), sharing their objects in a folder on a
  small tmpfs (`--objects file:DIR`), workers failing over between them.

Each round submits a job and, while it renders, in a random order and at
random moments: SIGKILLs random coordinators and workers (by pid, each
started again after a moment), restarts PostgreSQL once (postgres
rounds), and fills the tmpfs once with a ballast file for a few seconds
(then frees it). A second job is submitted mid-round. The round then
checks that every job the farm acknowledged is done, with frames
byte-identical to `dusk-render animate` of the same frames, that no task
has more than one acceptance record (the store's `acceptances` table) and
each is accepted under its final lease. It prints per-round and total
counts: kills, restarts, disk fills, tiles re-rendered (attempts beyond
one a task), losses and duplicates; any loss, duplicate or differing frame
makes it exit 1.

Every process and mount it starts, it stops (processes by pid). Disk
fills need root (a tmpfs mount); without root they are skipped, and said.
"""

from __future__ import annotations

import argparse
import random
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parent.parent / "deploy" / "local"))

import services  # noqa: E402
from farm import (  # noqa: E402
    ROOT,
    Coordinator,
    Worker,
    animate_locally,
    dusk,
    files,
    wait_until,
)
from fulldisk import Tmpfs, can_mount  # noqa: E402

SCENE = ROOT / "scenes" / "keyframes.json"
SIZE = "96x96"
TILE = 32
TILES_PER_FRAME = 3 * 3
# Leases short enough that a killed worker's tile comes back soon.
LEASE_SECONDS = "4"
TMPFS_BYTES = 24 << 20
JOB_TIMEOUT = 300.0


@dataclass
class Job:
    """A job the farm acknowledged (it answered with an id)."""

    id: int
    frames: str
    count: int

    @property
    def tasks(self) -> int:
        return self.count * TILES_PER_FRAME


@dataclass
class Counts:
    rounds: int = 0
    kills: int = 0
    coordinator_kills: int = 0
    worker_kills: int = 0
    pg_restarts: int = 0
    disk_fills: int = 0
    refused_507: int = 0
    frames_retried: int = 0
    jobs: int = 0
    tiles: int = 0
    rerendered: int = 0
    losses: int = 0
    duplicates: int = 0
    differing: int = 0
    faults: int = 0

    def add(self, other: Counts) -> None:
        for name in self.__dataclass_fields__:
            setattr(self, name, getattr(self, name) + getattr(other, name))

    def line(self) -> str:
        return (
            f"kills {self.kills} ({self.coordinator_kills} coordinator, "
            f"{self.worker_kills} worker), pg restarts {self.pg_restarts}, "
            f"disk fills {self.disk_fills} (507 answers {self.refused_507}, "
            f"frame writes retried {self.frames_retried}), "
            f"jobs {self.jobs}, tiles {self.tiles}, re-rendered {self.rerendered}, "
            f"losses {self.losses}, duplicates {self.duplicates}, "
            f"differing frames {self.differing}, 500s {self.faults}"
        )


@dataclass
class Farm:
    """One round's farm: its coordinators (1 or 2), 2 workers, perhaps
    PostgreSQL, and the tmpfs its data lives on."""

    kind: str
    root: Path
    disk: Tmpfs | None
    coordinators: list[Coordinator]
    workers: list[Worker] = field(default_factory=list)
    postgres: services.Postgres | None = None

    def live(self) -> Coordinator:
        for c in self.coordinators:
            if c.running:
                return c
        raise RuntimeError("no coordinator running")

    def client(
        self, *args: str, check: bool = True
    ) -> subprocess.CompletedProcess[str]:
        first, *rest = self.coordinators
        return dusk(first, *args, check=check, fallbacks=rest)

    def acceptances(self, job: int) -> list[tuple[int, int]]:
        if self.postgres is not None:
            out = self.postgres.psql(
                f"SELECT task_id, epoch FROM acceptances WHERE job_id = {job}"
            )
            return [tuple(map(int, line.split("|"))) for line in out.splitlines()]
        db = sqlite3.connect(
            f"file:{self.coordinators[0].data / 'dusk.sqlite'}?mode=ro", uri=True
        )
        try:
            return db.execute(
                "SELECT task_id, epoch FROM acceptances WHERE job_id = ?", (job,)
            ).fetchall()
        finally:
            db.close()

    def final_epochs(self, job: int) -> dict[int, tuple[str, int]]:
        """Each task's state and current epoch."""
        query = f"SELECT id, state, epoch FROM tasks WHERE job_id = {job}"
        if self.postgres is not None:
            rows = [line.split("|") for line in self.postgres.psql(query).splitlines()]
        else:
            db = sqlite3.connect(
                f"file:{self.coordinators[0].data / 'dusk.sqlite'}?mode=ro", uri=True
            )
            try:
                rows = db.execute(query).fetchall()
            finally:
                db.close()
        return {int(t): (str(s), int(e)) for t, s, e in rows}

    def stop(self) -> None:
        for w in self.workers:
            w.kill(signal.SIGKILL)
        for c in self.coordinators:
            c.kill(signal.SIGKILL)
        if self.postgres is not None:
            self.postgres.stop()
        if self.disk is not None:
            self.disk.unmount()


def start_farm(kind: str, root: Path, template: Path | None) -> Farm:
    disk: Tmpfs | None = None
    data = root / "data"
    if can_mount():
        disk = Tmpfs(data, TMPFS_BYTES).mount()
    else:
        data.mkdir(parents=True)
    common = ["--lease-seconds", LEASE_SECONDS]
    farm = Farm(kind, root, disk, [])
    try:
        if kind == "sqlite":
            farm.coordinators = [
                Coordinator(data, args=common, log_file=root / "coordinator.log")
            ]
        else:
            farm.postgres = services.Postgres(root / "postgres", template=template)
            farm.postgres.start()
            objects = data / "objects"
            farm.coordinators = [
                Coordinator(
                    data / f"r{i}",
                    args=[
                        "--database",
                        farm.postgres.url,
                        "--objects",
                        f"file:{objects}",
                        "--replica",
                        f"r{i}",
                        *common,
                    ],
                    client_token_file=root / "client.token",
                    worker_token_file=root / "worker.token",
                    log_file=root / f"r{i}.log",
                )
                for i in range(2)
            ]
        # One at a time: the first creates the shared token files.
        for c in farm.coordinators:
            c.start()
        for i in range(2):
            first = farm.coordinators[i % len(farm.coordinators)]
            rest = [c for c in farm.coordinators if c is not first]
            farm.workers.append(
                Worker(first, f"w{i}", fallbacks=rest, folder=root).start()
            )
    except BaseException:
        farm.stop()
        raise
    return farm


def submit(farm: Farm, frames: str, aa: str) -> int | None:
    """A job's id, or None if the farm refused it (not acknowledged)."""
    result = farm.client(
        "submit",
        str(SCENE),
        "--frames",
        frames,
        "--size",
        SIZE,
        "--tile",
        str(TILE),
        "--aa",
        aa,
        check=False,
    )
    if result.returncode != 0:
        print(f"    submit refused: {result.stderr.strip()[-300:]}", flush=True)
        return None
    return int(result.stdout.strip().splitlines()[-1])


def job_state(farm: Farm, job: int) -> str | None:
    for c in farm.coordinators:
        if not c.running:
            continue
        try:
            r = c.get(f"/v1/jobs/{job}")
        except Exception:  # noqa: BLE001 - a coordinator being killed
            continue
        if r.status_code == 200:
            return str(r.json()["state"])
        if r.status_code == 404:
            return "missing"
    return None


def all_done(farm: Farm, jobs: list[Job]) -> bool:
    return all(job_state(farm, j.id) in ("done", "failed", "missing") for j in jobs)


class Chaos:
    """The round's faults, one after another at random moments, until each
    was done once (the disk fill, the PostgreSQL restart) or `kills` times,
    or the jobs ended."""

    def __init__(self, farm: Farm, rng: random.Random, counts: Counts, kills: int):
        self.farm, self.rng, self.counts = farm, rng, counts
        events: list[Callable[[], None]] = [self.kill] * kills
        if farm.disk is not None:
            events.append(self.fill)
        if farm.postgres is not None:
            events.append(self.restart_postgres)
        rng.shuffle(events)
        self.events = events

    def run(self, done: Callable[[], bool], midway: Callable[[], None]) -> None:
        halfway = len(self.events) // 2
        for n, event in enumerate(self.events):
            self.pause(done, self.rng.uniform(0.3, 3.0))
            if done():
                print(
                    f"    the jobs ended before {len(self.events) - n} faults",
                    flush=True,
                )
                return
            if n == halfway:
                midway()
            event()

    def pause(self, done: Callable[[], bool], seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and not done():
            time.sleep(0.1)

    def kill(self) -> None:
        farm = self.farm
        victims: list[Coordinator | Worker] = [*farm.coordinators, *farm.workers]
        victim = self.rng.choice(victims)
        if isinstance(victim, Coordinator):
            victim.kill(signal.SIGKILL)
            self.counts.coordinator_kills += 1
            what = f"coordinator {victim.data.name}"
        else:
            victim.kill(signal.SIGKILL)
            self.counts.worker_kills += 1
            what = f"worker {victim.name}"
        self.counts.kills += 1
        time.sleep(self.rng.uniform(0.2, 2.0))
        victim.start()
        print(f"    killed and restarted {what}", flush=True)

    def fill(self) -> None:
        assert self.farm.disk is not None
        # Full to the last page, or with a few pages left: room for a
        # tile or two but not for a frame, so that a frame's assembly
        # meets the full disk too.
        leave = self.rng.choice((0, 0, 8 << 10, 24 << 10))
        ballast = self.farm.disk.fill(leave)
        held = self.rng.uniform(2.0, 6.0)
        time.sleep(held)
        self.farm.disk.free()
        self.counts.disk_fills += 1
        print(
            f"    filled the disk ({ballast >> 10} KiB, {leave >> 10} KiB left) "
            f"for {held:.1f} s",
            flush=True,
        )

    def restart_postgres(self) -> None:
        assert self.farm.postgres is not None
        self.farm.postgres.stop()
        time.sleep(self.rng.uniform(0.5, 3.0))
        self.farm.postgres.start()
        self.counts.pg_restarts += 1
        print("    restarted PostgreSQL", flush=True)


def rerendered(farm: Farm, job: Job, frames: list[int]) -> int:
    """Attempts beyond one a task (tiles rendered again)."""
    attempts = 0
    for f in frames:
        r = farm.live().get(f"/v1/jobs/{job.id}/frames/{f}/attempts")
        r.raise_for_status()
        attempts += sum(len(t["attempts"]) for t in r.json()["tasks"])
    return attempts - job.tasks


def frame_numbers(frames: str) -> list[int]:
    span, _, step = frames.partition("x")
    first, _, last = span.partition("-")
    return list(range(int(first), int(last or first) + 1, int(step or 1)))


def check(
    farm: Farm, jobs: list[Job], references: dict[str, Path], counts: Counts
) -> None:
    out = farm.root / "fetched"
    for job in jobs:
        state = job_state(farm, job.id)
        if state != "done":
            counts.losses += 1
            print(f"    LOSS: job {job.id} is {state}", flush=True)
            continue
        counts.jobs += 1
        counts.tiles += job.tasks
        rows = farm.acceptances(job.id)
        tasks = [t for t, _ in rows]
        duplicates = len(tasks) - len(set(tasks))
        counts.duplicates += duplicates
        final = farm.final_epochs(job.id)
        missing = [t for t, (s, _) in final.items() if s != "done" or t not in tasks]
        stale = [(t, e) for t, e in rows if final.get(t, ("", -1))[1] != e]
        if duplicates or missing or stale or len(final) != job.tasks:
            counts.losses += len(missing)
            print(
                f"    job {job.id}: {duplicates} duplicate acceptances, tasks not "
                f"accepted {missing}, accepted under an old lease {stale}",
                flush=True,
            )
        folder = out / str(job.id)
        farm.client("fetch", str(job.id), "--out", str(folder), "--quiet")
        local, remote = files(references[job.frames]), files(folder)
        if remote != local:
            bad = sorted(n for n in local if remote.get(n) != local[n])
            counts.differing += len(bad) or 1
            print(
                f"    job {job.id}: frames differ from dusk-render's: {bad}", flush=True
            )
        counts.rerendered += rerendered(farm, job, frame_numbers(job.frames))
    logs = [farm.root / f for f in ("coordinator.log", "r0.log", "r1.log")]
    for log in logs:
        if log.exists():
            text = log.read_text(errors="replace")
            counts.faults += text.count('code="internal"')
            counts.refused_507 += text.count('code="insufficient_storage"')
            counts.frames_retried += len(
                re.findall(r"(writing|finishing) the frame: .*disk is full", text)
            )


def one_round(
    number: int,
    kind: str,
    work: Path,
    template: Path | None,
    references: dict[str, Path],
    rng: random.Random,
    args: argparse.Namespace,
) -> Counts:
    counts = Counts(rounds=1)
    root = work / f"round-{number:03}-{kind}"
    root.mkdir(parents=True)
    started = time.monotonic()
    farm = start_farm(kind, root, template)
    try:
        jobs: list[Job] = []
        main = submit(farm, args.frames, args.aa)
        assert main is not None, "the first job was refused"
        jobs.append(Job(main, args.frames, len(frame_numbers(args.frames))))

        def midway() -> None:
            extra = submit(farm, args.extra_frames, args.aa)
            if extra is not None:
                jobs.append(
                    Job(extra, args.extra_frames, len(frame_numbers(args.extra_frames)))
                )

        chaos = Chaos(farm, rng, counts, rng.randint(args.min_kills, args.max_kills))
        chaos.run(lambda: all_done(farm, jobs), midway)
        if len(jobs) == 1:
            midway()
        try:
            wait_until(
                "the jobs to end", lambda: all_done(farm, jobs), JOB_TIMEOUT, 0.2
            )
        except TimeoutError:
            pass
        check(farm, jobs, references, counts)
    finally:
        farm.stop()
    if not args.keep:
        shutil.rmtree(root, ignore_errors=True)
    seconds = time.monotonic() - started
    print(f"round {number} ({kind}, {seconds:.0f} s): {counts.line()}", flush=True)
    return counts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--frames", default="0-19", help="the round's main job")
    parser.add_argument(
        "--extra-frames", default="1-19x6", help="the job submitted mid-round"
    )
    parser.add_argument("--aa", default="16", help="samples a side: a tile's cost")
    parser.add_argument("--min-kills", type=int, default=2)
    parser.add_argument("--max-kills", type=int, default=4)
    parser.add_argument(
        "--only", choices=("sqlite", "postgres"), help="every round on one stack"
    )
    parser.add_argument("--keep", action="store_true", help="keep each round's folder")
    args = parser.parse_args()
    seed = args.seed if args.seed is not None else random.randrange(1 << 32)
    rng = random.Random(seed)
    print(f"soak: {args.rounds} rounds, seed {seed}", flush=True)
    if not can_mount():
        print(
            "soak: not root, so no tmpfs: the disk-fill faults are skipped", flush=True
        )
    work = Path(tempfile.mkdtemp(prefix="dusk-soak-"))
    services.make_traversable(work)
    total = Counts()
    try:
        references: dict[str, Path] = {}
        for frames in {args.frames, args.extra_frames}:
            ref = work / f"reference-{frames}"
            animate_locally(SCENE, ref, frames, SIZE, "--aa", args.aa, "--threads", "2")
            references[frames] = ref
        template = services.make_template(work / "pg-template")
        for n in range(1, args.rounds + 1):
            kind = args.only or ("sqlite" if n % 2 else "postgres")
            total.add(one_round(n, kind, work, template, references, rng, args))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"soak total: rounds {total.rounds}, {total.line()}", flush=True)
    bad = total.losses + total.duplicates + total.differing
    return 1 if bad else 0


if __name__ == "__main__":
    threading.current_thread().name = "soak"
    sys.exit(main())
