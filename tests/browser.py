"""Real headless Chromium for the dashboard's tests and screenshots:
Debian's `chromium` package (`make chromium` installs it where missing),
driven by Playwright through `executable_path`, so no browser is ever
downloaded (`playwright install` is never run).

`PageLog` collects what a page must never do: console errors, uncaught
exceptions (pageerror), failed requests and HTTP error answers. A test
allows the few it causes on purpose (`allow`), e.g. the 401 of a wrong
token. A request the page cancels itself (net::ERR_ABORTED: a reload ends
the event stream, a replaced image stops loading) is not a failure.
"""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from playwright.sync_api import (
    APIRequestContext,
    Browser,
    ConsoleMessage,
    Page,
    Playwright,
    Request,
    Response,
)


def chromium_path() -> Path | None:
    """Debian's Chromium (DUSK_CHROMIUM overrides), or None."""
    explicit = os.environ.get("DUSK_CHROMIUM")
    if explicit:
        return Path(explicit)
    found = shutil.which("chromium")
    return Path(found) if found else None


def launch(playwright: Playwright) -> Browser:
    path = chromium_path()
    if path is None or not path.exists():
        raise FileNotFoundError(
            "no Chromium: `make chromium` installs Debian's chromium package "
            "(or set DUSK_CHROMIUM to a Chromium binary)"
        )
    return playwright.chromium.launch(executable_path=str(path), headless=True)


def sign_in(request: APIRequestContext, url: str, token: str) -> dict[str, object]:
    """Signs a browser context in as the page does (POST /v1/session), so its
    cookie jar holds the session; returns the session (role, csrf, expires)."""
    r = request.post(f"{url}/v1/session", data={"token": token})
    assert r.status == 200, f"sign-in answered {r.status}: {r.text()}"
    return r.json()


@dataclass
class PageLog:
    """Everything that went wrong on a page, as readable lines."""

    page: Page
    problems: list[str] = field(default_factory=list)
    allowed: list[tuple[str, re.Pattern[str]]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.page.on("console", self._console)
        self.page.on("pageerror", lambda e: self._add("pageerror", f"{e}"))
        self.page.on("requestfailed", self._failed)
        self.page.on("response", self._response)

    def allow(self, kind: str, pattern: str) -> None:
        """Allows problems of `kind` (console, pageerror, requestfailed,
        response) whose line matches the regular expression `pattern`."""
        self.allowed.append((kind, re.compile(pattern)))

    def _add(self, kind: str, line: str) -> None:
        if any(k == kind and p.search(line) for k, p in self.allowed):
            return
        self.problems.append(f"{kind}: {line}")

    def _console(self, message: ConsoleMessage) -> None:
        if message.type == "error":
            where = message.location.get("url", "") if message.location else ""
            self._add("console", f"{message.text} ({where})")

    def _failed(self, request: Request) -> None:
        failure = request.failure or ""
        if "ERR_ABORTED" in failure:
            return
        self._add("requestfailed", f"{request.method} {request.url}: {failure}")

    def _response(self, response: Response) -> None:
        if response.status >= 400:
            request = response.request
            self._add(
                "response", f"{request.method} {response.url} -> {response.status}"
            )
