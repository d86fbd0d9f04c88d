"""The ``dusk workers``, ``dusk drain``, ``dusk revoke-worker`` and ``dusk
unquarantine`` commands:
the farm's workers as a table (with the evidence against a quarantined
one), asking one to finish its task and exit, and letting a quarantined
one work again.

Kept apart from :mod:`dusk.cli`, which registers them (its ``COMMANDS``),
since they share nothing with the job commands but the client.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence

from .client import format_seconds
from .commands import Commands, HasClient
from .models import WorkerStatus, WorkerTask
from .text import printable


def _args_workers(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json",
        action="store_true",
        help="print the workers' JSON (every page, as one list)",
    )


def _args_drain(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", metavar="WORKER", help="the worker's name")


def cmd_workers(args: argparse.Namespace, ctx: HasClient) -> int:
    workers = ctx.client().workers()
    if args.json:
        print(json.dumps({"workers": [w.raw for w in workers]}, indent=2))
    else:
        print(format_workers(workers, time.time()))
    return 0


def cmd_revoke_worker(args: argparse.Namespace, ctx: HasClient) -> int:
    ctx.client().revoke_worker(args.name)
    print(
        f"worker {printable(args.name)}'s credential revoked: it is refused within "
        "seconds and cannot register again under that name"
    )
    return 0


def cmd_unquarantine(args: argparse.Namespace, ctx: HasClient) -> int:
    worker = ctx.client().unquarantine(args.name)
    print(f"worker {printable(worker.name)} {worker.state}: it may take work again")
    return 0


def cmd_drain(args: argparse.Namespace, ctx: HasClient) -> int:
    worker = ctx.client().drain(args.name)
    name = printable(worker.name)
    if worker.task is not None:
        t = worker.task
        print(
            f"worker {name} {worker.state}: it finishes job {t.job} frame {t.frame} "
            f"tile {t.tile}, takes no more tasks and exits"
        )
    elif worker.state == "offline" and worker.drained is not None:
        # It asked for work between the drain and this answer, and was told.
        print(f"worker {name} drained: it was told to take no more tasks and exits")
    else:
        print(f"worker {name} {worker.state}: it exits when it next asks for work")
    return 0


COLUMNS = (
    "NAME",
    "STATE",
    "HOST",
    "JOB/FRAME/TILE",
    "FOR",
    "LAST SEEN",
    "TILES",
    "FAILED",
    "S/TILE",
    "BUILD",
)


def _task(task: WorkerTask) -> str:
    """JOB/FRAME/TILE, marked when it is a check of an accepted tile."""
    where = f"{task.job}/{task.frame}/{task.tile}"
    return f"{where} (check)" if task.check else where


def format_workers(workers: Sequence[WorkerStatus], now: float) -> str:
    """The workers as a table: what each is doing, since when, what it has
    done and its mean seconds per tile over the last hour."""
    if not workers:
        return "no worker has asked for work yet"
    rows = [list(COLUMNS)]
    for w in workers:
        task = w.task
        rows.append(
            [
                printable(w.name),
                w.state,
                printable(w.host or "-"),
                "-" if task is None else _task(task),
                _ago(now, task.since if task else None, suffix=""),
                _ago(now, w.last_seen, suffix=" ago"),
                str(w.tiles_done),
                str(w.failures),
                "-" if w.seconds_per_tile is None else f"{w.seconds_per_tile:.2f}",
                printable(w.build or "-"),
            ]
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(COLUMNS) - 1)]
    table = [
        "  ".join(
            [cell.ljust(width) for cell, width in zip(row, widths)] + [row[-1]]
        ).rstrip()
        for row in rows
    ]
    evidence = [format_quarantine(w, now) for w in workers if w.quarantined]
    return "\n".join(table + ([""] + evidence if evidence else []))


def format_quarantine(w: WorkerStatus, now: float) -> str:
    """Why a worker is quarantined: the tile whose third render disagreed
    with it, and who rendered what."""
    head = f"{printable(w.name)} quarantined {_ago(now, w.quarantined, suffix=' ago')}"
    e = w.quarantine
    if not e:
        return head
    renders = "; ".join(
        f"{printable(str(r.get('role')))} by {printable(str(r.get('worker')))} "
        f"{str(r.get('digest'))[:12]}"
        for r in e.get("renders", [])
        if isinstance(r, dict)
    )
    rect = e.get("rect") or ["?"] * 4
    return (
        f"{head}: job {e.get('job')} frame {e.get('frame')} tile at "
        f"{rect[0]},{rect[1]} ({rect[2]}x{rect[3]}): {renders}"
    )


def _ago(now: float, then: float | None, *, suffix: str) -> str:
    if then is None:
        return "-"
    return format_seconds(max(0.0, now - then)) + suffix


#: name, help, arguments, handler, as :data:`dusk.cli.COMMANDS` takes them.
COMMANDS: Commands = [
    (
        "workers",
        "every worker the farm has seen: state, task, tiles, seconds per tile",
        _args_workers,
        cmd_workers,
    ),
    (
        "drain",
        "ask a worker to finish its task, take no more and exit",
        _args_drain,
        cmd_drain,
    ),
    (
        "revoke-worker",
        "revoke a worker's own credential (it alone is shut out)",
        _args_drain,
        cmd_revoke_worker,
    ),
    (
        "unquarantine",
        "let a worker that verification quarantined take work again",
        _args_drain,
        cmd_unquarantine,
    ),
]
