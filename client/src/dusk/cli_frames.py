"""The ``dusk log`` and ``dusk requeue`` commands: what happened to a frame's
tiles (every attempt, its worker, outcome and render log), and rendering
frames again.

Kept apart from :mod:`dusk.cli`, which registers them (its ``COMMANDS``).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable

from .client import format_seconds
from .commands import Commands, HasClient
from .errors import DuskError
from .models import Attempt, FrameAttempts, TaskAttempts
from .text import plural, printable
from .times import format_time_of_day


def _non_negative(what: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a {what}: {text!r}") from None
        if value < 0:
            raise argparse.ArgumentTypeError(f"not a {what}: {text!r}")
        return value

    return parse


def _args_log(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("job", type=_non_negative("job id"), metavar="JOB")
    parser.add_argument("frame", type=_non_negative("frame"), metavar="FRAME")
    parser.add_argument(
        "--tile",
        type=_non_negative("tile index"),
        metavar="N",
        help="only tile N (row-major from the top left, from 0)",
    )
    parser.add_argument("--json", action="store_true", help="print the JSON")


def _args_requeue(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("job", type=_non_negative("job id"), metavar="JOB")
    parser.add_argument(
        "--frames",
        required=True,
        metavar="LIST",
        help="the frames to render again, e.g. 3,10-12",
    )


def cmd_log(args: argparse.Namespace, ctx: HasClient) -> int:
    frame = ctx.client().job(args.job).attempts(args.frame)
    tasks = frame.tasks
    if args.tile is not None:
        tasks = tuple(t for t in tasks if t.tile == args.tile)
        if not tasks:
            raise DuskError(
                None,
                "bad_tile",
                f"frame {frame.frame} of job {frame.job} has no tile {args.tile} "
                f"(it has {plural(len(frame.tasks), 'tile')}, 0 to {len(frame.tasks) - 1})",
            )
    if args.json:
        raw = dict(frame.raw)
        raw["tasks"] = [t for t in raw["tasks"] if t["task"] in {x.task for x in tasks}]
        print(json.dumps(raw, indent=2))
    else:
        print(format_log(frame, tasks))
    return 0


def cmd_requeue(args: argparse.Namespace, ctx: HasClient) -> int:
    job = ctx.client().job(args.job)
    answer = job.requeue(args.frames)
    frames = answer.get("frames") or []
    print(
        f"job {args.job}: {plural(len(frames), 'frame')} queued again "
        f"({', '.join(str(f) for f in frames)}); their old images stay until "
        "the new ones are complete"
    )
    warning = answer.get("warning")
    if isinstance(warning, str) and warning:
        print(f"warning: {printable(warning)}")
    return 0


def format_log(frame: FrameAttempts, tasks: tuple[TaskAttempts, ...]) -> str:
    """Every attempt at the frame's tiles, oldest first, with its log."""
    when = (
        "" if frame.time is None else f" (time of day {format_time_of_day(frame.time)})"
    )
    lines = [f"job {frame.job} frame {frame.frame}{when}: {frame.state}"]
    for t in tasks:
        x, y, w, h = t.rect
        lines.append("")
        lines.append(
            f"tile {t.tile} ({w}×{h} at {x},{y}): {t.state}, "
            f"{plural(len(t.attempts), 'attempt')}"
        )
        for a in t.attempts:
            lines.extend(_attempt(a))
    return "\n".join(lines)


def _attempt(a: Attempt) -> list[str]:
    started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(a.started))
    took = "" if a.seconds is None else f" after {format_seconds(a.seconds)}"
    lines = [
        f"  attempt {a.attempt}: {a.outcome}{took} on {printable(a.worker)}, started {started}"
    ]
    if a.message:
        lines.append(f"    error: {printable(a.message)}")
    if a.log:
        lines.extend(f"    | {printable(line)}" for line in a.log.splitlines())
    return lines


#: name, help, arguments, handler, as :data:`dusk.cli.COMMANDS` takes them.
COMMANDS: Commands = [
    (
        "log",
        "a frame's tiles: every attempt, its worker, outcome and render log",
        _args_log,
        cmd_log,
    ),
    (
        "requeue",
        "render frames of a job again (done, failed or cancelled)",
        _args_requeue,
        cmd_requeue,
    ),
]
