"""Typed views of the coordinator's JSON: jobs (``GET /v1/jobs/{id}``) and
workers (``GET /v1/workers``).

Parsing is lenient on purpose: fields the coordinator adds later are kept
in ``raw`` and otherwise ignored, and optional fields may be missing, so an
older client keeps working against a newer coordinator. Fields the client
cannot do without (``id``, ``state``) are required.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .errors import DuskError

#: States after which a job changes no more unless it is retried.
FINISHED_STATES = frozenset({"done", "failed", "cancelled"})


@dataclass(frozen=True)
class TaskCounts:
    """How many of a job's tasks (frames or tiles) are in each state."""

    queued: int = 0
    leased: int = 0
    done: int = 0
    failed: int = 0
    cancelled: int = 0

    @property
    def total(self) -> int:
        return self.queued + self.leased + self.done + self.failed + self.cancelled

    @classmethod
    def from_json(cls, data: Mapping[str, Any] | None) -> TaskCounts:
        data = data or {}
        return cls(
            queued=int(data.get("queued", 0)),
            leased=int(data.get("leased", 0)),
            done=int(data.get("done", 0)),
            failed=int(data.get("failed", 0)),
            cancelled=int(data.get("cancelled", 0)),
        )


@dataclass(frozen=True)
class FrameStatus:
    """One frame of a job; the times and ``rmse`` are set once it is done."""

    frame: int
    time: float | None
    done: bool
    wall_seconds: float | None = None
    cpu_seconds: float | None = None
    rmse: float | None = None
    url: str | None = None
    tiles_done: int | None = None
    tiles_total: int | None = None
    """Tile counts, when the coordinator sends them (not in API.md v1)."""
    state: str | None = None
    """``done``, ``rendering``, ``pending``, ``failed`` or ``cancelled``
    (coordinators before attempts leave it out)."""
    generation: int = 0
    """How many times the frame was requeued."""

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> FrameStatus:
        return cls(
            frame=int(data["frame"]),
            time=_opt_float(data.get("time")),
            done=bool(data.get("done", False)),
            wall_seconds=_opt_float(data.get("wall_seconds")),
            cpu_seconds=_opt_float(data.get("cpu_seconds")),
            rmse=_opt_float(data.get("rmse")),
            url=data.get("url"),
            tiles_done=_opt_int(data.get("tiles_done")),
            tiles_total=_opt_int(data.get("tiles_total")),
            state=data.get("state"),
            generation=int(data.get("generation") or 0),
        )


@dataclass(frozen=True)
class JobStatus:
    """A job as the coordinator last described it.

    ``frames`` is ``None`` in job lists (``GET /v1/jobs`` leaves them out)
    and a list in frame order otherwise. ``tile`` is the tile side when the
    job is split into tiles, ``None`` for one task a frame. ``raw`` is the
    JSON as received, for ``--json`` and for fields this client predates.
    """

    id: int
    state: str
    name: str = "job"
    priority: int = 0
    error: str | None = None
    build: str | None = None
    created: float | None = None
    width: int | None = None
    height: int | None = None
    tile: int | None = None
    frames_total: int = 0
    frames_done: int = 0
    tasks: TaskCounts = field(default_factory=TaskCounts)
    tiles_per_second: float | None = None
    eta_seconds: float | None = None
    frames: list[FrameStatus] | None = None
    format: str = "png"
    """The output format: ``png``, ``png16`` or ``exr`` (``png`` from
    coordinators older than formats)."""
    submitted_by: str | None = None
    """Who submitted it, as the submission said (``user@host``)."""
    started: float | None = None
    """The job's first lease (``None`` before, and from coordinators
    older than schema 8)."""
    ended: float | None = None
    """When it was done, failed or cancelled (``None`` while it can run)."""
    duration_seconds: float | None = None
    """``ended`` (or now) minus ``started``."""
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def finished(self) -> bool:
        """True once the job is done, failed or cancelled."""
        return self.state in FINISHED_STATES

    @classmethod
    def from_json(cls, data: Any) -> JobStatus:
        """Parse a job object; a shape the client cannot use is a DuskError."""
        if not isinstance(data, Mapping):
            raise DuskError(
                None, "bad_response", "the coordinator sent a job that is not an object"
            )
        try:
            split = data.get("split")
            tile = split.get("tile") if isinstance(split, Mapping) else None
            frames = data.get("frames")
            return cls(
                id=int(data["id"]),
                state=str(data["state"]),
                name=str(data.get("name", "job")),
                priority=int(data.get("priority", 0)),
                error=data.get("error"),
                build=data.get("build"),
                created=_opt_float(data.get("created")),
                width=_opt_int(data.get("width")),
                height=_opt_int(data.get("height")),
                tile=_opt_int(tile),
                frames_total=int(data.get("frames_total", 0)),
                frames_done=int(data.get("frames_done", 0)),
                tasks=TaskCounts.from_json(data.get("tasks")),
                tiles_per_second=_opt_float(data.get("tiles_per_second")),
                eta_seconds=_opt_float(data.get("eta_seconds")),
                format=str(data.get("format", "png")),
                submitted_by=data.get("submitted_by"),
                started=_opt_float(data.get("started")),
                ended=_opt_float(data.get("ended")),
                duration_seconds=_opt_float(data.get("duration_seconds")),
                frames=(
                    None
                    if frames is None
                    else [FrameStatus.from_json(f) for f in frames]
                ),
                raw=data,
            )
        except (KeyError, TypeError, ValueError) as err:
            raise DuskError(
                None,
                "bad_response",
                f"the coordinator sent a job this client cannot read: {err!r}",
            ) from err


