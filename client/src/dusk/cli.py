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

Text that comes from the coordinator (names, states, messages) is printed
through :func:`dusk.text.printable`, so control characters in it reach the
terminal escaped. A closed pipe (``dusk status 7 | head``) ends the command
quietly with exit status 141, as for a program killed by SIGPIPE.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn, TextIO

from . import config
from ._version import __version__
from .cli_frames import COMMANDS as FRAME_COMMANDS
from .cli_workers import COMMANDS as WORKER_COMMANDS
from .client import FORMATS, Client, Job, format_seconds
from .errors import DuskError
from .models import FrameStatus, JobStatus
from .scene import dumps
from .scene.script import parse_params
from .scenes import load_scene, rebase_meshes
from .text import noun, plural, printable
from .times import TimeRange, format_time_of_day
from .video import DEFAULT_FPS, check_video_name, encode

#: The exit status after a closed pipe: 128 + SIGPIPE, what a shell reports
#: for a program that SIGPIPE ended.
EXIT_BROKEN_PIPE = 141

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
    """Run the command line; return the exit status (0, 1 on an error, 2 for
    a usage error, 130 when interrupted, 141 when the output pipe closed)."""
    try:
        try:
            return _main(argv)
        finally:
            # Buffered output meets a closed pipe here, not at exit, where
            # Python would print the error instead of raising it.
            sys.stdout.flush()
            sys.stderr.flush()
    except BrokenPipeError:
        _drop_closed_streams()
        return EXIT_BROKEN_PIPE


