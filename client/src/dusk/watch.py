"""Noticing, while waiting on a job, that no worker is connected, so that
``dusk wait`` says so instead of showing 0.0 tiles/s in silence.

A worker is connected when ``GET /v1/workers`` shows it in any state but
``offline``. The notice is given once when the farm has no connected
worker, and again only after one connected in between.
"""

from __future__ import annotations

from collections.abc import Callable

NO_WORKER = "no worker is connected; the job waits for one (start dusk-worker)"
WORKER_BACK = "a worker is connected again"


class WorkerWatch:
    """Turns repeated looks at the workers into notices of changes.

    ``connected`` answers whether any worker is connected now, or
    ``None`` when it cannot tell (an older coordinator, a blip): that
    changes nothing.
    """

    def __init__(self, connected: Callable[[], bool | None]) -> None:
        self._connected = connected
        self._warned = False

    def look(self) -> str | None:
        """A notice if the situation changed since the last look."""
        now = self._connected()
        if now is None:
            return None
        if not now and not self._warned:
            self._warned = True
            return NO_WORKER
        if now and self._warned:
            self._warned = False
            return WORKER_BACK
        return None
