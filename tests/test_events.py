"""The dashboard's server side over HTTP, on real farms: the page and its
files, sign-in sessions and CSRF, and the live event stream
(`GET /v1/events`) — what a job's life publishes, replay from
`Last-Event-ID` after a restart and on another replica, `resync` when the
gap was pruned, and the cap on streams.

The browser itself is tested in tests/test_dashboard.py.
"""

from __future__ import annotations

import json
import re
import signal
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import requests
import services
from farm import ROOT, Coordinator, Worker, replica, submit, wait_until

MINIMAL = ROOT / "scenes" / "minimal.json"
KEYFRAMES = ROOT / "scenes" / "keyframes.json"
# 2×2 tiles a frame: a second or two for two frames on one worker.
JOB = ("--size", "64x64", "--tile", "32", "--aa", "1", "--name", "events")


@dataclass
class Event:
    id: int
    kind: str
    data: dict[str, Any]


@dataclass
class Stream:
    """An event stream read on a thread into `events`."""

    response: requests.Response
    events: list[Event] = field(default_factory=list)
    comments: list[str] = field(default_factory=list)
    thread: threading.Thread | None = None

    def start(self) -> Stream:
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()
        return self

    def _read(self) -> None:
        fields: dict[str, str] = {}
        try:
            for raw in self.response.iter_lines(decode_unicode=True):
                line = raw or ""
                if line == "":
                    if "data" in fields:
                        self.events.append(
                            Event(
                                int(fields.get("id", "-1")),
                                fields.get("event", "message"),
                                json.loads(fields["data"]),
                            )
                        )
                    fields = {}
                elif line.startswith(":"):
                    self.comments.append(line[1:].strip())
                else:
                    name, _, value = line.partition(":")
                    fields[name] = value[1:] if value.startswith(" ") else value
        except (requests.RequestException, AttributeError, ValueError):
            pass

    def wait_for(self, what: str, match: Any, timeout: float = 60.0) -> list[Event]:
        return wait_until(
            what, lambda: [e for e in list(self.events) if match(e)], timeout
        )

    def close(self) -> None:
        self.response.close()


def open_stream(
    coordinator: Coordinator,
    last_event_id: int | None = None,
    session: requests.Session | None = None,
) -> Stream:
    headers: dict[str, str] = {}
    if session is None:
        headers.update(coordinator.auth("client"))
    if last_event_id is not None:
        headers["Last-Event-ID"] = str(last_event_id)
    r = (session or requests).get(
        coordinator.url + "/v1/events", headers=headers, stream=True, timeout=60
    )
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/event-stream")
    assert "content-encoding" not in r.headers, "event streams are never compressed"
    return Stream(r).start()


def sign_in(coordinator: Coordinator, url: str | None = None) -> requests.Session:
    """A browser-like session signed in with the client token."""
    s = requests.Session()
    r = s.post(
        (url or coordinator.url) + "/v1/session",
        json={"token": coordinator.token("client")},
        timeout=30,
    )
    assert r.status_code == 200, r.text
    s.headers["X-Dusk-CSRF"] = r.json()["csrf"]
    return s


@pytest.fixture
def coordinator(tmp_path: Path) -> Iterator[Coordinator]:
    c = Coordinator(tmp_path / "farm", args=["--lease-seconds", "5"]).start()
    try:
        yield c
    finally:
        c.kill(signal.SIGTERM)


