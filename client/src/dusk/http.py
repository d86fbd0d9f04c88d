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

A coordinator serving HTTPS with a certificate from the farm's own CA is
trusted when that CA is given (``ca_file``): :func:`ca_bundle` adds it to
certifi's roots, which ``requests`` would otherwise use alone. A certificate
that cannot be verified is reported as such; the request was never sent, so
the next replica is asked, but it is not retried: time does not fix it.
"""

from __future__ import annotations

import logging
import os
import re
import ssl
import tempfile
import time
import weakref
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import certifi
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
    in order as the module says. ``ca_file`` names PEM CA certificates to
    trust besides certifi's roots (see :func:`ca_bundle`).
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
        ca_file: str | os.PathLike[str] | None = None,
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
        #: The CA bundle requests verify against, given per request (a
        #: session's ``verify`` loses to $REQUESTS_CA_BUNDLE); ``None`` for
        #: requests' own.
        self.verify: str | None = None
        self._remove_bundle: weakref.finalize[[str], None] | None = None
        if ca_file is not None:
            self.verify = ca_bundle(ca_file)
            self._remove_bundle = weakref.finalize(self, _remove, self.verify)

    def close(self) -> None:
        """Close the pooled connections and remove the CA bundle, if any."""
        self.session.close()
        if self._remove_bundle is not None:
            self._remove_bundle()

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
            untrusted = 0  # of them, certificates refused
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
                        verify=self.verify,
                    )
                except (requests.ConnectionError, requests.Timeout) as err:
                    refused = certificate_refused(err)
                    reason = describe(err, self.timeout) if refused is None else refused
                    error = CoordinatorUnreachable(url, reason, others=failed)
                    untrusted += refused is not None
                    # A refused certificate: the request was never sent.
                    if not retry and not never_sent(err) and refused is None:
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
            if attempt == attempts - 1 or untrusted == len(failed):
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


def ca_bundle(ca_file: str | os.PathLike[str]) -> str:
    """A private file with certifi's roots and then ``ca_file``'s certificates.

    ``requests`` takes one CA bundle (``verify=PATH``) *in place of* its own,
    not in addition to it, so trusting a farm's own CA while keeping the
    web's roots (for a coordinator behind a proxy with a public certificate)
    takes a file with both. ``ca_file`` must hold at least one PEM
    certificate; any that does not parse is an error naming the file. The
    file is made in the temporary folder, readable and writable by this user
    only; the caller removes it.
    """
    path = Path(ca_file)
    try:
        pem = path.read_bytes()
    except FileNotFoundError:
        raise DuskError(None, "bad_config", f"CA file {path} does not exist") from None
    except OSError as err:
        raise DuskError(
            None, "bad_config", f"cannot read CA file {path}: {err.strerror or err}"
        ) from err
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    try:
        context.load_verify_locations(cadata=pem.decode("ascii"))
        found = context.cert_store_stats()["x509"]
    except (ssl.SSLError, ValueError) as err:
        detail = getattr(err, "reason", None) or str(err)
        raise DuskError(
            None, "bad_config", f"CA file {path} is not usable: {detail}"
        ) from err
    if not found:
        raise DuskError(
            None,
            "bad_config",
            f"CA file {path} is not usable: no PEM certificate in it",
        )
    roots = Path(certifi.where()).read_bytes()
    fd, bundle = tempfile.mkstemp(prefix="dusk-ca-", suffix=".pem")
    with os.fdopen(fd, "wb") as out:
        out.write(roots.rstrip(b"\n") + b"\n\n# dusk --ca-file " + bytes(path) + b"\n")
        out.write(pem)
    return bundle


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


#: OpenSSL's verify codes that mean the certificate's CA is not trusted:
#: unable to get the issuer (2, 20), self-signed (18, 19), cannot verify
#: the leaf's signature (21).
_UNKNOWN_CA = frozenset({2, 18, 19, 20, 21})


def certificate_refused(err: BaseException) -> str | None:
    """Why the coordinator's TLS certificate was refused, or ``None`` when
    ``err`` is not that (a connection refused, a timeout, a reset).
    """
    if not isinstance(err, requests.exceptions.SSLError):
        return None
    found = _verification_error(err)
    if found is None:
        if "CERTIFICATE_VERIFY_FAILED" not in str(err):
            return None
        detail, code = "certificate verify failed", None
    else:
        detail = (found.verify_message or "certificate verify failed").rstrip(".")
        code = found.verify_code
    reason = f"its TLS certificate cannot be verified ({detail})"
    if code is None or code in _UNKNOWN_CA:
        reason += (
            "; give the CA that signed it with --ca-file, DUSK_CA_FILE "
            "or Client(ca_file=...)"
        )
    return reason


def _verification_error(err: BaseException) -> ssl.SSLCertVerificationError | None:
    """The ssl module's error under requests' and urllib3's wrappers."""
    seen: set[int] = set()
    pending: list[object] = [err]
    while pending:
        item = pending.pop()
        if not isinstance(item, BaseException) or id(item) in seen:
            continue
        seen.add(id(item))
        if isinstance(item, ssl.SSLCertVerificationError):
            return item
        pending.extend(item.args)
        pending.extend(
            [getattr(item, "reason", None), item.__cause__, item.__context__]
        )
    return None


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
