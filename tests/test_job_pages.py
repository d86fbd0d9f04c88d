"""A job's frames, paged.

A job's view holds its first 1,000 frames and `frames_next`, the cursor of
the rest, which `GET /v1/jobs/{id}/frames?limit=&after=` pages in frame
order; the Python client follows it, so `Job.status()` still has every
frame. A cursor this list never gave is refused. A 100,000-frame job's
view stays small (the build before answered 15.8 MB, every frame).
"""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import requests
from dusk import Client
from farm import ROOT, Coordinator


@pytest.fixture
def coordinator(tmp_path: Path) -> Iterator[Coordinator]:
    c = Coordinator(tmp_path / "farm").start()
    yield c
    c.kill(signal.SIGTERM)


def submit(c: Coordinator, frames: int) -> int:
    scene = json.loads((ROOT / "scenes" / "minimal.json").read_text())
    r = requests.post(
        f"{c.url}/v1/jobs",
        json={
            "scene": scene,
            "overrides": {
                "width": 16,
                "height": 16,
                "numFrames": frames,
                "timeIncrement": 0.001,
            },
        },
        headers=c.auth("client"),
        timeout=120,
    )
    assert r.status_code == 201, r.text
    body = r.json()
    assert len(body["frames"]) == min(frames, 1000)
    return int(body["id"])


def test_a_jobs_frames_are_paged_in_order(coordinator: Coordinator) -> None:
    job = submit(coordinator, 2500)
    view = coordinator.job(job)
    assert [f["frame"] for f in view["frames"]] == list(range(1000))
    assert view["frames_next"]
    assert view["frames_total"] == 2500

    seen: list[int] = []
    after = None
    while True:
        params = {"limit": "700"} | ({"after": after} if after else {})
        r = requests.get(
            f"{coordinator.url}/v1/jobs/{job}/frames",
            params=params,
            headers=coordinator.auth("client"),
            timeout=30,
        )
        assert r.status_code == 200, r.text
        page = r.json()
        assert len(page["frames"]) <= 700
        seen += [f["frame"] for f in page["frames"]]
        after = page["next"]
        if after is None:
            break
    assert seen == list(range(2500))

    status = (
        Client(coordinator.url, token=coordinator.token("client")).job(job).status()
    )
    assert status.frames is not None
    assert [f.frame for f in status.frames] == list(range(2500))


def test_a_cursor_the_list_never_gave_is_refused(coordinator: Coordinator) -> None:
    job = submit(coordinator, 3)
    for bad in ["zz", "6a6f62", "-1"]:
        r = requests.get(
            f"{coordinator.url}/v1/jobs/{job}/frames",
            params={"after": bad},
            headers=coordinator.auth("client"),
            timeout=30,
        )
        assert r.status_code == 400, (bad, r.text)
        assert r.json()["error"]["code"] == "bad_request"
    r = requests.get(
        f"{coordinator.url}/v1/jobs/{job + 1}/frames",
        headers=coordinator.auth("client"),
        timeout=30,
    )
    assert r.status_code == 404


def test_a_huge_jobs_view_stays_small(coordinator: Coordinator) -> None:
    job = submit(coordinator, 100_000)
    start = time.monotonic()
    r = coordinator.get(f"/v1/jobs/{job}")
    took = time.monotonic() - start
    assert r.status_code == 200
    assert len(r.content) < 400_000, len(r.content)
    assert r.json()["frames_total"] == 100_000
    print(f"a 100,000-frame job's view: {len(r.content)} bytes in {took * 1000:.0f} ms")
