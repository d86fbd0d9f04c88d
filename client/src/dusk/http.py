"""The one layer that talks HTTP: auth, timeouts, retries, error bodies.

Everything above it sees parsed JSON or a :class:`~dusk.errors.DuskError`,
never a ``requests`` exception, so the CLI can print every failure as one
line. Retries are opt-in per request, because only some requests are safe
to send twice: reads, content-addressed asset uploads, and a job submission
that carries a ``client_token`` (the coordinator answers a repeated token
with the job it already made).
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Iterable, Mapping
from typing import IO, Any

import requests

from ._version import __version__
from .errors import CoordinatorUnreachable, DuskError

#: Statuses worth another try: the coordinator (or a proxy in front of it)
#: had a fault that may pass. 4xx answers are about the request and would
#: only repeat.
RETRY_STATUSES = frozenset({500, 502, 503, 504})

#: A request body, or a function that makes a fresh one for each attempt
#: (an open file is used up by the first attempt).
Body = bytes | Callable[[], bytes | IO[bytes]]


class Transport:
    """A ``requests.Session`` bound to one coordinator and one token."""

    def __init__(
        self,
        url: str,
        token: str | None,
        *,
        timeout: float = 60.0,
        retries: int = 3,
        backoff: float = 0.5,
        session: requests.Session | None = None,
    ) -> None:
        self.url = url.rstrip("/")
        self.timeout = timeout
        self.retries = retries
        self.backoff = backoff
        self.session = session or requests.Session()
        self.session.headers["User-Agent"] = f"dusk-client/{__version__}"
        if token is not None:
            self.session.headers["Authorization"] = f"Bearer {token}"

    def request(
        self,
        method: str,
        path: str,
        *,
        json: Any = None,
        body: Body | None = None,
        params: Mapping[str, str] | None = None,
        headers: Mapping[str, str] | None = None,
        expect: Iterable[int] = (200,),
        retry: bool = False,
        stream: bool = False,
    ) -> requests.Response:
        """Send one request; return the response if its status is expected.

        With ``retry``, a connection failure or a 5xx answer is tried again
        up to ``retries`` more times, waiting ``backoff`` seconds and then
        twice as long each time. The last failure is what is raised.
        """
        expected = frozenset(expect)
        attempts = 1 + (self.retries if retry else 0)
        for attempt in range(attempts):
            last = attempt == attempts - 1
            data = body() if callable(body) else body
            try:
                response = self.session.request(
                    method,
                    self.url + path,
                    json=json,
                    data=data,
                    params=params,
                    headers=dict(headers) if headers else None,
                    timeout=self.timeout,
                    stream=stream,
                )
            except (requests.ConnectionError, requests.Timeout) as err:
                if last:
                    raise CoordinatorUnreachable(
                        self.url, describe(err, self.timeout)
                    ) from err
                self._pause(attempt)
                continue
            except requests.RequestException as err:
                raise DuskError(
                    None, "bad_request", f"{method} {self.url}{path}: {err}"
                ) from err
            finally:
                # requests leaves a file body open; this attempt is done with it.
                if data is not None and not isinstance(data, bytes):
                    data.close()
            if response.status_code in expected:
                return response
            if response.status_code in RETRY_STATUSES and not last:
                response.close()
                self._pause(attempt)
                continue
            raise error_from_response(response)
        raise AssertionError("unreachable: the loop returns or raises")

    def json(self, method: str, path: str, **kwargs: Any) -> Any:
        """:meth:`request`, then the body parsed as JSON."""
        response = self.request(method, path, **kwargs)
        try:
            return response.json()
        except ValueError as err:
            raise DuskError(
                response.status_code,
                "bad_response",
                f"{method} {path}: the coordinator's answer is not JSON",
            ) from err

    def _pause(self, attempt: int) -> None:
        if self.backoff > 0:
            time.sleep(self.backoff * 2**attempt)


def error_from_response(response: requests.Response) -> DuskError:
    """The coordinator's ``{"error": {"code", "message"}}`` as a DuskError.

    An answer without that body (a proxy's HTML page, a crash) still
    becomes a DuskError, named by its status and the request.
    """
    status = response.status_code
    try:
        err = response.json()["error"]
        return DuskError(status, str(err["code"]), str(err["message"]))
    except (ValueError, KeyError, TypeError):
        pass
    request = response.request
    where = f"{request.method} {request.url}" if request is not None else response.url
    reason = f" {response.reason}" if response.reason else ""
    return DuskError(status, f"http_{status}", f"HTTP {status}{reason} from {where}")


_ERRNO = re.compile(r"\[Errno -?\d+\] ([^'\")\]]+)")


def describe(err: Exception, timeout: float) -> str:
    """A short reason for a transport failure, without urllib3's noise."""
    if isinstance(err, requests.ConnectTimeout):
        return "the connection timed out"
    if isinstance(err, requests.Timeout):
        return f"no answer within {timeout:g} s"
    text = str(err)
    found = _ERRNO.search(text)
    if found:
        return found.group(1).strip().rstrip(".")
    if "RemoteDisconnected" in text or "Connection aborted" in text:
        return "the connection closed without an answer"
    return text or type(err).__name__
