"""The Python API against a fake coordinator."""

from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Any

import pytest
import requests
import responses

import dusk
from dusk import CoordinatorUnreachable, DuskError, JobFailed

from .conftest import (
    MESH_A,
    MESH_B,
    TOKEN,
    URL,
    error_body,
    job_json,
    posted,
    scene_with_meshes,
)

PNG = b"\x89PNG\r\n\x1a\n" + b"frame bytes" * 100


def sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def test_submit_uploads_only_missing_assets_and_sends_the_job(
    client: dusk.Client, scene_file: Path, mock: responses.RequestsMock
) -> None:
    mock.head(f"{URL}/v1/assets/{sha(MESH_A)}", status=200)
    mock.head(f"{URL}/v1/assets/{sha(MESH_B)}", status=404)
    mock.put(
        f"{URL}/v1/assets/{sha(MESH_B)}",
        status=201,
        json={"sha256": sha(MESH_B), "bytes": 1},
    )
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(7, state="queued"))

    job = client.submit(
        scene_file,
        frames="0-2",
        size="320x240",
        aa=2,
        glossy_samples=3,
        tile=64,
        priority=5,
        overrides={"numFrames": 3, "aa": 9},
    )

    assert (
        job.id == 7
        and job.last_status is not None
        and job.last_status.state == "queued"
    )
    methods = [c.request.method for c in mock.calls]
    assert methods == ["HEAD", "HEAD", "PUT", "POST"]
    body = posted(mock.calls[3])
    assert (
        body["scene"] == scene_with_meshes()
    )  # the paths as written; the coordinator rewrites
    assert body["assets"] == {"assets/a.obj": sha(MESH_A), "assets/b.obj": sha(MESH_B)}
    assert body["frames"] == "0-2"
    assert body["overrides"] == {
        "numFrames": 3,
        "width": 320,
        "height": 240,
        "aa": 2,
        "glossySamples": 3,
    }
    assert body["split"] == {"tile": 64}
    assert body["name"] == "scene"  # the file's stem
    assert body["priority"] == 5
    assert len(body["client_token"]) == 32
    assert mock.calls[3].request.headers["Authorization"] == f"Bearer {TOKEN}"


def test_submit_a_dict_without_meshes_sends_only_what_is_set(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(3))
    scene = {"root": {"children": [{"type": "sphere"}]}}
    client.submit(scene, frames=[0, 4, 8])
    assert len(mock.calls) == 1
    body = posted(mock.calls[0])
    assert set(body) == {
        "scene",
        "assets",
        "frames",
        "priority",
        "client_token",
        "submitted_by",
    }
    assert body["assets"] == {}
    assert body["frames"] == "0,4,8"
    assert body["submitted_by"] == dusk.client.default_submitter()
    assert "@" in body["submitted_by"]


def test_the_submitter_is_named_or_left_out(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(3))
    scene = {"root": {}}
    client.submit(scene, submitted_by="ann@studio")
    client.submit(scene, submitted_by="")
    assert posted(mock.calls[0])["submitted_by"] == "ann@studio"
    assert "submitted_by" not in posted(mock.calls[1])


def test_a_coordinator_older_than_submitters_gets_the_job_without_one(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    old = {
        "error": {
            "code": "bad_request",
            "message": "body: unknown field `submitted_by`, expected one of `scene`",
        }
    }
    mock.post(f"{URL}/v1/jobs", status=400, json=old)
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(3))
    job = client.submit({"root": {}})
    assert job.id == 3
    assert "submitted_by" in posted(mock.calls[0])
    assert "submitted_by" not in posted(mock.calls[1])


def test_a_size_of_another_shape_is_noted(
    client: dusk.Client,
    mock: responses.RequestsMock,
    caplog: pytest.LogCaptureFixture,
) -> None:
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(3))
    scene = {"root": {}, "render": {"width": 320, "height": 240}}
    with caplog.at_level("WARNING", logger="dusk"):
        client.submit(scene, size="640x480")
        assert not caplog.records, "the same shape says nothing"
        client.submit(scene, size="200x200")
    (record,) = caplog.records
    assert record.getMessage() == (
        "--size 200x200 (1.00:1) is narrower than the scene's 320x240 (1.33:1): "
        "the vertical field of view is kept, so the sides are cropped"
    )
    assert dusk.client.aspect_note(scene, (64, 16)) is not None
    assert "widens" in (dusk.client.aspect_note(scene, (64, 16)) or "")
    assert dusk.client.aspect_note({"root": {}}, (64, 16)) is None