def _opt_float(value: Any) -> float | None:
    return None if value is None else float(value)


def _opt_int(value: Any) -> int | None:
    return None if value is None else int(value)


#: What a worker may be doing (``GET /v1/workers``); later coordinators
#: may add states, which are kept as given.
WORKER_STATES = ("idle", "rendering", "draining", "offline", "quarantined")


@dataclass(frozen=True)
class WorkerTask:
    """The task a worker holds: which tile of which frame of which job, and
    since when (``None`` when the coordinator that leased it did not say).
    ``check``: it is a check's lease, the tile rendered again to verify a
    worker (``task`` is the check's id; ``False`` from coordinators that
    do not say)."""

    task: int
    job: int
    frame: int
    tile: int
    rect: tuple[int, int, int, int] | None = None
    since: float | None = None
    check: bool = False

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> WorkerTask:
        rect = data.get("rect")
        return cls(
            task=int(data["task"]),
            job=int(data["job"]),
            frame=int(data["frame"]),
            tile=int(data.get("tile", 0)),
            rect=(
                None
                if rect is None
                else (int(rect[0]), int(rect[1]), int(rect[2]), int(rect[3]))
            ),
            since=_opt_float(data.get("since")),
            check=data.get("check") is True,
        )


@dataclass(frozen=True)
class WorkerStatus:
    """A worker as the coordinator lists it (``GET /v1/workers``).

    ``state`` is one of :data:`WORKER_STATES` (or a later one); ``task`` the
    task it holds, if any; ``last_seen`` when it was last heard from (unix
    time); ``seconds_per_tile`` its mean render time over the last hour
    (``None`` without tiles then). ``raw`` is the JSON as received.
    """

    name: str
    state: str
    build: str | None = None
    host: str | None = None
    tags: tuple[str, ...] = ()
    task: WorkerTask | None = None
    last_seen: float | None = None
    tiles_done: int = 0
    failures: int = 0
    tiles_last_hour: int = 0
    seconds_per_tile: float | None = None
    drain_requested: float | None = None
    drained: float | None = None
    quarantined: float | None = None
    """When verification by re-rendering convicted it (it gets no work)."""
    quarantine: Mapping[str, Any] | None = None
    """The evidence: the tile (``job``, ``frame``, ``rect``) and its three
    ``renders``, each with its ``role``, ``worker`` and ``digest``."""
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, data: Any) -> WorkerStatus:
        """Parse a worker object; a shape the client cannot use is a DuskError."""
        if not isinstance(data, Mapping):
            raise DuskError(
                None,
                "bad_response",
                "the coordinator sent a worker that is not an object",
            )
        try:
            task = data.get("task")
            return cls(
                name=str(data["name"]),
                state=str(data["state"]),
                build=data.get("build"),
                host=data.get("host"),
                tags=tuple(str(t) for t in data.get("tags") or ()),
                task=None if task is None else WorkerTask.from_json(task),
                last_seen=_opt_float(data.get("last_seen")),
                tiles_done=int(data.get("tiles_done", 0)),
                failures=int(data.get("failures", 0)),
                tiles_last_hour=int(data.get("tiles_last_hour", 0)),
                seconds_per_tile=_opt_float(data.get("seconds_per_tile")),
                drain_requested=_opt_float(data.get("drain_requested")),
                drained=_opt_float(data.get("drained")),
                quarantined=_opt_float(data.get("quarantined")),
                quarantine=(
                    data["quarantine"]
                    if isinstance(data.get("quarantine"), Mapping)
                    else None
                ),
                raw=data,
            )
        except (KeyError, TypeError, ValueError, IndexError) as err:
            raise DuskError(
                None,
                "bad_response",
                f"the coordinator sent a worker this client cannot read: {err!r}",
            ) from err