def test_the_page_is_served_with_its_files_and_api_paths_stay_json(
    coordinator: Coordinator,
) -> None:
    page = requests.get(coordinator.url + "/", timeout=30)
    assert page.status_code == 200
    assert page.headers["content-type"].startswith("text/html")
    assert page.headers["cache-control"] == "no-cache"
    assert "default-src 'self'" in page.headers["content-security-policy"]
    assets = re.findall(r'"(/assets/[0-9a-f]{16})/', page.text)
    assert assets, page.text
    script = requests.get(coordinator.url + assets[0] + "/app.js", timeout=30)
    assert script.status_code == 200
    assert script.headers["content-type"].startswith("text/javascript")
    assert "immutable" in script.headers["cache-control"]
    stale = requests.get(
        coordinator.url + "/assets/0000000000000000/app.js", timeout=30
    )
    assert stale.status_code == 404 and stale.json()["error"]["code"] == "not_found"
    # The page's own routes load the page; the API's unknown paths do not.
    for route in ["/jobs", "/jobs/12", "/workers"]:
        r = requests.get(coordinator.url + route, timeout=30)
        assert r.status_code == 200 and "{{ASSETS}}" not in r.text, route
    api = requests.get(coordinator.url + "/v1/no-such-route", timeout=30)
    assert api.status_code == 404
    assert api.json()["error"]["code"] == "not_found"
    post = requests.post(coordinator.url + "/jobs", timeout=30)
    assert post.status_code == 404


def test_sign_in_sessions_and_csrf(coordinator: Coordinator) -> None:
    url = coordinator.url
    wrong = requests.post(url + "/v1/session", json={"token": "nope"}, timeout=30)
    assert wrong.status_code == 401, wrong.text
    worker = requests.post(
        url + "/v1/session", json={"token": coordinator.token("worker")}, timeout=30
    )
    assert worker.status_code == 403
    assert "worker token cannot sign in" in worker.json()["error"]["message"]
    assert "set-cookie" not in worker.headers

    browser = requests.Session()
    r = browser.post(url + "/v1/session", json={"token": coordinator.token("client")})
    assert r.status_code == 200
    cookie = r.headers["set-cookie"]
    for attribute in ["HttpOnly", "SameSite=Strict", "Path=/", "Max-Age=43200"]:
        assert attribute in cookie, cookie
    assert "Secure" not in cookie, "plain HTTP: a Secure cookie would not be sent"
    csrf = r.json()["csrf"]
    assert browser.get(url + "/v1/session").json()["csrf"] == csrf
    assert browser.get(url + "/v1/jobs").status_code == 200
    job = submit(coordinator, str(MINIMAL), *JOB)
    # A change with the cookie alone is refused: another site could send it.
    refused = browser.post(url + f"/v1/jobs/{job}/pause")
    assert refused.status_code == 403
    assert "X-Dusk-CSRF" in refused.json()["error"]["message"]
    assert coordinator.job(job)["state"] == "queued"
    wrong_csrf = browser.post(
        url + f"/v1/jobs/{job}/pause",
        headers={"X-Dusk-CSRF": csrf[:-1] + ("1" if csrf[-1] == "0" else "0")},
    )
    assert wrong_csrf.status_code == 403
    paused = browser.post(url + f"/v1/jobs/{job}/pause", headers={"X-Dusk-CSRF": csrf})
    assert paused.status_code == 200 and paused.json()["state"] == "paused"
    # The worker routes do not take a session.
    lease = browser.post(
        url + "/v1/lease",
        json={"worker": "x", "build": "b"},
        headers={"X-Dusk-CSRF": csrf},
    )
    assert lease.status_code == 403
    out = browser.delete(url + "/v1/session", headers={"X-Dusk-CSRF": csrf})
    assert out.status_code == 204
    assert "Max-Age=0" in out.headers["set-cookie"]
    # The cookie is gone from the jar; sent again by hand, it is dead.
    gone = requests.get(
        url + "/v1/jobs", headers={"Cookie": f"dusk_session={cookie_value(cookie)}"}
    )
    assert gone.status_code == 401
    assert "sign in again" in gone.json()["error"]["message"]


def cookie_value(set_cookie: str) -> str:
    return set_cookie.split(";", 1)[0].split("=", 1)[1]


