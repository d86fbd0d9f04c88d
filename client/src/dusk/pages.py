"""Following the coordinator's list pages (coordinator/API.md, "Lists").

A list answer holds one page of items under the resource's name and
``"next"``, an opaque cursor for the page after it (``None`` on the last
page); the next page is asked for with ``?after=CURSOR``. :func:`items`
walks every page, so callers see one sequence whatever the page size, and
a coordinator that sends no ``next`` (one older than pagination) is simply
one page.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from .errors import DuskError
from .http import Transport


def items(
    http: Transport,
    path: str,
    key: str,
    *,
    limit: int | None = None,
    filters: Mapping[str, str] | None = None,
) -> Iterator[Any]:
    """Every item of the list at ``path`` (under ``key``), page by page;
    ``limit`` is the page size to ask for (the coordinator's default if
    ``None``); ``filters`` are the list's own parameters, sent with every
    page."""
    params: dict[str, str] = dict(filters or {})
    if limit is not None:
        params["limit"] = str(int(limit))
    seen: set[str] = set()
    while True:
        data = http.json("GET", path, params=params or None, retry=True)
        page = data.get(key) if isinstance(data, dict) else None
        if not isinstance(page, list):
            raise DuskError(
                None, "bad_response", f"GET {path}: the answer has no `{key}` list"
            )
        yield from page
        cursor = data.get("next")
        if cursor is None:
            return
        if not isinstance(cursor, str) or cursor in seen:
            raise DuskError(
                None,
                "bad_response",
                f"GET {path}: the answer's `next` cursor {cursor!r} does not move on",
            )
        seen.add(cursor)
        params["after"] = cursor