@dataclass(frozen=True)
class Attempt:
    """One lease of a task: who rendered, when, and what became of it.

    ``outcome`` is ``running``, ``done``, ``failed``, ``released`` (the worker
    gave it back), ``lapsed`` (its lease ran out) or ``cancelled``; ``log`` is
    the worker's render log, if it sent one.
    """

    attempt: int
    worker: str
    started: float
    outcome: str
    ended: float | None = None
    seconds: float | None = None
    message: str | None = None
    log: str | None = None

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Attempt:
        return cls(
            attempt=int(data["attempt"]),
            worker=str(data["worker"]),
            started=float(data["started"]),
            outcome=str(data["outcome"]),
            ended=_opt_float(data.get("ended")),
            seconds=_opt_float(data.get("seconds")),
            message=data.get("message"),
            log=data.get("log"),
        )


@dataclass(frozen=True)
class TaskAttempts:
    """A task of a frame (``tile`` is its index, row-major from the top left,
    from 0) with every attempt at it, oldest first."""

    task: int
    tile: int
    rect: tuple[int, int, int, int]
    state: str
    failures: int
    last_error: str | None
    attempts: tuple[Attempt, ...]

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TaskAttempts:
        x, y, w, h = (int(v) for v in data["rect"])
        return cls(
            task=int(data["task"]),
            tile=int(data["tile"]),
            rect=(x, y, w, h),
            state=str(data["state"]),
            failures=int(data.get("failures", 0)),
            last_error=data.get("last_error"),
            attempts=tuple(Attempt.from_json(a) for a in data.get("attempts") or ()),
        )


@dataclass(frozen=True)
class FrameAttempts:
    """A frame's tasks and attempts (``GET .../frames/{frame}/attempts``)."""

    job: int
    frame: int
    time: float | None
    state: str
    tasks: tuple[TaskAttempts, ...]
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, data: Any) -> FrameAttempts:
        """Parse the answer; a shape the client cannot use is a DuskError."""
        try:
            return cls(
                job=int(data["job"]),
                frame=int(data["frame"]),
                time=_opt_float(data.get("time")),
                state=str(data["state"]),
                tasks=tuple(TaskAttempts.from_json(t) for t in data["tasks"]),
                raw=data,
            )
        except (KeyError, TypeError, ValueError, IndexError) as err:
            raise DuskError(
                None,
                "bad_response",
                f"the coordinator sent attempts this client cannot read: {err!r}",
            ) from err


@dataclass(frozen=True)
class JobPlan:
    """What ``dusk-render explain`` says of a job's effective scene
    (``GET /v1/jobs/{id}/plan``), with the overrides it was submitted with
    (``None`` from a coordinator that did not keep them)."""

    job: int
    plan: str
    overrides: Mapping[str, Any] | None

    @classmethod
    def from_json(cls, data: Any) -> JobPlan:
        """Parse the answer; a shape the client cannot use is a DuskError."""
        try:
            overrides = data.get("overrides")
            return cls(
                job=int(data["job"]),
                plan=str(data["plan"]),
                overrides=dict(overrides) if isinstance(overrides, Mapping) else None,
            )
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise DuskError(
                None,
                "bad_response",
                f"the coordinator sent a plan this client cannot read: {err!r}",
            ) from err


@dataclass(frozen=True)
class TimelineFrame:
    """One frame of a job's timeline (``GET /v1/jobs/{id}/timeline``):
    its place in the preview-first dispatch order (from 0), its first
    lease and finish (unix seconds, ``None`` before), cost and error."""

    frame: int
    time: float | None
    dispatch: int
    first_leased: float | None
    finished: float | None
    wall_seconds: float | None
    cpu_seconds: float | None
    rmse: float | None
    state: str

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TimelineFrame:
        return cls(
            frame=int(data["frame"]),
            time=_opt_float(data.get("time")),
            dispatch=int(data["dispatch"]),
            first_leased=_opt_float(data.get("first_leased")),
            finished=_opt_float(data.get("finished")),
            wall_seconds=_opt_float(data.get("wall_seconds")),
            cpu_seconds=_opt_float(data.get("cpu_seconds")),
            rmse=_opt_float(data.get("rmse")),
            state=str(data["state"]),
        )


def timeline_from_json(data: Any) -> list[TimelineFrame]:
    """A timeline answer's frames in frame order; a shape the client cannot
    use is a DuskError."""
    try:
        return [TimelineFrame.from_json(f) for f in data["frames"]]
    except (KeyError, TypeError, ValueError) as err:
        raise DuskError(
            None,
            "bad_response",
            f"the coordinator sent a timeline this client cannot read: {err!r}",
        ) from err
