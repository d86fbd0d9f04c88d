"""Named credentials: a person's own client token, and a worker's own.

Beside the farm's two shared tokens, `dusk-coordinator token add NAME`
issues a client token for one person: their submissions name them
(`submitted_by`), and `token revoke NAME` shuts out that person alone. A
worker started with `--credential-file` registers with the shared worker
token, keeps the credential it is given (mode 0600) and acts with it: its
leases are its own, no other credential may act under them, and revoking
it shuts out that worker alone, for good under its name. Revocations
reach a running coordinator within its cache's few seconds.
"""

from __future__ import annotations

import signal
import stat
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import requests
from farm import BIN, ROOT, Coordinator, Worker, dusk, submit, wait_until


@pytest.fixture
def coordinator(tmp_path: Path) -> Iterator[Coordinator]:
    c = Coordinator(tmp_path / "farm").start()
    yield c
    c.kill(signal.SIGTERM)


def token_command(c: Coordinator, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(BIN / "dusk-coordinator"), "token", *args, "--data", str(c.data)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def job(c: Coordinator, *token: str) -> int:
    scene = str(ROOT / "scenes" / "keyframes.json")
    args = ["--frames", "0", "--size", "32x32", "--tile", "16"]
    return int(dusk(c, *token, "submit", scene, *args).stdout.strip().splitlines()[-1])


def call(
    c: Coordinator, method: str, path: str, token: str, **body: Any
) -> requests.Response:
    return requests.request(
        method,
        f"{c.url}{path}",
        json=body or None,
        headers={"Authorization": f"Bearer {token}"},
        timeout=30,
    )


def refused_within(c: Coordinator, token: str, path: str = "/v1/jobs") -> None:
    """The token is refused 401 within the coordinators' cache period."""
    wait_until(
        "the revoked token refused",
        lambda: call(c, "GET", path, token).status_code == 401,
        timeout=15,
        poll=0.5,
    )


def test_a_persons_own_token_names_their_jobs_and_is_revoked_alone(
    coordinator: Coordinator, tmp_path: Path
) -> None:
    issued = token_command(coordinator, "add", "ann")
    assert issued.returncode == 0, issued.stderr
    ann = issued.stdout.strip()
    assert len(ann) == 64
    again = token_command(coordinator, "add", "ann")
    assert again.returncode != 0 and "live token already" in again.stderr
    file = tmp_path / "ann.token"
    file.write_text(ann + "\n")

    mine = job(coordinator, "--token-file", str(file))
    assert coordinator.job(mine)["submitted_by"].startswith("ann")
    shared = job(coordinator)
    assert not (coordinator.job(shared)["submitted_by"] or "").startswith("ann")
    listing = token_command(coordinator, "list").stdout
    assert "client" in listing and "ann" in listing and "live" in listing

    assert token_command(coordinator, "revoke", "ann").returncode == 0
    refused_within(coordinator, ann)
    assert "revoked" in token_command(coordinator, "list").stdout
    # Everyone else is undisturbed.
    assert coordinator.get("/v1/jobs").status_code == 200


def test_a_dashboard_session_made_with_a_persons_token_is_theirs_until_revoked(
    coordinator: Coordinator,
) -> None:
    issued = token_command(coordinator, "add", "bea")
    assert issued.returncode == 0, issued.stderr
    bea = issued.stdout.strip()
    browser = requests.Session()
    r = browser.post(f"{coordinator.url}/v1/session", json={"token": bea}, timeout=30)
    assert r.status_code == 200, r.text
    browser.headers["X-Dusk-CSRF"] = r.json()["csrf"]
    # A job submitted through the dashboard's session is hers.
    scene = (ROOT / "scenes" / "minimal.json").read_text()
    r = browser.post(
        f"{coordinator.url}/v1/jobs",
        data=f'{{"scene": {scene}, "name": "from the page"}}',
        headers={"Content-Type": "application/json"},
        timeout=30,
    )
    assert r.status_code == 201, r.text
    assert coordinator.job(r.json()["id"])["submitted_by"] == "bea"

    # Revoking her token ends the session, on every route.
    assert token_command(coordinator, "revoke", "bea").returncode == 0
    wait_until(
        "the session of the revoked token refused",
        lambda: browser.get(f"{coordinator.url}/v1/jobs", timeout=30).status_code
        == 401,
        timeout=15,
        poll=0.5,
    )
    assert browser.get(f"{coordinator.url}/v1/session", timeout=30).status_code == 401
    # The shared token's sessions are undisturbed.
    other = requests.Session()
    token = coordinator.token("client")
    r = other.post(f"{coordinator.url}/v1/session", json={"token": token}, timeout=30)
    assert r.status_code == 200
    assert other.get(f"{coordinator.url}/v1/jobs", timeout=30).status_code == 200


def test_a_workers_own_credential_holds_its_leases_and_is_revoked_alone(
    coordinator: Coordinator,
) -> None:
    shared = coordinator.token("worker")
    creds = {}
    for name in ("w2", "w3"):
        r = call(coordinator, "POST", "/v1/workers/register", shared, worker=name)
        assert r.status_code == 201, r.text
        creds[name] = r.json()["credential"]
    again = call(coordinator, "POST", "/v1/workers/register", shared, worker="w2")
    assert again.status_code == 409, again.text
    # A credential registers nothing; a client token is no worker's.
    r = call(coordinator, "POST", "/v1/workers/register", creds["w3"], worker="w9")
    assert r.status_code == 403

    job(coordinator)
    asked = {"worker": "w3", "build": "b"}
    r = call(coordinator, "POST", "/v1/lease", creds["w2"], **asked)
    assert r.status_code == 403 and r.json()["error"]["code"] == "wrong_worker"
    r = call(coordinator, "POST", "/v1/lease", creds["w2"], worker="w2", build="b")
    assert r.status_code == 200, r.text
    lease = r.json()
    beat = {"epoch": lease["epoch"], "lease_secret": lease["lease_secret"]}
    path = f"/v1/tasks/{lease['task']}/heartbeat"
    # Even with the lease's secret, another worker's credential cannot act.
    r = call(coordinator, "POST", path, creds["w3"], **beat)
    assert r.status_code == 403 and r.json()["error"]["code"] == "not_lease_holder"
    assert call(coordinator, "POST", path, creds["w2"], **beat).status_code == 200

    assert "revoked" in dusk(coordinator, "revoke-worker", "w2").stdout
    refused_within(coordinator, creds["w2"], path="/v1/jobs/1/scene")
    r = call(coordinator, "POST", "/v1/workers/register", shared, worker="w2")
    assert r.status_code == 403 and r.json()["error"]["code"] == "revoked"
    # w3 is undisturbed.
    r = call(coordinator, "POST", "/v1/lease", creds["w3"], worker="w3", build="b")
    assert r.status_code == 200, r.text


def test_a_real_worker_registers_and_renders_under_required_credentials(
    tmp_path: Path,
) -> None:
    c = Coordinator(tmp_path / "farm", args=["--require-worker-credentials"]).start()
    credential = tmp_path / "creds" / "render-1"
    worker = Worker(c, "render-1", args=["--credential-file", str(credential)])
    try:
        shared = c.token("worker")
        r = call(c, "POST", "/v1/lease", shared, worker="old", build="b")
        assert r.status_code == 403 and "--require-worker-credentials" in r.text
        first = job(c)
        worker.start()
        wait_until("the job done", lambda: c.job(first)["state"] == "done", timeout=120)
        assert stat.S_IMODE(credential.stat().st_mode) == 0o600
        kept = credential.read_text().strip()
        # Started again, it acts with the credential it kept.
        worker.kill(signal.SIGTERM)
        second = job(c)
        worker.start()
        wait_until("again", lambda: c.job(second)["state"] == "done", timeout=120)
        assert credential.read_text().strip() == kept
        assert "registered" in worker.log.read_text()
    finally:
        worker.kill(signal.SIGTERM)
        c.kill(signal.SIGTERM)