def test_submit_with_a_missing_mesh_uploads_nothing(
    client: dusk.Client, scene_file: Path, mock: responses.RequestsMock
) -> None:
    (scene_file.parent / "assets" / "a.obj").unlink()
    with pytest.raises(DuskError, match=r"root.children\[1\].children\[0\].mesh"):
        client.submit(scene_file)
    assert len(mock.calls) == 0


def test_a_retried_submit_reuses_its_client_token(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    route = f"{URL}/v1/jobs"
    mock.post(route, body=requests.ConnectionError("connection reset"))
    mock.post(route, status=503, json=error_body("internal", "database is locked"))
    mock.post(route, status=200, json=job_json(11))  # the token matched: the same job

    job = client.submit({"root": {}})

    assert job.id == 11
    tokens = [posted(c)["client_token"] for c in mock.calls]
    assert len(tokens) == 3 and len(set(tokens)) == 1

    mock.post(route, status=201, json=job_json(12))
    client.submit({"root": {}})
    assert posted(mock.calls[-1])["client_token"] != tokens[0]


def test_an_explicit_client_token_is_sent_as_given(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.post(f"{URL}/v1/jobs", status=200, json=job_json(7))
    assert client.submit({"root": {}}, client_token="cityscape-v1").id == 7
    assert posted(mock.calls[-1])["client_token"] == "cityscape-v1"


def test_submit_gives_up_after_its_retries(mock: responses.RequestsMock) -> None:
    client = dusk.Client(URL, TOKEN, retries=2, backoff=0)
    mock.post(f"{URL}/v1/jobs", body=requests.ConnectionError("refused"))
    with pytest.raises(
        CoordinatorUnreachable, match=f"cannot reach the coordinator at {URL}"
    ):
        client.submit({"root": {}})
    assert len(mock.calls) == 3


def test_a_refused_scene_is_not_retried(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    message = 'scene: root.children[2].mat: no material "glas"'
    mock.post(f"{URL}/v1/jobs", status=400, json=error_body("bad_scene", message))
    with pytest.raises(DuskError) as caught:
        client.submit({"root": {}})
    assert (caught.value.status, caught.value.code, caught.value.message) == (
        400,
        "bad_scene",
        message,
    )
    assert str(caught.value) == message
    assert len(mock.calls) == 1


def test_an_answer_without_an_error_body(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.get(f"{URL}/v1/jobs/7", status=418, body="<html>teapot</html>")
    with pytest.raises(DuskError) as caught:
        client.job(7)
    assert caught.value.code == "http_418"
    assert f"HTTP 418 I'm a Teapot from GET {URL}/v1/jobs/7" == str(caught.value)


def test_reads_retry_on_5xx(client: dusk.Client, mock: responses.RequestsMock) -> None:
    mock.get(f"{URL}/v1/jobs/7", status=502, body="bad gateway")
    mock.get(f"{URL}/v1/jobs/7", json=job_json())
    assert client.job(7).id == 7
    assert len(mock.calls) == 2


def test_unreachable_coordinator_is_a_dusk_error() -> None:
    client = dusk.Client("127.0.0.1:9", TOKEN, retries=0)  # the discard port: refused
    with pytest.raises(DuskError) as caught:
        client.jobs()
    assert str(caught.value).startswith(
        "cannot reach the coordinator at http://127.0.0.1:9: "
    )
    assert caught.value.status is None and caught.value.code == "unreachable"


def test_status_is_typed(client: dusk.Client, mock: responses.RequestsMock) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json())
    status = client.job(7).status()
    assert status.state == "running" and not status.finished
    assert (status.width, status.height, status.tile) == (256, 256, 128)
    assert status.tasks == dusk.TaskCounts(queued=6, leased=2, done=4, failed=0)
    assert status.frames is not None and status.frames[0] == dusk.FrameStatus(
        frame=0,
        time=16.5,
        done=True,
        wall_seconds=1.9,
        cpu_seconds=3.7,
        rmse=0.0041,
        url="/v1/jobs/7/frames/0",
    )
    assert status.frames[1].rmse is None


def test_jobs_lists_handles(client: dusk.Client, mock: responses.RequestsMock) -> None:
    listed = [job_json(9, frames=None, split="frame"), job_json(8, state="done")]
    for job in listed:
        job.pop("frames")
    mock.get(f"{URL}/v1/jobs", json={"jobs": listed})
    jobs = client.jobs()
    assert [j.id for j in jobs] == [9, 8]
    assert jobs[0].last_status is not None and jobs[0].last_status.frames is None
    assert jobs[0].last_status.tile is None


def test_jobs_sends_its_filters_with_every_page(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    first = job_json(9, state="done", started=10.0, ended=25.5, duration_seconds=15.5)
    first.pop("frames")
    second = job_json(4, state="done")
    second.pop("frames")
    match = responses.matchers.query_param_matcher
    mock.get(
        f"{URL}/v1/jobs",
        json={"jobs": [first], "next": "39"},
        match=[match({"state": "done", "name": "city"})],
    )
    mock.get(
        f"{URL}/v1/jobs",
        json={"jobs": [second], "next": None},
        match=[match({"state": "done", "name": "city", "after": "39"})],
    )
    jobs = client.jobs(state="done", name="city")
    assert [j.id for j in jobs] == [9, 4]
    status = jobs[0].last_status
    assert status is not None
    assert (status.started, status.ended, status.duration_seconds) == (
        10.0,
        25.5,
        15.5,
    )
    assert jobs[1].last_status is not None and jobs[1].last_status.started is None


def test_plan_timeline_and_farm(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.get(
        f"{URL}/v1/jobs/7/plan",
        json={"job": 7, "plan": "anti-aliasing: off\n", "overrides": {"aa": 1}},
    )
    mock.get(
        f"{URL}/v1/jobs/7/timeline",
        json={
            "job": 7,
            "frames": [
                {
                    "frame": 0,
                    "time": 16.0,
                    "dispatch": 0,
                    "first_leased": 5.0,
                    "finished": 9.0,
                    "wall_seconds": 1.5,
                    "cpu_seconds": 3.0,
                    "rmse": 0.01,
                    "state": "done",
                },
                {
                    "frame": 1,
                    "time": 16.5,
                    "dispatch": 1,
                    "first_leased": None,
                    "finished": None,
                    "wall_seconds": 0,
                    "cpu_seconds": 0,
                    "rmse": None,
                    "state": "pending",
                },
            ],
        },
    )
    mock.get(f"{URL}/v1/farm", json={"jobs": {"running": 1}, "tiles_per_minute": []})
    job = dusk.Job(client, 7)
    plan = job.plan()
    assert (plan.job, plan.plan, plan.overrides) == (
        7,
        "anti-aliasing: off\n",
        {"aa": 1},
    )
    timeline = job.timeline()
    assert [(t.frame, t.dispatch, t.finished, t.state) for t in timeline] == [
        (0, 0, 9.0, "done"),
        (1, 1, None, "pending"),
    ]
    assert client.farm()["jobs"] == {"running": 1}
    mock.get(f"{URL}/v1/jobs/8/plan", json={"job": 8})
    with pytest.raises(DuskError, match="plan this client cannot read"):
        dusk.Job(client, 8).plan()


def running_then(final: dict[str, Any], mock: responses.RequestsMock) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json(state="queued", frames_done=0))
    mock.get(f"{URL}/v1/jobs/7", json=job_json(state="running", frames_done=2))
    mock.get(f"{URL}/v1/jobs/7", json=final)


def test_wait_until_done(
    client: dusk.Client,
    mock: responses.RequestsMock,
    capsys: pytest.CaptureFixture[str],
) -> None:
    running_then(job_json(state="done", frames_done=3, eta_seconds=0.0), mock)
    status = dusk.Job(client, 7).wait(progress=True, poll=0)
    assert status.state == "done" and status.frames_done == 3
    assert len(mock.calls) == 3
    err = capsys.readouterr().err
    assert "3/3 frames" in err and "tiles/s" in err


def test_progress_into_a_log_redraws_at_most_once_a_second(
    client: dusk.Client,
    mock: responses.RequestsMock,
    capsys: pytest.CaptureFixture[str],
) -> None:
    # Thirty polls over about three seconds, frames moving at each, stderr
    # not a terminal: about one redraw a second, plus the first and the
    # last (twice a second before, when tqdm's own redraws came on top).
    for done in range(30):
        mock.get(
            f"{URL}/v1/jobs/7", json=job_json(state="running", frames_done=done % 3)
        )
    mock.get(f"{URL}/v1/jobs/7", json=job_json(state="done", frames_done=3))
    started = time.monotonic()
    dusk.Job(client, 7).wait(progress=True, poll=0.1)
    elapsed = time.monotonic() - started
    err = capsys.readouterr().err
    draws = err.count("job 7:")
    assert 1 <= draws <= elapsed + 3.5, (draws, elapsed, err)


def test_wait_on_a_failed_job_raises(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    running_then(job_json(state="failed", error="frame 2: renderer panicked"), mock)
    with pytest.raises(
        JobFailed, match="job 7 failed: frame 2: renderer panicked"
    ) as caught:
        dusk.Job(client, 7).wait(progress=False, poll=0)
    assert caught.value.job.state == "failed"


def test_wait_on_a_cancelled_job_raises(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json(state="cancelled"))
    with pytest.raises(DuskError, match="job 7 was cancelled"):
        dusk.Job(client, 7).wait(progress=False, poll=0)


def test_wait_with_a_timeout(client: dusk.Client, mock: responses.RequestsMock) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json())
    with pytest.raises(DuskError, match="still running after 0 s"):
        dusk.Job(client, 7).wait(progress=False, poll=0, timeout=0)


def test_fetch_writes_finished_frames(
    client: dusk.Client, mock: responses.RequestsMock, tmp_path: Path
) -> None:
    frames = job_json()["frames"]
    frames[2].update(done=True)
    mock.get(f"{URL}/v1/jobs/7", json=job_json(frames=frames, frames_done=2))
    mock.get(f"{URL}/v1/jobs/7/frames/0", body=PNG, content_type="image/png")
    mock.get(f"{URL}/v1/jobs/7/frames/2", body=PNG + b"2", content_type="image/png")
    out = tmp_path / "out" / "frames"
    out.mkdir(parents=True)
    (out / "0002.png").write_bytes(b"already here")

    paths = dusk.Job(client, 7).fetch(out)

    assert paths == [out / "0000.png", out / "0002.png"]
    assert (out / "0000.png").read_bytes() == PNG
    assert (out / "0002.png").read_bytes() == b"already here"  # kept, not fetched again
    assert sorted(p.name for p in out.iterdir()) == [
        "0000.png",
        "0002.png",
    ]  # no temporaries
    assert [c.request.url for c in mock.calls] == [
        f"{URL}/v1/jobs/7",
        f"{URL}/v1/jobs/7/frames/0",
    ]


def test_fetch_leaves_no_partial_file(
    client: dusk.Client, mock: responses.RequestsMock, tmp_path: Path
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json())
    mock.get(
        f"{URL}/v1/jobs/7/frames/0",
        status=409,
        json=error_body("conflict", "not finished"),
    )
    with pytest.raises(DuskError, match="not finished"):
        dusk.Job(client, 7).fetch(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_job_actions(client: dusk.Client, mock: responses.RequestsMock) -> None:
    mock.post(f"{URL}/v1/jobs/7/cancel", json=job_json(state="cancelled"))
    mock.post(f"{URL}/v1/jobs/7/retry", json=job_json(state="queued"))
    mock.patch(f"{URL}/v1/jobs/7", json=job_json(priority=5))
    mock.delete(f"{URL}/v1/jobs/7", status=204)
    job = dusk.Job(client, 7)
    assert job.cancel().state == "cancelled"
    assert job.retry().state == "queued"
    assert job.set_priority(5).priority == 5
    job.delete()
    assert posted(mock.calls[2]) == {"priority": 5}
    assert [c.request.method for c in mock.calls] == ["POST", "POST", "PATCH", "DELETE"]


def test_cancel_of_a_finished_job(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.post(
        f"{URL}/v1/jobs/7/cancel",
        status=409,
        json=error_body("conflict", "job 7 is already done"),
    )
    with pytest.raises(DuskError, match="job 7 is already done") as caught:
        dusk.Job(client, 7).cancel()
    assert caught.value.status == 409
    assert len(mock.calls) == 1  # actions are not retried


def test_a_read_timeout_is_unreachable(mock: responses.RequestsMock) -> None:
    client = dusk.Client(URL, TOKEN, timeout=2.5, retries=0)
    mock.get(f"{URL}/v1/jobs", body=requests.ReadTimeout("read timed out"))
    with pytest.raises(CoordinatorUnreachable, match="no answer within 2.5 s"):
        client.jobs()


def test_target_error_becomes_the_target_error_override() -> None:
    from dusk.client import job_body

    body = job_body({"render": {}}, assets={}, target_error=0.05, aa=2)
    assert body["overrides"] == {"aa": 2, "targetError": 0.05}
    with pytest.raises(DuskError, match="target_error: expected a number"):
        job_body({}, assets={}, target_error="0.05")  # type: ignore[arg-type]
