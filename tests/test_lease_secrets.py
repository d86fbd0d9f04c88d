"""Requests under a lease must come from its holder.

Every lease carries a random `lease_secret`. A heartbeat, upload, failure
or release under a lease's epoch with another secret is refused `403
not_lease_holder`, so a worker that guesses another's epoch (a small
counter) cannot act under its lease; a failure must name the worker the
lease went to, so no one can bar a "victim" from a job with three
failures in its name. A request with no secret is a worker of the
protocol before secrets, accepted until `--require-lease-secrets`; a real
`dusk-worker` sends the secret everywhere, so a job renders under it.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import requests
from farm import (
    ROOT,
    Coordinator,
    Worker,
    dusk,
    lease_as,
    submit,
    upload_tile,
    wait_until,
)


@pytest.fixture
def coordinator(tmp_path: Path) -> Iterator[Coordinator]:
    c = Coordinator(tmp_path / "farm").start()
    yield c
    c.kill(signal.SIGTERM)


def job(c: Coordinator, frames: str = "0") -> int:
    return submit(
        c,
        str(ROOT / "scenes" / "keyframes.json"),
        "--frames",
        frames,
        "--size",
        "32x32",
        "--tile",
        "16",
    )


def post(
    c: Coordinator, lease: dict[str, Any], what: str, **body: Any
) -> requests.Response:
    return requests.post(
        f"{c.url}/v1/tasks/{lease['task']}/{what}",
        json={"epoch": lease["epoch"], **body},
        headers=c.auth("worker"),
        timeout=30,
    )


def test_another_secret_or_worker_is_refused(coordinator: Coordinator) -> None:
    job(coordinator)
    lease = lease_as(coordinator, "render-1")
    secret = lease["lease_secret"]
    assert len(secret) == 32 and int(secret, 16) >= 0
    wrong = "0" * 32 if secret != "0" * 32 else "1" * 32

    for what, extra in [
        ("heartbeat", {}),
        ("release", {}),
        ("fail", {"worker": "render-1", "message": "no"}),
    ]:
        r = post(coordinator, lease, what, lease_secret=wrong, **extra)
        assert r.status_code == 403, (what, r.text)
        assert r.json()["error"]["code"] == "not_lease_holder"
    r = requests.put(
        f"{coordinator.url}/v1/tasks/{lease['task']}/tile",
        params={
            "epoch": lease["epoch"],
            "wall_seconds": 1,
            "cpu_seconds": 1,
            "variance": 0,
            "pixels": 0,
            "passes": 1,
            "lease_secret": wrong,
        },
        data=b"not even a png",
        headers=coordinator.auth("worker"),
        timeout=30,
    )
    assert r.status_code == 403, r.text

    # A failure in another worker's name, with or without the secret.
    for extra in [{}, {"lease_secret": secret}]:
        r = post(coordinator, lease, "fail", worker="victim", message="x", **extra)
        assert r.status_code == 403, r.text
        assert '"render-1"' in r.json()["error"]["message"]

    # The holder, with its secret, and a worker of the protocol before
    # secrets, without one, both still act.
    assert post(coordinator, lease, "heartbeat", lease_secret=secret).status_code == 200
    assert post(coordinator, lease, "heartbeat").status_code == 200
    assert upload_tile(coordinator, lease, b"x").status_code == 400  # undecodable
    assert post(coordinator, lease, "release", lease_secret=secret).status_code == 200


def test_required_secrets_refuse_the_old_protocol_and_a_real_worker_renders(
    tmp_path: Path,
) -> None:
    c = Coordinator(tmp_path / "farm", args=["--require-lease-secrets"]).start()
    try:
        job(c)
        lease = lease_as(c, "old-worker")
        r = post(c, lease, "heartbeat")
        assert r.status_code == 403 and "--require-lease-secrets" in r.text
        assert post(c, lease, "release", lease_secret=lease["lease_secret"]).ok
        # The first job is pinned to the hand-made lease's build: a second
        # one for the real worker.
        second = job(c)
        worker = Worker(c, "render-1").start()
        try:
            wait_until(
                "the job done", lambda: c.job(second)["state"] == "done", timeout=120
            )
        finally:
            worker.kill(signal.SIGTERM)
        assert "not_lease_holder" not in worker.log.read_text()
        assert "done" in dusk(c, "status", str(second)).stdout
    finally:
        c.kill(signal.SIGTERM)
