"""Lease requests that wait for work (long polls), capped and let go.

With `--max-lease-waits 3`, three waiting lease requests are held (as
`/metrics` counts them) and a fourth that would wait is answered at once
`503 busy` with `Retry-After`, while one that does not ask to wait still
gets its `204`. A waiting request whose client hangs up gives its place
back at once, not at the end of its wait.
"""

from __future__ import annotations

import json
import signal
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import requests
from farm import Coordinator, wait_until


@pytest.fixture
def coordinator(tmp_path: Path) -> Iterator[Coordinator]:
    c = Coordinator(tmp_path / "farm", args=["--max-lease-waits", "3"]).start()
    yield c
    c.kill(signal.SIGTERM)


def waiting_lease(c: Coordinator, worker: str, seconds: float) -> socket.socket:
    """A lease request that waits up to `seconds`, sent on a raw socket
    whose answer is never read."""
    body = json.dumps({"worker": worker, "build": "b", "wait_seconds": seconds})
    head = (
        "POST /v1/lease HTTP/1.1\r\nHost: dusk\r\n"
        f"Authorization: Bearer {c.token('worker')}\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
    )
    s = socket.create_connection(("127.0.0.1", c.port))
    s.sendall((head + body).encode())
    return s


def waits(c: Coordinator) -> int:
    for line in c.get("/metrics", role="worker").text.splitlines():
        if line.startswith("dusk_lease_waits "):
            return int(line.split()[1])
    raise AssertionError("no dusk_lease_waits in /metrics")


def lease(c: Coordinator, wait: float) -> requests.Response:
    return requests.post(
        f"{c.url}/v1/lease",
        json={"worker": "late", "build": "b", "wait_seconds": wait},
        headers=c.auth("worker"),
        timeout=30,
    )


def test_waits_past_the_cap_are_answered_busy_at_once(coordinator: Coordinator) -> None:
    held = [waiting_lease(coordinator, f"w{i}", 30) for i in range(3)]
    try:
        wait_until("three waits", lambda: waits(coordinator) == 3, timeout=10)
        start = time.monotonic()
        r = lease(coordinator, 30)
        assert time.monotonic() - start < 2
        assert r.status_code == 503, r.text
        assert r.json()["error"]["code"] == "busy"
        assert "--max-lease-waits" in r.json()["error"]["message"]
        assert r.headers["Retry-After"] == "5"
        assert lease(coordinator, 0).status_code == 204
    finally:
        for s in held:
            s.close()
    wait_until("the waits let go", lambda: waits(coordinator) == 0, timeout=5)
    assert "lease requests waiting at the cap" in coordinator.log.read_text()


def test_a_wait_whose_client_hangs_up_ends_at_once(coordinator: Coordinator) -> None:
    s = waiting_lease(coordinator, "gone", 60)
    wait_until("the wait", lambda: waits(coordinator) == 1, timeout=10)
    s.close()
    start = time.monotonic()
    wait_until("the wait ended", lambda: waits(coordinator) == 0, timeout=5)
    assert time.monotonic() - start < 3
