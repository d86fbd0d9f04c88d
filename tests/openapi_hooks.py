"""schemathesis hooks for tests/test_openapi.py (loaded through
SCHEMATHESIS_HOOKS).

- The right token for each operation: the worker token for those tagged
  `worker protocol` in the document, else the client token (both from the
  environment, as the test passes them).
- A lease request may ask to wait up to 60 s for work (a long poll, as
  the document says); a generated one that does would spend the run's
  budget on waiting, so the wait is capped at a tenth of a second here
  (the long poll itself is tests/test_lease_waits.py's)."""

from __future__ import annotations

import os
from typing import Any

import schemathesis

WORKER_TAG = "worker protocol"
#: The longest lease wait a generated request keeps, seconds.
WAIT = 0.1


@schemathesis.hook
def before_call(context: Any, case: Any, kwargs: dict[str, Any]) -> None:
    tags = case.operation.definition.raw.get("tags") or []
    role = "WORKER" if WORKER_TAG in tags else "CLIENT"
    token = os.environ.get(f"DUSK_OPENAPI_{role}_TOKEN")
    if token is not None:
        case.headers = {**(case.headers or {}), "Authorization": f"Bearer {token}"}
    if case.operation.path == "/v1/lease" and isinstance(case.body, dict):
        wait = case.body.get("wait_seconds")
        if (
            isinstance(wait, (int, float))
            and not isinstance(wait, bool)
            and wait > WAIT
        ):
            case.body["wait_seconds"] = WAIT
