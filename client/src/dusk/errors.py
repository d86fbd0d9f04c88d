"""The client's errors: one exception type, so callers catch one thing.

Every failure the client knows how to describe is a :class:`DuskError`:
an error body from the coordinator, a coordinator that cannot be reached,
a scene or asset that cannot be read, a job that ended failed. The
subclasses only let a caller tell the kinds apart when it cares to.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .models import JobStatus


class DuskError(Exception):
    """An error with a one-line message fit to show a user.

    ``status`` is the HTTP status when the coordinator answered (``None``
    for local and network failures); ``code`` is the coordinator's error
    code (``bad_scene``, ``not_found``, ...) or a client-side one
    (``unreachable``, ``missing_asset``, ...).
    """

    def __init__(self, status: int | None, code: str, message: str) -> None:
        super().__init__(status, code, message)
        self.status = status
        self.code = code
        self.message = message

    def __str__(self) -> str:
        return self.message

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(status={self.status!r}, code={self.code!r}, "
            f"message={self.message!r})"
        )


class CoordinatorUnreachable(DuskError):
    """No answer from the coordinator: refused, reset, timed out, bad DNS.

    ``url`` is the coordinator that gave no answer. Given several, ``others``
    are what the ones tried before it did, each ``(url, reason)``, and the
    message lists them all.
    """

    def __init__(
        self, url: str, detail: str, *, others: Sequence[tuple[str, str]] = ()
    ) -> None:
        if others:
            tried = "; ".join(f"{u}: {d}" for u, d in [*others, (url, detail)])
            message = f"cannot reach any coordinator: {tried}"
        else:
            message = f"cannot reach the coordinator at {url}: {detail}"
        super().__init__(None, "unreachable", message)
        self.url = url


class JobFailed(DuskError):
    """A job that was waited on ended ``failed`` or ``cancelled``.

    ``job`` is its final status, so a caller can still look at the frames
    that did finish.
    """

    def __init__(self, job: JobStatus) -> None:
        if job.state == "cancelled":
            message = f"job {job.id} was cancelled"
            code = "job_cancelled"
        else:
            message = f"job {job.id} failed: {job.error or 'no error message'}"
            code = "job_failed"
        super().__init__(None, code, message)
        self.job = job