def test_a_job_streams_its_tiles_frames_and_end_and_replays_after_an_id(
    coordinator: Coordinator,
) -> None:
    stream = open_stream(coordinator)
    wait_until("the stream's greeting", lambda: stream.comments)
    job = submit(coordinator, str(KEYFRAMES), *JOB, "--frames", "0-1")
    worker = Worker(coordinator, "w1").start()
    try:
        stream.wait_for(
            "the job's end",
            lambda e: e.kind == "job" and e.data["change"] == "ended",
        )
    finally:
        worker.kill(signal.SIGTERM)
    assert "@" in coordinator.job(job)["submitted_by"], "the client says who"
    events = [e for e in stream.events if e.data.get("job", job) == job]
    ids = [e.id for e in stream.events]
    assert ids == sorted(ids) and len(set(ids)) == len(ids), ids
    assert (events[0].kind, events[0].data["change"]) == ("job", "submitted")
    tiles = [e for e in events if e.kind == "tile"]
    tasks = {e.data["task"] for e in tiles}
    assert len(tasks) == 8, tiles
    for task in tasks:
        states = [e.data["state"] for e in tiles if e.data["task"] == task]
        assert states == ["rendering", "done"], (task, states)
    done = [e.data for e in tiles if e.data["state"] == "done"]
    assert all(d["worker"] == "w1" and d["wall_seconds"] >= 0 for d in done)
    assert all(len(d["rect"]) == 4 for d in done)
    frames = sorted(e.data["frame"] for e in events if e.kind == "frame")
    assert frames == [0, 1]
    assert not [e for e in events if e.kind == "log"], "done tiles say so themselves"
    ended = [e for e in events if e.kind == "job" and e.data["change"] == "ended"]
    assert [e.data["state"] for e in ended] == ["done"]
    assert any(
        e.kind == "worker" and e.data == {"name": "w1", "change": "seen"}
        for e in stream.events
    )
    stream.close()

    # A reconnect after the fifth event gets exactly the rest.
    cut = stream.events[4].id
    replay = open_stream(coordinator, last_event_id=cut)
    rest = [e for e in stream.events if e.id > cut]
    replay.wait_for("the replay", lambda e: e.id == rest[-1].id)
    assert [(e.id, e.kind, e.data) for e in replay.events] == [
        (e.id, e.kind, e.data) for e in rest
    ]
    replay.close()
    bad = requests.get(
        coordinator.url + "/v1/events",
        headers={**coordinator.auth("client"), "Last-Event-ID": "abc"},
        timeout=30,
    )
    assert bad.status_code == 400


def test_the_stream_survives_a_coordinator_restart(coordinator: Coordinator) -> None:
    stream = open_stream(coordinator)
    first = submit(coordinator, str(MINIMAL), *JOB)
    stream.wait_for("the first job", lambda e: e.data.get("job") == first)
    seen = stream.events[-1].id
    coordinator.kill(signal.SIGKILL)
    coordinator.start()
    stream.close()
    # While the page was away, a job came and was paused.
    second = submit(coordinator, str(MINIMAL), *JOB)
    requests.post(
        coordinator.url + f"/v1/jobs/{second}/pause",
        headers=coordinator.auth("client"),
        timeout=30,
    ).raise_for_status()
    again = open_stream(coordinator, last_event_id=seen)
    caught_up = again.wait_for(
        "the events it missed",
        lambda e: e.data.get("job") == second and e.data["change"] == "paused",
    )
    changes = [e.data["change"] for e in again.events if e.data.get("job") == second]
    assert changes == ["submitted", "paused"], changes
    assert all(e.id > seen for e in again.events)
    assert caught_up[0].data["state"] == "paused"
    again.close()


