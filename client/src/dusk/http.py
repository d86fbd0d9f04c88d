"""The one layer that talks HTTP: auth, timeouts, retries, failover, error bodies.

Everything above it sees parsed JSON or a :class:`~dusk.errors.DuskError`,
never a ``requests`` exception, so the CLI can print every failure as one
line. Retries are opt-in per request, because only some requests are safe
to send twice: reads, content-addressed asset uploads, and a job submission
that carries a ``client_token`` (the coordinator answers a repeated token
with the job it already made).

A farm may run several coordinators on one database, each serving every
route, so a :class:`Transport` may be given several URLs. Each attempt of a
request asks them in turn, starting from the one that last answered (a dead
replica then costs one failed connection per outage, not one per request),
and moves on when one cannot be reached, times out or answers 5xx. A 4xx is
the farm's answer, the same from every replica, and is final. A request that
is not safe to send twice moves on only when it never reached the replica
(no connection could be made): after a read timeout, a reset or a 5xx it may
have been carried out, so it fails as it did before. When every replica
failed, the attempt failed, and the retries above apply to it.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import IO, Any

import requests
import urllib3.exceptions

from ._version import __version__
from .errors import CoordinatorUnreachable, DuskError

#: Statuses worth another try: the coordinator (or a proxy in front of it)
#: had a fault that may pass. 4xx answers are about the request and would
#: only repeat.
RETRY_STATUSES = frozenset({500, 502, 503, 504})

#: A request body, or a function that makes a fresh one for each attempt
#: (an open file is used up by the first attempt).
Body = bytes | Callable[[], bytes | IO[bytes]]

log = logging.getLogger("dusk")


class Transport:
    """A ``requests.Session`` bound to one token and one coordinator or several.

    ``url`` is the coordinator's URL, or a sequence of replicas' URLs, tried
    in order as the module says.
    """

    def __init__(
        self,
        url: str | Sequence[str],
        token: str | None,
        *,
        timeout: float = 60.0,
        retries: int = 3,
        backoff: float = 0.5,
        session: requests.Session | None = None,
    ) -> None:
        urls = (url,) if isinstance(url, str) else tuple(url)
        if not urls:
            raise DuskError(None, "bad_config", "the list of coordinators is empty")
        self.urls = tuple(u.rstrip("/") for u in urls)
        self._current = 0
        self.timeout = timeout
        self.retries = retries
        self.backoff = backoff
        self.session = session or requests.Session()
        self.session.headers["User-Agent"] = f"dusk-client/{__version__}"
        if token is not None:
            self.session.headers["Authorization"] = f"Bearer {token}"

    @property
    def url(self) -> str:
        """The coordinator requests start from: the one that last answered."""
        return self.urls[self._current]

    def fail_over(self, url: str, call: str, reason: str) -> None:
        """Start the next requests after ``url``, which failed ``call``.

        For a failure found after :meth:`request` returned (a download cut
        short); nothing changes if another request has moved on already.
        """
        if len(self.urls) > 1 and self.url == url:
            self._current = (self._current + 1) % len(self.urls)
            self._log_switch(call, url, reason, self.url)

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
        twice as long each time. The last failure is what is raised. Each
        try goes to every coordinator in turn, as the module says.
        """
        expected = frozenset(expect)
        attempts = 1 + (self.retries if retry else 0)
        call = f"{method} {path}"
        for attempt in range(attempts):
            # This try's failures, (url, reason), for the log and the message.
            failed: list[tuple[str, str]] = []
            error: DuskError | None = None
            for index in self._order():
                url = self.urls[index]
                if failed:
                    self._log_switch(call, *failed[-1], url)
                data = body() if callable(body) else body
                try:
                    response = self.session.request(
                        method,
                        url + path,
                        json=json,
                        data=data,
                        params=params,
                        headers=dict(headers) if headers else None,
                        timeout=self.timeout,
                        stream=stream,
                    )
                except (requests.ConnectionError, requests.Timeout) as err:
                    reason = describe(err, self.timeout)
                    error = CoordinatorUnreachable(url, reason, others=failed)
                    if not retry and not never_sent(err):
                        raise error from err
                    error.__cause__ = err
                    failed.append((url, reason))
                    continue
                except requests.RequestException as err:
                    raise DuskError(
                        None, "bad_request", f"{method} {url}{path}: {err}"
                    ) from err
                finally:
                    # requests leaves a file body open; this attempt is done with it.
                    if data is not None and not isinstance(data, bytes):
                        data.close()
                status = response.status_code
                if status in expected or status not in RETRY_STATUSES:
                    # An answer, if an error: the farm's, not this replica's.
                    self._current = index
                    if status in expected:
                        return response
                    raise error_from_response(response)
                error = error_from_response(response)
                if not retry:
                    raise error
                response.close()
                failed.append((url, _reason(error)))
            assert error is not None, "every coordinator failed"
            if attempt == attempts - 1:
                raise error
            self._pause(attempt)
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

    def _order(self) -> list[int]:
        """The coordinators' indices from the one that last answered, wrapping."""
        count = len(self.urls)
        return [(self._current + k) % count for k in range(count)]

    @staticmethod
    def _log_switch(call: str, failed: str, reason: str, to: str) -> None:
        log.info(
            "%s: coordinator %s failed (%s); failing over to %s",
            call,
            failed,
            reason,
            to,
        )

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


def never_sent(err: requests.RequestException) -> bool:
    """Whether the request surely never reached the coordinator: no
    connection could be made (refused, an unknown host, a connect timeout).
    """
    if isinstance(err, requests.ConnectTimeout):
        return True
    cause = err.args[0] if err.args else None
    reason = getattr(cause, "reason", None)
    return isinstance(reason, urllib3.exceptions.ConnectTimeoutError)


def _reason(error: DuskError) -> str:
    """A coordinator's error answer, short, for a list of failures."""
    if error.code.startswith("http_"):
        return error.message
    return f"{error.status} {error.code}: {error.message}"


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
