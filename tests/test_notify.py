"""Job-end notifications, end to end: a receiver on loopback gets a signed
event for a done job; a receiver that refuses connections at first still
gets the event once it is up (retries with a short backoff); a failed job's
event carries its error; a host off the allowlist is refused at submission.
And, from the same issue, `dusk wait` on a farm with no worker says so.
"""

from __future__ import annotations

import json
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import requests

import dusk
from farm import BIN, ROOT, Coordinator, Worker, client_command, free_port
from farm import dusk as run_dusk
from farm import submit, wait_until

SCENE = ROOT / "scenes" / "keyframes.json"
RETRY = ["--notify-retry-base-ms", "200"]


class Receiver:
    """An HTTP server in a thread on 127.0.0.1 that keeps what it is sent."""

    def __init__(self, port: int = 0) -> None:
        self.events: list[tuple[dict[str, str], bytes]] = []
        events = self.events

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802 (http.server's name)
                length = int(self.headers.get("Content-Length", "0"))
                body = self.rfile.read(length)
                events.append(({k.lower(): v for k, v in self.headers.items()}, body))
                self.send_response(204)
                self.end_headers()

            def log_message(self, *args: Any) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.port = int(self.server.server_address[1])
        self.url = f"http://127.0.0.1:{self.port}/hook"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@contextmanager
def farm(tmp_path: Path, *args: str) -> Iterator[Coordinator]:
    coordinator = Coordinator(tmp_path / "farm", args=[*RETRY, *args]).start()
    try:
        yield coordinator
    finally:
        coordinator.kill()


def secret(coordinator: Coordinator) -> str:
    out = subprocess.run(
        [
            str(BIN / "dusk-coordinator"),
            "webhook-secret",
            "--data",
            str(coordinator.data),
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=30,
    ).stdout
    return out.strip()


def notifications(coordinator: Coordinator, job: int) -> list[dict[str, Any]]:
    r = coordinator.get(f"/v1/jobs/{job}/notifications")
    r.raise_for_status()
    return list(r.json()["notifications"])


def event(receiver: Receiver, coordinator: Coordinator) -> dict[str, Any]:
    """The one event received, its signature checked with the farm's secret."""
    wait_until("the event", lambda: receiver.events, timeout=15)
    headers, body = receiver.events[0]
    assert headers["content-type"] == "application/json"
    assert dusk.verify_signature(
        secret(coordinator),
        headers["x-dusk-timestamp"],
        body,
        headers["x-dusk-signature"],
    ), headers
    assert not dusk.verify_signature(
        "not the secret",
        headers["x-dusk-timestamp"],
        body,
        headers["x-dusk-signature"],
    )
    return dict(json.loads(body))


def test_a_done_job_is_notified_signed(tmp_path: Path) -> None:
    receiver = Receiver()
    with farm(tmp_path) as coordinator:
        worker = Worker(coordinator, "w1").start()
        try:
            job = submit(
                coordinator,
                str(SCENE),
                "--frames",
                "0",
                "--size",
                "32x24",
                "--name",
                "hooked",
                "--notify",
                receiver.url,
            )
            got = event(receiver, coordinator)
        finally:
            worker.kill()
        assert got["event"] == "job.ended"
        assert (got["job"], got["state"], got["name"]) == (job, "done", "hooked")
        assert (got["frames_done"], got["frames_total"], got["error"]) == (1, 1, None)
        assert got["attempt"] == 1 and isinstance(got["delivery"], int)
        assert coordinator.job(job)["notify"] == receiver.url
        wait_until(
            "the delivery recorded",
            lambda: notifications(coordinator, job)[0]["outcome"] == "delivered",
            timeout=10,
        )
        shown = notifications(coordinator, job)[0]
        assert (shown["attempts"], shown["last_status"]) == (1, 204), shown
    receiver.close()


def test_a_receiver_that_is_down_at_first_gets_the_event_later(tmp_path: Path) -> None:
    port = free_port()  # nobody listens yet: connections are refused
    url = f"http://127.0.0.1:{port}/hook"
    with farm(tmp_path) as coordinator:
        job = submit(coordinator, str(SCENE), "--frames", "0-2", "--notify", url)
        run_dusk(coordinator, "cancel", str(job))
        wait_until(
            "two failed attempts",
            lambda: notifications(coordinator, job)[0]["attempts"] >= 2,
            timeout=10,
        )
        down = notifications(coordinator, job)[0]
        assert down["outcome"] == "pending" and down["last_error"], down
        receiver = Receiver(port)
        try:
            got = event(receiver, coordinator)
            assert (got["job"], got["state"], got["frames_done"]) == (
                job,
                "cancelled",
                0,
            )
            assert got["attempt"] >= 3
            wait_until(
                "the delivery recorded",
                lambda: notifications(coordinator, job)[0]["outcome"] == "delivered",
                timeout=10,
            )
            assert len(receiver.events) == 1, "delivered once"
        finally:
            receiver.close()


def test_a_failed_job_is_notified_with_its_error(tmp_path: Path) -> None:
    receiver = Receiver()
    with farm(tmp_path, "--max-attempts", "1", "--notify-default", receiver.url) as c:
        job = submit(c, str(SCENE), "--frames", "0")
        worker = {"Authorization": f"Bearer {c.token('worker')}"}
        lease = requests.post(
            f"{c.url}/v1/lease",
            json={"worker": "fake", "build": "fake-build"},
            headers=worker,
            timeout=10,
        ).json()
        requests.post(
            f"{c.url}/v1/tasks/{lease['task']}/fail",
            json={
                "epoch": lease["epoch"],
                "worker": "fake",
                "message": "out of memory",
            },
            headers=worker,
            timeout=10,
        ).raise_for_status()
        got = event(receiver, c)
        assert (got["job"], got["state"]) == (job, "failed")
        assert "out of memory" in got["error"]
    receiver.close()


def test_a_host_off_the_allowlist_is_refused_at_submission(tmp_path: Path) -> None:
    with farm(tmp_path, "--notify-allow", "hooks.internal") as coordinator:
        refused = run_dusk(
            coordinator,
            "submit",
            str(SCENE),
            "--notify",
            "https://hooks.example.com/x",
            check=False,
        )
        assert refused.returncode != 0
        assert "hooks.example.com" in refused.stderr, refused.stderr
        assert "--notify-allow" in refused.stderr, refused.stderr
        body = {"scene": json.loads(SCENE.read_text()), "notify": "ftp://127.0.0.1/x"}
        r = requests.post(
            f"{coordinator.url}/v1/jobs",
            json=body,
            headers=coordinator.auth("client"),
            timeout=10,
        )
        assert r.status_code == 400 and "http and https" in r.text, r.text
        assert coordinator.get("/v1/jobs").json()["jobs"] == []


def test_wait_says_once_that_no_worker_is_connected_and_fails_when_cancelled(
    tmp_path: Path,
) -> None:
    # Part of the same issue: `dusk wait` on a farm with no worker.
    with farm(tmp_path) as coordinator:
        job = submit(coordinator, str(SCENE), "--frames", "0")
        command, env = client_command(coordinator, "wait", str(job))
        err = tmp_path / "wait.err"
        with open(err, "w") as stderr:
            waiting = subprocess.Popen(
                command, env=env, stdout=subprocess.PIPE, stderr=stderr, text=True
            )
        try:
            wait_until(
                "the no-worker notice",
                lambda: "no worker is connected" in err.read_text(),
                timeout=10,
            )
            time.sleep(2.5)  # another look at the workers: nothing new to say
            run_dusk(coordinator, "cancel", str(job))
            assert waiting.wait(timeout=10) != 0
        finally:
            waiting.kill()
        assert err.read_text().count("no worker is connected") == 1, err.read_text()
