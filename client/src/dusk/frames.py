"""Frame lists in the renderer's grammar (``0-509``, ``0-509x10``, ``3,5-10``),
parsed on the client's side for ``fetch --frames``.

The coordinator parses a submission's list itself (against the scene's
frame count); a fetch only selects among a job's frames, so the same
grammar is read here, without a count, and a frame the job lacks is the
caller's to refuse.
"""

from __future__ import annotations

from .errors import DuskError


def parse_frames(text: str) -> list[int]:
    """The frames a list names, sorted, without repeats.

    >>> parse_frames("0-6x3,10")
    [0, 3, 6, 10]
    """

    def bad(why: str) -> DuskError:
        return DuskError(None, "bad_frames", f"frames {text!r}: {why}")

    def number(part: str) -> int:
        part = part.strip()
        if not part.isdigit():
            raise bad(f"{part!r} is not a frame number")
        return int(part)

    if not text.strip():
        raise bad("is empty")
    frames: set[int] = set()
    for part in text.split(","):
        span, _, step_text = part.partition("x")
        step = number(step_text) if step_text or "x" in part else 1
        if step == 0:
            raise bad("a step of 0")
        first, dash, last_text = span.partition("-")
        start = number(first)
        last = number(last_text) if dash else start
        if last < start:
            raise bad(f"range {start}-{last} runs backwards")
        frames.update(range(start, last + 1, step))
    return sorted(frames)