def test_a_gap_older_than_the_window_asks_the_page_to_resync(tmp_path: Path) -> None:
    c = Coordinator(tmp_path / "farm", args=["--events-keep-seconds", "1"]).start()
    try:
        job = submit(c, str(MINIMAL), *JOB)
        first = open_stream(c, last_event_id=0)
        first.wait_for("the submission", lambda e: e.data.get("job") == job)
        first.close()
        # The sweep prunes every ten seconds; the window is one.
        pruned = wait_until(
            "the submission's event to be pruned",
            lambda: _resynced(c),
            timeout=40,
            poll=1.0,
        )
        assert pruned.kind == "resync" and "no longer kept" in pruned.data["why"]
        assert pruned.id >= first.events[-1].id
    finally:
        c.kill(signal.SIGTERM)


def _resynced(c: Coordinator) -> Event | None:
    s = open_stream(c, last_event_id=0)
    try:
        found = s.wait_for("a first event", lambda e: True, timeout=5)
        return found[0] if found[0].kind == "resync" else None
    except TimeoutError:
        return None
    finally:
        s.close()


def test_streams_are_capped_and_a_closed_one_frees_its_place(tmp_path: Path) -> None:
    c = Coordinator(tmp_path / "farm", args=["--max-event-streams", "1"]).start()
    try:
        one = open_stream(c)
        wait_until("the greeting", lambda: one.comments)
        refused = requests.get(
            c.url + "/v1/events", headers=c.auth("client"), timeout=30
        )
        assert refused.status_code == 503
        assert "--max-event-streams" in refused.json()["error"]["message"]
        # Ordinary requests are not capped by streams.
        assert c.get("/v1/jobs").status_code == 200
        assert "dusk_event_streams 1\n" in c.get("/metrics").text
        one.close()

        def reopened() -> bool:
            r = requests.get(
                c.url + "/v1/events", headers=c.auth("client"), stream=True, timeout=30
            )
            r.close()
            return r.status_code == 200

        wait_until("the closed stream's place", reopened, timeout=20, poll=0.2)
    finally:
        c.kill(signal.SIGTERM)


def test_replicas_share_sessions_and_events(
    postgres: services.Postgres, s3: services.S3Server, tmp_path: Path
) -> None:
    root = tmp_path / "farm"
    root.mkdir()
    a, b = (
        replica(
            root,
            name,
            postgres.url,
            f"s3://{s3.bucket}/farm",
            s3.endpoint,
            s3.env(),
        )
        for name in ("a", "b")
    )
    try:
        a.start()
        b.start()
        browser = sign_in(a)
        # Signed in on one replica, honoured by the other.
        assert browser.get(b.url + "/v1/jobs", timeout=30).status_code == 200
        on_b = open_stream(b, session=browser)
        wait_until("b's greeting", lambda: on_b.comments)
        job = submit(a, str(MINIMAL), *JOB)
        paused = browser.post(b.url + f"/v1/jobs/{job}/pause", timeout=30)
        assert paused.status_code == 200, paused.text
        seen = on_b.wait_for(
            "a's submission and b's pause on b's stream",
            lambda e: e.data.get("job") == job and e.data["change"] == "paused",
            timeout=30,
        )
        on_b.close()
        mine = [e for e in on_b.events if e.data.get("job") == job]
        assert [e.data["change"] for e in mine] == ["submitted", "paused"]
        # A page that reconnects to the other replica resumes exactly.
        on_a = open_stream(a, last_event_id=mine[0].id)
        on_a.wait_for("the replay on a", lambda e: e.id == seen[0].id, timeout=30)
        assert [e.id for e in on_a.events if e.id <= seen[0].id] == [
            e.id for e in on_b.events if mine[0].id < e.id <= seen[0].id
        ]
        on_a.close()
        # Signed out on b, signed out on a.
        cookie = browser.cookies["dusk_session"]
        out = browser.delete(b.url + "/v1/session", timeout=30)
        assert out.status_code == 204
        dead = requests.get(
            a.url + "/v1/jobs", headers={"Cookie": f"dusk_session={cookie}"}, timeout=30
        )
        assert dead.status_code == 401
    finally:
        for r in (a, b):
            r.kill(signal.SIGTERM)