def _drop_closed_streams() -> None:
    """Point standard output and error, where their pipe closed, at
    /dev/null, so that nothing more (Python's own flush at exit included)
    fails on them."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (BrokenPipeError, ValueError):
                try:
                    os.dup2(devnull, stream.fileno())
                    stream.flush()
                except (OSError, ValueError):
                    pass
    finally:
        os.close(devnull)


def _main(argv: Sequence[str] | None) -> int:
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
        message = printable(_explain(err, ctx.resolved))
        print(f"dusk: error: {message}", file=sys.stderr)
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


class Parser(argparse.ArgumentParser):
    """argparse with suggestions: a mistyped command or option gets the
    nearest real one (``did you mean submit?``), and an unknown option of
    a command is reported with that command's usage, not the top level's
    (argparse leaves unknown options to the top-level parser)."""

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: Any = None
    ) -> tuple[argparse.Namespace, list[str]]:
        args = sys.argv[1:] if args is None else list(args)
        self._check_options_before_command(args)
        parsed, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(self._unrecognized(extras))
        return parsed, extras

    def _options(self) -> list[str]:
        return [
            option
            for action in self._actions
            for option in action.option_strings
            if action.help is not argparse.SUPPRESS
        ]

    def _check_options_before_command(self, args: Sequence[str]) -> None:
        """An unknown option before the command (``dusk --coordinatr X
        jobs``) would otherwise make its value look like a mistyped
        command; name the option instead."""
        commands = [
            name
            for action in self._actions
            if isinstance(action, argparse._SubParsersAction)
            for name in action.choices or ()
        ]
        if not commands:
            return
        options = self._options()
        for arg in args:
            if arg in commands or arg == "--":
                return
            name = arg.split("=", 1)[0]
            # argparse takes unambiguous prefixes (--coord) as the option.
            if arg.startswith("-") and not any(o.startswith(name) for o in options):
                self.error(self._unrecognized([arg]))

    def _unrecognized(self, extras: list[str]) -> str:
        options = [o for o in self._options() if o.startswith("--")]
        hints: dict[str, str] = {}
        for arg in extras:
            if arg.startswith("-"):
                name = arg.split("=", 1)[0]
                close = difflib.get_close_matches(name, options, n=1)
                if close:
                    hints[name] = close[0]
        if len(extras) == 1:
            arg = extras[0]
            name = arg.split("=", 1)[0]
            message = f"unrecognized argument {arg}"
            if name in hints:
                return f"{message}; did you mean {hints[name]}?"
            return message
        parts = [f"unrecognized arguments: {' '.join(extras)}"]
        parts += [f"{name}: did you mean {close}?" for name, close in hints.items()]
        return "; ".join(parts)

    def _check_value(self, action: argparse.Action, value: Any) -> None:
        if (
            isinstance(action, argparse._SubParsersAction)
            and action.choices is not None
            and value not in action.choices
        ):
            names = list(action.choices)
            close = difflib.get_close_matches(str(value), names, n=1)
            hint = (
                f"did you mean {close[0]}?"
                if close
                else f"commands: {', '.join(names)}"
            )
            raise argparse.ArgumentError(None, f"unknown command {value!r}; {hint}")
        super()._check_value(action, value)

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {printable(message)}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser; the global options work before or after the command."""
    parser = Parser(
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
    _param(parser)
    parser.add_argument(
        "--frames",
        metavar="LIST",
        help="frame list, e.g. 0-509x10 or 3,5-10 (with --times: of the range's frames)",
    )
    when = parser.add_argument_group(
        "time of day",
        "Render a range of times of day, frame i at START + i*step hours, or "
        "one still. Times are hours (17.5) or H:MM (17:30). The range has "
        "round((END-START)/step)+1 frames, so its last frame is the step "
        "nearest END, up to half a step before or after it.",
    )
    times = when.add_mutually_exclusive_group()
    times.add_argument(
        "--times",
        metavar="START-END",
        help="a range of times of day, e.g. 17:00-17:30; needs --step, or --speed",
    )
    times.add_argument(
        "--time", metavar="T", help="one still at this time of day, e.g. 17:30"
    )
    steps = when.add_mutually_exclusive_group()
    steps.add_argument(
        "--step", metavar="HOURS", help="hours between frames, e.g. 0.05 or 0:03"
    )
    steps.add_argument(
        "--speed",
        metavar="HOURS_PER_SECOND",
        help="hours of the day a second of video: the step is SPEED/FPS, with "
        f"--fps N (default {DEFAULT_FPS:g})",
    )
    parser.add_argument("--size", metavar="WxH", help="image size, e.g. 256x256")
    parser.add_argument("--aa", type=int, metavar="N", help="N×N samples per pixel")
    parser.add_argument(
        "--glossy-samples", type=int, metavar="N", help="rays at a glossy hit"
    )
    parser.add_argument(
        "--target-error",
        type=float,
        metavar="E",
        help="adaptive sampling: passes per pixel until the relative standard "
        "error of its luminance is at most E, e.g. 0.02 (render.targetError)",
    )
    parser.add_argument(
        "--tile", type=int, metavar="N", help="split frames into N×N tiles"
    )
    parser.add_argument("--name", help="job name (default: the scene file's stem)")
    parser.add_argument(
        "--priority", type=int, default=0, metavar="P", help="higher runs first"
    )
    parser.add_argument(
        "--format",
        choices=FORMATS,
        help="the frames' format: png (8-bit sRGB, the default), png16 (16-bit) "
        "or exr (linear radiance, 32-bit float; fetched as NNNN.exr)",
    )
    parser.add_argument(
        "--requires",
        metavar="TAG,...",
        help="worker pools: the job's tasks go only to workers with every one "
        "of these tags (dusk-worker --tags)",
    )
    parser.add_argument(
        "--notify",
        metavar="URL",
        help="POST a signed JSON event to URL when the job is done, failed or "
        "cancelled ('' for none, even with the farm's default); the host must "
        "be on loopback or on the coordinator's --notify-allow list",
    )
    parser.add_argument(
        "--submitted-by",
        metavar="NAME",
        help="who the dashboard shows as the submitter [default: user@host]; "
        "'' for none",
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
    parser.add_argument(
        "--frames",
        metavar="LIST",
        help="only these frames, e.g. 0-509x10 or 3,5-10 (as submit --frames)",
    )
    _video(parser)
    _quiet(parser)


def _args_thumbnail(parser: argparse.ArgumentParser) -> None:
    _args_job(parser)
    parser.add_argument("frame", type=int, metavar="FRAME", help="frame number")
    parser.add_argument(
        "-o", "--output", type=Path, required=True, metavar="OUT.png", help="where"
    )
    parser.add_argument(
        "--size",
        type=int,
        metavar="N",
        help="pixels on the longest side, 16 to 1024 (default 256)",
    )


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
    _param(parser)


def _param(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        dest="params",
        metavar="NAME=VALUE",
        help="a keyword argument for the script's scene(), as a string, e.g. "
        "--param look=seed; may be repeated",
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


def _args_rename(parser: argparse.ArgumentParser) -> None:
    _args_job(parser)
    parser.add_argument("name", metavar="NAME", help="the new name")


def _args_delete(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "job", type=_job_id, metavar="JOB", nargs="?", help="job id (or --older-than)"
    )
    parser.add_argument(
        "--older-than",
        type=float,
        metavar="DAYS",
        help="instead of one job, every job that ended (done, failed or "
        "cancelled) more than DAYS days ago",
    )
    parser.add_argument(
        "-f",
        "--force",
        action="store_true",
        help="delete a queued or running job without asking (needed when "
        "standard input is not a terminal)",
    )


def _quiet(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def _delete_older_than(ctx: Context, days: float) -> int:
    """Deletes every job that ended over ``days`` days ago, as the
    coordinator's ``--retain-days`` does."""
    if not (math.isfinite(days) and days >= 0):
        raise DuskError(
            None, "bad_request", "--older-than: a number of days, 0 or more"
        )
    before = time.time() - days * 86400
    old = [
        job
        for job in ctx.client().iter_jobs()
        if job.last_status is not None
        and job.last_status.finished
        and job.last_status.ended is not None
        and job.last_status.ended < before
    ]
    for job in old:
        job.delete()
        print(f"job {job.id} deleted")
    print(f"{plural(len(old), 'job')} deleted (ended over {days:g} days ago)")
    return 0


# --------------------------------------------------------------- commands


def cmd_submit(args: argparse.Namespace, ctx: Context) -> int:
    if args.video is not None and args.out is None:
        raise DuskError(
            None, "bad_request", "--video needs --out DIR, the folder for the frames"
        )
    if args.video is not None:
        check_video_name(args.video)
    times = _time_range(args)
    params = parse_params(args.params)
    job = ctx.client().submit(
        args.scene,
        params=params,
        frames=args.frames,
        size=args.size,
        aa=args.aa,
        glossy_samples=args.glossy_samples,
        target_error=args.target_error,
        tile=args.tile,
        name=args.name,
        priority=args.priority,
        client_token=args.client_token,
        requires=_tags(args.requires),
        times=times,
        time=args.time,
        format=args.format,
        notify=args.notify,
        submitted_by=args.submitted_by,
    )
    # The id first, so that it is known even if waiting fails; everything
    # after goes to stderr and the id stays the last line of stdout.
    print(job.id, flush=True)
    if args.wait or args.out is not None:
        status = job.wait(progress=not args.quiet, notices=True)
        print(f"job {job.id} done: {_done_of(status)}", file=sys.stderr)
        if args.out is not None:
            paths = job.fetch(args.out, progress=not args.quiet)
            print(
                f"{plural(len(paths), 'frame')} in {args.out.resolve()}",
                file=sys.stderr,
            )
            if args.video is not None:
                _encode(paths, args.video, args.fps, sys.stderr)
    return 0


def _time_range(args: argparse.Namespace) -> TimeRange | None:
    """``--times`` with ``--step`` or ``--speed`` (and ``--fps``), checked."""
    if args.times is None:
        if args.step is not None or args.speed is not None:
            flag = "--step" if args.step is not None else "--speed"
            raise DuskError(None, "bad_times", f"{flag} needs --times START-END")
        return None
    if args.step is None and args.speed is None:
        raise DuskError(
            None,
            "bad_times",
            f"--times {args.times} needs --step HOURS, or --speed "
            "HOURS_PER_SECOND with --fps N",
        )
    if args.speed is not None:
        return TimeRange.parse(args.times, fps=args.fps, speed=args.speed)
    return TimeRange.parse(args.times, step=args.step)


def _done_of(status: JobStatus) -> str:
    """``3/24 frames``, ``1/1 frame``."""
    total = status.frames_total
    return f"{status.frames_done}/{total} {noun(total, 'frame')}"


def _json(data: Any) -> str:
    """JSON as ``--json`` prints it: json.dumps escapes every control
    character but DEL, which is escaped here too."""
    return json.dumps(data, indent=2).replace("\x7f", "\\u007f")


def cmd_status(args: argparse.Namespace, ctx: Context) -> int:
    status = ctx.job(args.job).last_status
    assert status is not None
    if args.json:
        print(_json(status.raw))
    else:
        print(format_status(status))
    return 0


def cmd_jobs(args: argparse.Namespace, ctx: Context) -> int:
    jobs = [job.last_status for job in ctx.client().jobs() if job.last_status]
    if args.json:
        print(_json({"jobs": [s.raw for s in jobs]}))
    elif not jobs:
        print("no jobs")
    else:
        for status in jobs:
            print(format_job_line(status))
    return 0


def cmd_wait(args: argparse.Namespace, ctx: Context) -> int:
    status = Job(ctx.client(), args.job).wait(progress=not args.quiet, notices=True)
    print(f"job {status.id} done: {_done_of(status)}")
    return 0


def cmd_fetch(args: argparse.Namespace, ctx: Context) -> int:
    job = Job(ctx.client(), args.job)
    if args.video is not None and args.frames is not None:
        raise DuskError(
            None, "bad_request", "--video encodes every finished frame: no --frames"
        )
    if args.video is not None:
        check_video_name(args.video)
    paths = job.fetch(args.out, progress=not args.quiet, frames=args.frames)
    status = job.last_status
    if status is not None and status.frames_done < status.frames_total:
        total = status.frames_total
        print(
            f"dusk: job {job.id} is {printable(status.state)}: "
            f"{status.frames_done} of {plural(total, 'frame')} finished",
            file=sys.stderr,
        )
    print(f"{plural(len(paths), 'frame')} in {args.out.resolve()}")
    if args.video is not None:
        if not paths:
            raise DuskError(
                None, "no_frames", f"job {job.id} has no finished frames to encode"
            )
        _encode(paths, args.video, args.fps, sys.stdout)
    return 0


def cmd_thumbnail(args: argparse.Namespace, ctx: Context) -> int:
    png = Job(ctx.client(), args.job).thumbnail(args.frame, args.output, args.size)
    print(
        f"thumbnail of frame {args.frame} ({len(png)} bytes) in {args.output.resolve()}"
    )
    return 0


def _encode(paths: list[Path], video: Path, fps: float, stream: TextIO) -> None:
    encode(paths, video, fps)
    print(
        f"video {video.resolve()}: {plural(len(paths), 'frame')} at {fps:g} fps",
        file=stream,
    )


def cmd_scene(args: argparse.Namespace, ctx: Context) -> int:
    script: Path = args.script
    scene = load_scene(script, parse_params(args.params))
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
    print(f"job {status.id} {printable(status.state)}: {_done_of(status)} kept")
    return 0


def cmd_pause(args: argparse.Namespace, ctx: Context) -> int:
    status = Job(ctx.client(), args.job).pause()
    leased = status.tasks.leased
    print(
        f"job {status.id} {printable(status.state)}: nothing more is handed out; "
        f"{plural(leased, 'task')} already leased will finish"
    )
    return 0


def cmd_resume(args: argparse.Namespace, ctx: Context) -> int:
    status = Job(ctx.client(), args.job).resume()
    left = status.frames_total - status.frames_done
    print(
        f"job {status.id} {printable(status.state)}: "
        f"{plural(left, 'frame')} to render"
    )
    return 0


def cmd_retry(args: argparse.Namespace, ctx: Context) -> int:
    status = Job(ctx.client(), args.job).retry()
    left = status.frames_total - status.frames_done
    print(
        f"job {status.id} {printable(status.state)}: "
        f"{plural(left, 'frame')} to render"
    )
    return 0


def cmd_priority(args: argparse.Namespace, ctx: Context) -> int:
    status = Job(ctx.client(), args.job).set_priority(args.priority)
    print(f"job {status.id} priority {status.priority}")
    return 0


def cmd_rename(args: argparse.Namespace, ctx: Context) -> int:
    status = Job(ctx.client(), args.job).rename(args.name)
    print(f"job {status.id} renamed {_quoted(status.name)}")
    return 0


def cmd_delete(args: argparse.Namespace, ctx: Context) -> int:
    if (args.job is None) == (args.older_than is None):
        raise DuskError(
            None, "bad_request", "delete takes a JOB or --older-than DAYS (one of them)"
        )
    if args.older_than is not None:
        return _delete_older_than(ctx, args.older_than)
    job = Job(ctx.client(), args.job)
    if not args.force:
        status = job.status()
        if not status.finished:
            what = (
                f"job {status.id} {_quoted(status.name)} is "
                f"{printable(status.state)} ({_done_of(status)})"
            )
            if not _interactive():
                raise DuskError(
                    None,
                    "needs_force",
                    f"{what}; not a terminal to ask on, so pass --force "
                    "to delete it",
                )
            if not _confirm(f"{what}; delete it and its frames? [y/N] "):
                print(f"job {status.id} not deleted", file=sys.stderr)
                return 1
    job.delete()
    print(f"job {args.job} deleted")
    return 0


def _interactive() -> bool:
    """Whether there is a person to ask: standard input is a terminal."""
    stdin = sys.stdin
    return stdin is not None and stdin.isatty()


def _confirm(question: str) -> bool:
    """Asks on stderr, reads a line from stdin: yes only for y or yes."""
    sys.stderr.write(question)
    sys.stderr.flush()
    answer = sys.stdin.readline()
    if not answer.endswith("\n"):
        sys.stderr.write("\n")  # end of input: the next line starts clean
    return answer.strip().lower() in ("y", "yes")


def _quoted(name: str) -> str:
    """A job name in double quotes, control characters escaped."""
    return '"' + printable(name).replace('"', '\\"') + '"'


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
        "download a job's finished frames as DIR/%%04d.png (.exr for EXR jobs)",
        _args_fetch,
        cmd_fetch,
    ),
    (
        "thumbnail",
        "a small PNG of a frame, finished or with the tiles in so far",
        _args_thumbnail,
        cmd_thumbnail,
    ),
    ("cancel", "stop a job; finished frames stay", _args_job, cmd_cancel),
    (
        "pause",
        "hand out nothing more from a job; leased tasks finish and are kept",
        _args_job,
        cmd_pause,
    ),
    ("resume", "let a paused job run again", _args_job, cmd_resume),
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
    ("rename", "change a job's name", _args_rename, cmd_rename),
    (
        "delete",
        "delete a job and its frames; a queued or running one only after "
        "asking (or with --force)",
        _args_delete,
        cmd_delete,
    ),
]
COMMANDS += FRAME_COMMANDS + WORKER_COMMANDS


# ------------------------------------------------------------- formatting


def format_job_line(status: JobStatus) -> str:
    """One job on one line: id, state, frames, priority, name."""
    frames = f"{status.frames_done}/{status.frames_total}"
    return (
        f"{status.id:>5}  {printable(status.state):<9}  {frames:>11} "
        f"{noun(status.frames_total, 'frame'):<6}  "
        f"priority {status.priority:<3}  {printable(status.name)}"
    )


def format_verification(v: object) -> str | None:
    """How much of a job was verified by re-rendering, in a line (``None``
    from a coordinator without verification, or with nothing sampled)."""
    if not isinstance(v, dict) or not v.get("sampled"):
        return None
    parts = [
        f"{v.get('matched', 0)} of {plural(int(v['sampled']), 'sampled tile')} "
        "rendered again and identical"
    ]
    for key, what in (
        ("mismatched", "different"),
        ("pending", "waiting for another worker"),
        ("dropped", "dropped"),
        ("convicted", "convicted a worker"),
        ("undecided", "undecided"),
        ("suspect_frames", "suspect frames rendering again"),
    ):
        if v.get(key):
            parts.append(f"{v[key]} {what}")
    return ", ".join(parts)


def format_status(status: JobStatus) -> str:
    """A readable summary of one job, then a table of its frames."""
    t = status.tasks
    lines = [
        f"job {status.id} {_quoted(status.name)}: {printable(status.state)}, "
        f"priority {status.priority}",
        f"frames   {status.frames_done}/{status.frames_total} done",
        f"tasks    {t.queued} queued, {t.leased} leased, {t.done} done, {t.failed} failed"
        + (f", {t.cancelled} cancelled" if t.cancelled else ""),
    ]
    if status.width is not None and status.height is not None:
        split = f"tiles of {status.tile}" if status.tile else "one task a frame"
        lines.append(f"image    {status.width}x{status.height}, {split}")
    if status.build:
        lines.append(f"build    {printable(status.build)}")
    if status.format != "png":
        lines.append(f"format   {printable(status.format)}")
    requires = status.raw.get("requires")
    if isinstance(requires, list) and requires:
        lines.append(f"requires {printable(', '.join(str(t) for t in requires))}")
    rate = []
    if status.tiles_per_second is not None:
        rate.append(f"{status.tiles_per_second:.1f} tiles/s")
    if status.eta_seconds is not None and not status.finished:
        rate.append(f"ETA {format_seconds(status.eta_seconds)}")
    if rate:
        lines.append(f"rate     {', '.join(rate)}")
    if status.error:
        lines.append(f"error    {printable(' '.join(str(status.error).split()))}")
    warning = status.raw.get("warning")
    if isinstance(warning, str) and warning:
        lines.append(f"warning  {printable(warning)}")
    verified = format_verification(status.raw.get("verification"))
    if verified:
        lines.append(f"verified {verified}")
    if status.frames:
        lines.append("")
        lines.append(
            f"{'frame':>6}  {'time of day':>11}  {'state':<11}  {'wall s':>8}  "
            f"{'cpu s':>8}  {'rmse':>9}"
        )
        for f in status.frames:
            # Times are sums over finished tiles: none yet shows as "-", not 0.
            started = f.done or bool(f.tiles_done)
            wall = _num(f.wall_seconds if started else None, ".3f")
            cpu = _num(f.cpu_seconds if started else None, ".3f")
            when = "-" if f.time is None else format_time_of_day(f.time, seconds=True)
            lines.append(
                f"{f.frame:>6}  {when:>11}  {_frame_state(f):<11}  "
                f"{wall:>8}  {cpu:>8}  {_num(f.rmse, '.3g'):>9}"
            )
    return "\n".join(lines)


def _frame_state(frame: FrameStatus) -> str:
    if frame.done:
        return "done"
    if frame.state in ("failed", "cancelled"):
        return frame.state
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
