"""Clients that open connections and never finish a request.

A coordinator allowed 4,096 open files faces a flood of 6,000 connections,
each of which sends half a request head and then nothing, and which the
flood opens again as fast as they are closed. Throughout, `/v1/health` and
the worker routes answer within 3 s on fresh connections, and the
coordinator lives: at its connection limit it closes the longest-idle
connection to make room, and says so in its log and in `/metrics`. (The
build before this one, served by `axum::serve`, ran out of descriptors
and answered nothing until the flood went away.) A connection whose
headers never complete is closed after `--header-timeout`.
"""

from __future__ import annotations

import resource
import signal
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import requests
from farm import Coordinator
from flood import HALF_HEAD, Flood

#: The coordinator's descriptor limit, and the flood: more connections
#: than it has descriptors.
NOFILE = 4096
FLOOD = 6000


@pytest.fixture
def coordinator(tmp_path: Path) -> Iterator[Coordinator]:
    # This process holds the flood: it needs more than its default 1,024.
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, min(hard, 65536)), hard))
    c = Coordinator(tmp_path / "farm", nofile=NOFILE).start()
    yield c
    c.kill(signal.SIGTERM)
    resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))


def answers_within(seconds: float, method: str, url: str, **kwargs: object) -> int:
    """The status of one request on a fresh connection, which must come
    within `seconds`."""
    start = time.monotonic()
    r = requests.request(method, url, timeout=seconds, **kwargs)  # type: ignore[arg-type]
    took = time.monotonic() - start
    assert took < seconds, f"{method} {url} took {took:.2f} s"
    return r.status_code


def test_a_flood_of_half_open_connections_leaves_health_and_workers_served(
    coordinator: Coordinator,
) -> None:
    worker = coordinator.auth("worker")
    with Flood(coordinator.port, FLOOD) as flood:
        deadline = time.monotonic() + 30
        while flood.closed_by_server < 1000 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert (
            flood.closed_by_server >= 1000
        ), f"the flood never reached the limit: {flood.peak} open at most"
        for _ in range(5):
            assert answers_within(3, "GET", f"{coordinator.url}/v1/health") == 200
            lease = answers_within(
                3,
                "POST",
                f"{coordinator.url}/v1/lease",
                json={"worker": "w1", "build": "b"},
                headers=worker,
            )
            assert lease == 204
            beat = answers_within(
                3,
                "POST",
                f"{coordinator.url}/v1/tasks/1/heartbeat",
                json={"epoch": 1},
                headers=worker,
            )
            assert beat == 404
            time.sleep(1)
        assert coordinator.running
        metrics = coordinator.get("/metrics", role="worker").text
    evicted = next(
        float(line.split()[1])
        for line in metrics.splitlines()
        if line.startswith("dusk_connections_evicted_total ")
    )
    assert evicted >= 1000, metrics
    assert "connection limit reached" in coordinator.log.read_text()
    assert coordinator.running


def test_headers_that_never_finish_are_cut_off(tmp_path: Path) -> None:
    c = Coordinator(tmp_path / "farm", args=["--header-timeout", "1"]).start()
    try:
        with socket.create_connection(("127.0.0.1", c.port)) as s:
            s.sendall(HALF_HEAD)
            start = time.monotonic()
            s.settimeout(10)
            try:
                rest = s.recv(4096)
            except ConnectionResetError:
                rest = b""
            took = time.monotonic() - start
        assert 0.5 < took < 5, took
        # Closed, perhaps after a 408: never a request served.
        assert rest == b"" or rest.startswith(b"HTTP/1.1 408"), rest
        assert requests.get(f"{c.url}/v1/health", timeout=5).status_code == 200
    finally:
        c.kill(signal.SIGTERM)


def test_a_head_too_large_is_answered_431_as_json(coordinator: Coordinator) -> None:
    r = requests.get(
        f"{coordinator.url}/v1/health",
        headers={"X-Padding": "x" * (100 << 10)},
        timeout=10,
    )
    assert r.status_code == 431, r.text
    assert r.json()["error"]["code"] == "headers_too_large"
    assert requests.get(f"{coordinator.url}/v1/health", timeout=5).status_code == 200
