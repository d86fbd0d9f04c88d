"""Checking a job-end notification's signature (coordinator/API.md,
"Notifications").

The coordinator signs each event with the farm's secret
(``dusk-coordinator webhook-secret`` prints it): the ``X-Dusk-Signature``
header is ``sha256=`` and the hex HMAC-SHA256 of ``"{timestamp}.{body}"``,
where the timestamp is the ``X-Dusk-Timestamp`` header (Unix seconds) and
the body the raw bytes received. Signing the time too lets a receiver
refuse an old event replayed.
"""

from __future__ import annotations

import hashlib
import hmac
import time

#: How far a timestamp may be from the receiver's clock, seconds, by default.
TOLERANCE = 300.0


def signature(secret: str | bytes, timestamp: str | int, body: bytes) -> str:
    """The ``X-Dusk-Signature`` value of ``body`` sent at ``timestamp``."""
    key = secret.encode() if isinstance(secret, str) else secret
    signed = str(timestamp).encode() + b"." + body
    return "sha256=" + hmac.new(key, signed, hashlib.sha256).hexdigest()


def verify_signature(
    secret: str | bytes,
    timestamp: str | int,
    body: bytes,
    signature_header: str,
    *,
    tolerance: float | None = TOLERANCE,
    now: float | None = None,
) -> bool:
    """Whether an event is the farm's: ``signature_header`` (the
    ``X-Dusk-Signature`` header) matches ``body`` (the raw request bytes)
    at ``timestamp`` (the ``X-Dusk-Timestamp`` header), compared in
    constant time, and the timestamp is within ``tolerance`` seconds of
    ``now`` (the clock, by default; ``tolerance=None`` skips the check).
    """
    try:
        sent = int(str(timestamp).strip())
    except ValueError:
        return False
    if tolerance is not None:
        clock = time.time() if now is None else now
        if abs(clock - sent) > tolerance:
            return False
    expected = signature(secret, sent, body)
    return hmac.compare_digest(expected, signature_header.strip())
