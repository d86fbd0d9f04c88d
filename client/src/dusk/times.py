"""Times of day for a job: a range of frames (``17:00-17:30``) or one still.

A :class:`TimeRange` becomes the scene's ``animation`` block through the
job's overrides (coordinator/API.md), so frame ``i`` of the job is at
``start + i * step`` hours, the renderer's own ``frame_time`` formula, and
is byte-identical to the same frame of ``dusk-render animate`` with those
animation values::

    startTimeOfDay = start
    timeIncrement  = step
    numFrames      = round((end - start) / step) + 1     (halves round up)

When ``end - start`` is not a whole number of steps the last frame,
``start + (numFrames - 1) * step``, is the step nearest to ``end``: up to
half a step before or after it (``12:00-12:08`` every 0.05 h is 4 frames,
12:00 to 12:09). A still is one frame: ``numFrames = 1`` at
``startTimeOfDay = T`` (``timeIncrement`` does not move frame 0; the
scene's is kept, else 1).

Times are hours of the day, as decimals (``17.5``) or ``H:MM`` /
``H:MM:SS`` (``17:30``, ``17:30:15``); hours past 24 are the next day, as
in the renderer. Bad ranges are refused here, before anything is uploaded
or submitted, with a one-line :class:`DuskError` (code ``bad_times``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .errors import DuskError

#: The longest range a job may cover, in hours.
MAX_RANGE_HOURS = 48.0
#: The coordinator's limit of frames a job (its default ``--max-frames``,
#: ``JobLimits::max_frames`` in coordinator/src/submit.rs). A farm started
#: with a lower limit refuses on its own, with ``413 too_large``.
MAX_FRAMES = 100_000

Hours = float | int | str

_CLOCK = re.compile(r"(\d+):([0-5]\d)(?::([0-5]\d))?")


def parse_time(value: Hours, what: str = "time") -> float:
    """Hours from ``17.5``, ``"17.5"``, ``"17:30"`` or ``"17:30:15"``.

    A string is a decimal number of hours or ``H:MM[:SS]`` (minutes and
    seconds below 60). The result must be finite; a DuskError
    (``bad_times``) names ``what`` otherwise.
    """
    if isinstance(value, bool):
        raise _bad(f"{what} {value!r}: expected hours, e.g. 17.5 or 17:30")
    if isinstance(value, (int, float)):
        hours = float(value)
    elif isinstance(value, str):
        text = value.strip()
        clock = _CLOCK.fullmatch(text)
        if clock:
            h, m, s = clock.groups()
            hours = int(h) + int(m) / 60 + int(s or 0) / 3600
        else:
            try:
                hours = float(text)
            except ValueError:
                raise _bad(
                    f"{what} {value!r}: expected hours, e.g. 17.5 or 17:30"
                ) from None
    else:
        raise _bad(f"{what}: expected hours, got {type(value).__name__}")
    if not math.isfinite(hours):
        raise _bad(f"{what} {value!r}: not a finite number of hours")
    return hours


def format_time_of_day(hours: float, *, seconds: bool = False) -> str:
    """``17.5`` as ``17:30``; with ``seconds`` (or when not a whole minute)
    ``17:30:00``; a tenth of a second shows when there is one
    (``16:30:03.6``). Hours past 24 stay as they are (``25:00``)."""
    sign = "-" if hours < 0 else ""
    tenths = round(abs(hours) * 36000)
    h, rest = divmod(tenths, 36000)
    m, rest = divmod(rest, 600)
    s, tenth = divmod(rest, 10)
    text = f"{sign}{h}:{m:02d}"
    if seconds or s or tenth:
        text += f":{s:02d}"
    if tenth:
        text += f".{tenth}"
    return text


def format_hours(hours: float) -> str:
    """A step in hours, for messages: ``0.05 h``."""
    return f"{hours:g} h"


@dataclass(frozen=True)
class TimeRange:
    """Frames from ``start`` to ``end`` hours of the day, ``step`` hours apart.

    Checked when made: ``end`` not before ``start``, ``step`` above 0, at
    most :data:`MAX_RANGE_HOURS` between them, at most :data:`MAX_FRAMES`
    frames. :meth:`parse` and :meth:`of` take times as text (``17:30``)
    and the step as ``fps`` and ``speed`` (hours of the day a second of
    video) instead.
    """

    start: float
    end: float
    step: float

    def __post_init__(self) -> None:
        for name in ("start", "end", "step"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise _bad(f"times: {name} must be hours as a number, got {value!r}")
            if not math.isfinite(value):
                raise _bad(f"times: {name} {value!r} is not a finite number of hours")
        span = f"times {self.span}"
        if self.end < self.start:
            raise _bad(
                f"{span}: the end ({format_time_of_day(self.end)}) is before "
                f"the start ({format_time_of_day(self.start)})"
            )
        if self.step <= 0:
            raise _bad(f"{span}: the step must be more than 0 hours, got {self.step:g}")
        if self.end - self.start > MAX_RANGE_HOURS:
            raise _bad(
                f"{span}: {self.end - self.start:g} hours; a range may span at "
                f"most {MAX_RANGE_HOURS:g} hours"
            )
        if self.num_frames > MAX_FRAMES:
            raise _bad(
                f"{self.describe()}: {self.num_frames} frames; the farm takes at "
                f"most {MAX_FRAMES} frames a job (use a longer step)"
            )

    @classmethod
    def of(
        cls,
        start: Hours,
        end: Hours,
        *,
        step: Hours | None = None,
        fps: float | None = None,
        speed: Hours | None = None,
    ) -> TimeRange:
        """A range from times as numbers or text; the step given as ``step``
        hours, or as ``speed / fps`` (``speed`` hours of the day each second
        of a video at ``fps`` frames a second)."""
        first = parse_time(start, "times: start")
        last = parse_time(end, "times: end")
        return cls(first, last, step_hours(step=step, fps=fps, speed=speed))

    @classmethod
    def parse(
        cls,
        text: str,
        *,
        step: Hours | None = None,
        fps: float | None = None,
        speed: Hours | None = None,
    ) -> TimeRange:
        """``"17:00-17:30"`` (or ``"17-17.5"``) with its step, as :meth:`of`."""
        start, sep, end = text.partition("-")
        if not sep or not start.strip() or not end.strip():
            raise _bad(f"times {text!r}: expected START-END, e.g. 17:00-17:30")
        return cls.of(start, end, step=step, fps=fps, speed=speed)

    @property
    def span(self) -> str:
        """``17:00-17:30``."""
        return f"{format_time_of_day(self.start)}-{format_time_of_day(self.end)}"

    @property
    def num_frames(self) -> int:
        """``round((end - start) / step) + 1``, halves rounded up."""
        return math.floor((self.end - self.start) / self.step + 0.5) + 1

    @property
    def last(self) -> float:
        """The last frame's time: ``start + (num_frames - 1) * step``."""
        return self.frame_time(self.num_frames - 1)

    def frame_time(self, frame: int) -> float:
        """Frame ``frame``'s time of day, as the renderer computes it."""
        return self.start + float(frame) * self.step

    def describe(self) -> str:
        """``times 17:00-17:30 every 0.05 h``, for messages."""
        return f"times {self.span} every {format_hours(self.step)}"

    def overrides(self) -> dict[str, Any]:
        """The job's ``animation`` overrides for this range."""
        return {
            "startTimeOfDay": self.start,
            "timeIncrement": self.step,
            "numFrames": self.num_frames,
        }


