"""The ``dusk`` command: the Python API behind a command line.

Output is for people and scripts at once: each command prints what it did
on standard output (``dusk submit`` the job id alone on its last line, so
``JOB=$(dusk submit s.json | tail -n1)`` works), progress bars go to
standard error, and any failure is one line ``dusk: error: MESSAGE`` on
standard error with exit status 1, never a traceback.

Commands are registered in :data:`COMMANDS` (name, help, arguments,
handler). Settings (URL, token) are resolved only when a command first
needs them, so ``dusk scene``, which talks to no coordinator, works
without any.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from . import config
from ._version import __version__
from .cli_workers import COMMANDS as WORKER_COMMANDS
from .client import Client, Job, format_seconds
from .errors import DuskError
from .models import FrameStatus, JobStatus
from .scene import dumps
from .scenes import load_scene, rebase_meshes
from .video import DEFAULT_FPS, encode

Handler = Callable[[argparse.Namespace, "Context"], int]


@dataclass
class Context:
    """What commands need: the settings, resolved on first use, and a client."""

    coordinator: str | None = None
    token_file: str | None = None
    data: str | None = None
    ca_file: str | None = None
    resolved: config.Settings | None = None

    @property
    def settings(self) -> config.Settings:
        if self.resolved is None:
            self.resolved = config.resolve(
                self.coordinator, self.token_file, self.data, ca_file=self.ca_file
            )
        return self.resolved

    def client(self) -> Client:
        settings = self.settings
        return Client(
            settings.urls, config.require_token(settings), ca_file=settings.ca_file
        )

    def job(self, job_id: int) -> Job:
        return self.client().job(job_id)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0, 1 on an error)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.handler is None:
        parser.print_usage(sys.stderr)
        print("dusk: error: a command is required", file=sys.stderr)
        return 2
    ctx = Context(args.coordinator, args.token_file, args.data, args.ca_file)
    try:
        handler: Handler = args.handler
        return handler(args, ctx)
    except DuskError as err:
        print(f"dusk: error: {_explain(err, ctx.resolved)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("dusk: interrupted", file=sys.stderr)
        return 130


def _explain(err: DuskError, settings: config.Settings | None) -> str:
    """The error as one line, with a hint where the cause may be our settings."""
    message = " ".join(str(err).split())
    if settings is None:
        return message
    if err.status in (401, 403) and settings.token_source:
        message += f" (token from {settings.token_source})"
    elif "TLS certificate cannot be verified" in message and settings.ca_source:
        message += f" (CA file {settings.ca_file} from {settings.ca_source})"
    elif err.code == "unreachable" and settings.url_source == "default":
        message += (
            " (the default address; give --coordinator, DUSK_COORDINATOR or --data)"
        )
    return message


# ---------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    """The argument parser; the global options work before or after the command."""
    parser = argparse.ArgumentParser(
        prog="dusk",
        description="Submit scenes to a dusk render farm and follow their jobs.",
        epilog="The coordinator's URL comes from --coordinator, DUSK_COORDINATOR, "
        "DATA/address, or http://127.0.0.1:8470; the token from DUSK_TOKEN, "
        "--token-file, or DATA/client.token. --coordinator and DUSK_COORDINATOR "
        "may list several coordinators of one farm, comma-separated: each request "
        "goes to the next when one cannot be reached or answers 5xx. For an "
        "https:// coordinator with a certificate from the farm's own CA, give "
        "that CA with --ca-file or DUSK_CA_FILE.",
    )
    parser.add_argument("--version", action="version", version=f"dusk {__version__}")
    _global_options(parser, defaults=True)
    parser.set_defaults(handler=None)
    commands = parser.add_subparsers(title="commands", metavar="COMMAND")
    for name, help_text, add_arguments, handler in COMMANDS:
        # help is %-formatted by argparse, the description is not.
        description = help_text.replace("%%", "%")
        sub = commands.add_parser(name, help=help_text, description=description)
        _global_options(sub, defaults=False)
        add_arguments(sub)
        sub.set_defaults(handler=handler)
    return parser


def _global_options(parser: argparse.ArgumentParser, *, defaults: bool) -> None:
    # On the subcommands the defaults are suppressed, so that an option
    # given before the command is not reset by the subcommand's parser.
    default = None if defaults else argparse.SUPPRESS
    group = parser.add_argument_group("coordinator")
    group.add_argument(
        "--coordinator",
        metavar="URL[,URL...]",
        default=default,
        help="coordinator address, or several, tried in order",
    )
    group.add_argument(
        "--token-file", metavar="FILE", default=default, help="client token file"
    )
    group.add_argument(
        "--data", metavar="DIR", default=default, help="the coordinator's data folder"
    )
    group.add_argument(
        "--ca-file",
        metavar="FILE",
        default=default,
        help="PEM CA certificate(s) to trust for https:// besides the built-in "
        "roots (default: $DUSK_CA_FILE)",
    )


def _job_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a job id: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"not a job id: {text!r}")
    return value


def _args_job(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("job", type=_job_id, metavar="JOB", help="job id")


def _args_submit(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scene",
        type=Path,
        metavar="SCENE",
        help="a scene file (.json) or a scene script (.py)",
    )
    parser.add_argument(
        "--frames", metavar="LIST", help="frame list, e.g. 0-509x10 or 3,5-10"
    )
    parser.add_argument("--size", metavar="WxH", help="image size, e.g. 256x256")
    parser.add_argument("--aa", type=int, metavar="N", help="N×N samples per pixel")
    parser.add_argument(
        "--glossy-samples", type=int, metavar="N", help="rays at a glossy hit"
    )
    parser.add_argument(
        "--tile", type=int, metavar="N", help="split frames into N×N tiles"
    )
    parser.add_argument("--name", help="job name (default: the scene file's stem)")
    parser.add_argument(
        "--priority", type=int, default=0, metavar="P", help="higher runs first"
    )
    parser.add_argument(
        "--requires",
        metavar="TAG,...",
        help="worker pools: the job's tasks go only to workers with every one "
        "of these tags (dusk-worker --tags)",
    )
    parser.add_argument(
        "--client-token",
        metavar="TOKEN",
        help="idempotency key: submitting again with the same token returns "
        "the first job instead of a new one (resume a long render)",
    )
    parser.add_argument(
        "--wait", action="store_true", help="wait for the job to finish"
    )
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="wait, then fetch frames to DIR"
    )
    _video(parser)
    _quiet(parser)


def _args_status(parser: argparse.ArgumentParser) -> None:
    _args_job(parser)
    parser.add_argument("--json", action="store_true", help="print the job's raw JSON")


def _args_jobs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the raw JSON")


def _args_wait(parser: argparse.ArgumentParser) -> None:
    _args_job(parser)
    _quiet(parser)


def _args_fetch(parser: argparse.ArgumentParser) -> None:
    _args_job(parser)
    parser.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="output folder"
    )
    _video(parser)
    _quiet(parser)


def _args_scene(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "script", type=Path, metavar="SCRIPT.py", help="the scene script (or a .json)"
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="OUT.json",
        help="write the JSON here (default: standard output); mesh paths are "
        "made relative to its folder",
    )


def _video(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--video",
        type=Path,
        metavar="FILE",
        help="also encode the frames, in frame order, into FILE (H.264 .mp4)",
    )
    parser.add_argument(
        "--fps",
        type=_fps,
        default=DEFAULT_FPS,
        metavar="N",
        help=f"video frame rate (default {DEFAULT_FPS:g})",
    )


def _fps(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a frame rate: {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"not a frame rate: {text!r}")
    return value


def _args_priority(parser: argparse.ArgumentParser) -> None:
    _args_job(parser)
    parser.add_argument("priority", type=int, metavar="P", help="new priority")


def _quiet(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


# --------------------------------------------------------------- commands


def cmd_submit(args: argparse.Namespace, ctx: Context) -> int:
    if args.video is not None and args.out is None:
        raise DuskError(
            None, "bad_request", "--video needs --out DIR, the folder for the frames"
        )
    job = ctx.client().submit(
        args.scene,
        frames=args.frames,
        size=args.size,
        aa=args.aa,
        glossy_samples=args.glossy_samples,
        tile=args.tile,
        name=args.name,
        priority=args.priority,
        client_token=args.client_token,
        requires=_tags(args.requires),
    )
    # The id first, so that it is known even if waiting fails; everything
    # after goes to stderr and the id stays the last line of stdout.
    print(job.id, flush=True)
    if args.wait or args.out is not None:
        status = job.wait(progress=not args.quiet)
        print(
            f"job {job.id} done: {status.frames_done}/{status.frames_total} frames",
            file=sys.stderr,
        )
        if args.out is not None:
            paths = job.fetch(args.out, progress=not args.quiet)
            print(f"{len(paths)} frames in {args.out.resolve()}", file=sys.stderr)
            if args.video is not None:
                _encode(paths, args.video, args.fps, sys.stderr)
    return 0


def cmd_status(args: argparse.Namespace, ctx: Context) -> int:
    status = ctx.job(args.job).last_status
    assert status is not None
    if args.json:
        print(json.dumps(status.raw, indent=2))
    else:
        print(format_status(status))
    return 0


def cmd_jobs(args: argparse.Namespace, ctx: Context) -> int:
    jobs = [job.last_status for job in ctx.client().jobs() if job.last_status]
    if args.json:
        print(json.dumps({"jobs": [s.raw for s in jobs]}, indent=2))
    else:
        for status in jobs:
            print(format_job_line(status))
    return 0


def cmd_wait(args: argparse.Namespace, ctx: Context) -> int:
    status = Job(ctx.client(), args.job).wait(progress=not args.quiet)
    print(f"job {status.id} done: {status.frames_done}/{status.frames_total} frames")
    return 0


def cmd_fetch(args: argparse.Namespace, ctx: Context) -> int:
    job = Job(ctx.client(), args.job)
    paths = job.fetch(args.out, progress=not args.quiet)
    status = job.last_status
    if status is not None and status.frames_done < status.frames_total:
        print(
            f"dusk: job {job.id} is {status.state}: "
            f"{status.frames_done} of {status.frames_total} frames finished",
            file=sys.stderr,
        )
    print(f"{len(paths)} frames in {args.out.resolve()}")
    if args.video is not None:
        if not paths:
            raise DuskError(
                None, "no_frames", f"job {job.id} has no finished frames to encode"
            )
        _encode(paths, args.video, args.fps, sys.stdout)
    return 0


def _encode(paths: list[Path], video: Path, fps: float, stream: TextIO) -> None:
    encode(paths, video, fps)
    print(f"video {video.resolve()}: {len(paths)} frames at {fps:g} fps", file=stream)


def cmd_scene(args: argparse.Namespace, ctx: Context) -> int:
    script: Path = args.script
    scene = load_scene(script)
    if args.output is None:
        sys.stdout.write(dumps(scene) + "\n")
        return 0
    out: Path = args.output
    rebase_meshes(scene, script.parent, out.parent, what=str(script))
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(dumps(scene) + "\n", encoding="utf-8")
    except OSError as err:
        raise DuskError(
            None, "io_error", f"cannot write {out}: {err.strerror or err}"
        ) from err
    print(f"wrote {out.resolve()}")
    return 0


def cmd_cancel(args: argparse.Namespace, ctx: Context) -> int:
    status = Job(ctx.client(), args.job).cancel()
    print(
        f"job {status.id} {status.state}: {status.frames_done}/{status.frames_total} frames kept"
    )
    return 0


def cmd_retry(args: argparse.Namespace, ctx: Context) -> int:
    status = Job(ctx.client(), args.job).retry()
    left = status.frames_total - status.frames_done
    print(f"job {status.id} {status.state}: {left} frames to render")
    return 0


def cmd_priority(args: argparse.Namespace, ctx: Context) -> int:
    status = Job(ctx.client(), args.job).set_priority(args.priority)
    print(f"job {status.id} priority {status.priority}")
    return 0


def cmd_delete(args: argparse.Namespace, ctx: Context) -> int:
    Job(ctx.client(), args.job).delete()
    print(f"job {args.job} deleted")
    return 0


#: name, help, arguments, handler: the subcommands in the order --help lists them.
COMMANDS: list[tuple[str, str, Callable[[argparse.ArgumentParser], None], Handler]] = [
    (
        "submit",
        "upload a scene's meshes and submit it as a job",
        _args_submit,
        cmd_submit,
    ),
    (
        "scene",
        "run a scene script and write its scene as JSON",
        _args_scene,
        cmd_scene,
    ),
    ("status", "a job's state, tasks and frames", _args_status, cmd_status),
    ("jobs", "every job, newest first, one line each", _args_jobs, cmd_jobs),
    ("wait", "wait for a job to finish, with a progress bar", _args_wait, cmd_wait),
    (
        "fetch",
        "download a job's finished frames as DIR/%%04d.png",
        _args_fetch,
        cmd_fetch,
    ),
    ("cancel", "stop a job; finished frames stay", _args_job, cmd_cancel),
    (
        "retry",
        "queue a failed or cancelled job's unfinished work again",
        _args_job,
        cmd_retry,
    ),
    (
        "priority",
        "change a job's priority (higher runs first)",
        _args_priority,
        cmd_priority,
    ),
    ("delete", "delete a job and its frames", _args_job, cmd_delete),
]
COMMANDS += WORKER_COMMANDS


# ------------------------------------------------------------- formatting


def format_job_line(status: JobStatus) -> str:
    """One job on one line: id, state, frames, priority, name."""
    frames = f"{status.frames_done}/{status.frames_total}"
    return (
        f"{status.id:>5}  {status.state:<9}  {frames:>11} frames  "
        f"priority {status.priority:<3}  {status.name}"
    )


def format_status(status: JobStatus) -> str:
    """A readable summary of one job, then a table of its frames."""
    t = status.tasks
    lines = [
        f"job {status.id} {json.dumps(status.name)}: {status.state}, priority {status.priority}",
        f"frames   {status.frames_done}/{status.frames_total} done",
        f"tasks    {t.queued} queued, {t.leased} leased, {t.done} done, {t.failed} failed",
    ]
    if status.width is not None and status.height is not None:
        split = f"tiles of {status.tile}" if status.tile else "one task a frame"
        lines.append(f"image    {status.width}x{status.height}, {split}")
    if status.build:
        lines.append(f"build    {status.build}")
    requires = status.raw.get("requires")
    if isinstance(requires, list) and requires:
        lines.append(f"requires {', '.join(str(t) for t in requires)}")
    rate = []
    if status.tiles_per_second is not None:
        rate.append(f"{status.tiles_per_second:.1f} tiles/s")
    if status.eta_seconds is not None and not status.finished:
        rate.append(f"ETA {format_seconds(status.eta_seconds)}")
    if rate:
        lines.append(f"rate     {', '.join(rate)}")
    if status.error:
        lines.append(f"error    {' '.join(status.error.split())}")
    warning = status.raw.get("warning")
    if isinstance(warning, str) and warning:
        lines.append(f"warning  {warning}")
    if status.frames:
        lines.append("")
        lines.append(
            f"{'frame':>6}  {'time':>9}  {'state':<11}  {'wall s':>8}  {'cpu s':>8}  {'rmse':>9}"
        )
        for f in status.frames:
            # Times are sums over finished tiles: none yet shows as "-", not 0.
            started = f.done or bool(f.tiles_done)
            wall = _num(f.wall_seconds if started else None, ".3f")
            cpu = _num(f.cpu_seconds if started else None, ".3f")
            lines.append(
                f"{f.frame:>6}  {_num(f.time, '.4f'):>9}  {_frame_state(f):<11}  "
                f"{wall:>8}  {cpu:>8}  {_num(f.rmse, '.3g'):>9}"
            )
    return "\n".join(lines)


def _frame_state(frame: FrameStatus) -> str:
    if frame.done:
        return "done"
    if frame.tiles_done and frame.tiles_total:
        return f"{frame.tiles_done}/{frame.tiles_total} tiles"
    return "pending"


def _num(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


if __name__ == "__main__":
    sys.exit(main())


def _tags(text: str | None) -> list[str] | None:
    """``a,b`` as a list of tags (the coordinator checks each)."""
    if text is None:
        return None
    return [t.strip() for t in text.split(",") if t.strip()]
