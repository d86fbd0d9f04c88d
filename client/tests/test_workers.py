"""Workers: the list followed page by page, drain, and the two commands."""

from __future__ import annotations

from typing import Any

import pytest
import responses
from responses import matchers

import dusk
from dusk import cli

from .conftest import URL, error_body


def worker_json(name: str, **fields: Any) -> dict[str, Any]:
    """A worker as GET /v1/workers lists it (API.md's example), with changes."""
    worker: dict[str, Any] = {
        "name": name,
        "build": "dusk-renderer 0.1.0+3fa2c1d09e7b",
        "host": "render-7",
        "tags": [],
        "state": "rendering",
        "task": {
            "task": 812,
            "job": 7,
            "frame": 12,
            "tile": 3,
            "rect": [128, 0, 128, 128],
            "since": 1765760010.5,
        },
        "last_seen": 1765760012.0,
        "tiles_done": 412,
        "failures": 1,
        "tiles_last_hour": 120,
        "seconds_per_tile": 2.4,
        "drain_requested": None,
        "drained": None,
    }
    worker.update(fields)
    return worker


def test_workers_follows_every_page(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.get(
        f"{URL}/v1/workers",
        match=[matchers.query_param_matcher({"limit": "2"})],
        json={"workers": [worker_json("a"), worker_json("b")], "next": "62"},
    )
    mock.get(
        f"{URL}/v1/workers",
        match=[matchers.query_param_matcher({"limit": "2", "after": "62"})],
        json={
            "workers": [worker_json("c", state="idle", task=None, newer="kept")],
            "next": None,
        },
    )
    workers = client.workers(page_size=2)
    assert [w.name for w in workers] == ["a", "b", "c"]
    a = workers[0]
    assert a.task == dusk.WorkerTask(812, 7, 12, 3, (128, 0, 128, 128), 1765760010.5)
    assert (a.host, a.tiles_done, a.failures, a.seconds_per_tile) == (
        "render-7",
        412,
        1,
        2.4,
    )
    assert workers[2].task is None and workers[2].raw["newer"] == "kept"


def test_a_list_without_next_is_one_page_and_a_stuck_cursor_is_refused(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.get(f"{URL}/v1/workers", json={"workers": [worker_json("a")]})
    assert [w.name for w in client.workers()] == ["a"]
    mock.replace(responses.GET, f"{URL}/v1/workers", json={"workers": [], "next": "61"})
    with pytest.raises(dusk.DuskError) as err:
        client.workers()
    assert err.value.code == "bad_response" and "does not move on" in str(err.value)


def test_drain_posts_to_the_worker_by_its_quoted_name(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    call = mock.post(
        f"{URL}/v1/workers/host%2F1/drain",
        json=worker_json("host/1", state="draining", drain_requested=1.0),
    )
    worker = client.drain("host/1")
    assert worker.state == "draining" and worker.drain_requested == 1.0
    assert call.call_count == 1


@pytest.mark.usefixtures("fake_coordinator_env")
def test_the_workers_table_and_drain_commands(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(
        f"{URL}/v1/workers",
        json={
            "workers": [
                worker_json("a"),
                worker_json("b\x1b[2J", state="offline", task=None, host=None),
            ],
            "next": None,
        },
    )
    assert cli.main(["workers"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["NAME", "STATE", "HOST"]
    assert lines[1].split()[:4] == ["a", "rendering", "render-7", "7/12/3"]
    assert "\x1b" not in lines[2] and lines[2].startswith("b\\x1b[2J")

    mock.post(
        f"{URL}/v1/workers/a/drain",
        json=worker_json("a", state="draining", drain_requested=1.0),
    )
    assert cli.main(["drain", "a"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("worker a draining: it finishes job 7 frame 12 tile 3")

    mock.post(
        f"{URL}/v1/workers/old/drain",
        status=409,
        json=error_body("conflict", 'worker "old" is older than drain'),
    )
    assert cli.main(["drain", "old"]) == 1
    assert "older than drain" in capsys.readouterr().err


@pytest.mark.usefixtures("fake_coordinator_env")
def test_a_worker_rendering_a_check_is_marked(
    client: dusk.Client,
    mock: responses.RequestsMock,
    capsys: pytest.CaptureFixture[str],
) -> None:
    check = {"task": 1 << 40, "job": 7, "frame": 12, "tile": 3, "check": True}
    check.update(rect=[128, 0, 128, 128], since=None)
    mock.get(
        f"{URL}/v1/workers",
        json={"workers": [worker_json("a", task=check)], "next": None},
    )
    assert cli.main(["workers"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[:5] == ["a", "rendering", "render-7", "7/12/3", "(check)"]
    task = client.workers()[0].task
    assert task is not None and task.check
    assert not dusk.WorkerTask.from_json(worker_json("b")["task"]).check


@pytest.mark.usefixtures("fake_coordinator_env")
def test_an_empty_farm_says_so(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/workers", json={"workers": [], "next": None})
    assert cli.main(["workers"]) == 0
    assert capsys.readouterr().out == "no worker has asked for work yet\n"