def step_hours(
    *,
    step: Hours | None = None,
    fps: float | None = None,
    speed: Hours | None = None,
) -> float:
    """The step in hours: ``step``, or ``speed / fps``; exactly one way."""
    if step is not None:
        if fps is not None or speed is not None:
            raise _bad("times: give the step, or fps and speed, not both")
        return parse_time(step, "times: step")
    if fps is None or speed is None:
        raise _bad(
            "times: a range needs a step (hours between frames), or fps and "
            "speed (hours of the day a second of video)"
        )
    if isinstance(fps, bool) or not isinstance(fps, (int, float)):
        raise _bad(f"times: fps must be a number, got {fps!r}")
    if not 0 < fps < math.inf:
        raise _bad(f"times: fps must be more than 0, got {fps:g}")
    return parse_time(speed, "times: speed") / float(fps)


def still_overrides(time: Hours, scene: Mapping[str, Any]) -> dict[str, Any]:
    """The job's ``animation`` overrides for one frame at ``time``.

    ``timeIncrement`` does not move frame 0; the scene's is kept (so the
    block stays valid as written), else 1 hour.
    """
    hours = parse_time(time, "time")
    animation = scene.get("animation")
    increment: Any = 1.0
    if isinstance(animation, Mapping):
        given = animation.get("timeIncrement")
        if isinstance(given, (int, float)) and not isinstance(given, bool):
            increment = given
    return {"startTimeOfDay": hours, "timeIncrement": increment, "numFrames": 1}


def _bad(message: str) -> DuskError:
    return DuskError(None, "bad_times", message)
