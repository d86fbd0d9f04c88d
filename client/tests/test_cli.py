"""The command line: output shapes, one-line errors, settings."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import responses

from dusk import cli

from .conftest import URL, error_body, job_json, posted

PNG = b"\x89PNG\r\n\x1a\nfake"


pytestmark = pytest.mark.usefixtures("fake_coordinator_env")


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("dusk: error: ")
    assert "Traceback" not in err
    return lines[0]


def test_submit_prints_the_job_id_last(
    mock: responses.RequestsMock, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "ball.json"
    scene.write_text(json.dumps({"root": {"children": [{"type": "sphere"}]}}))
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(42))
    argv = [
        str(scene),
        "--frames",
        "0-9",
        "--size",
        "64x48",
        "--tile",
        "32",
        "--priority",
        "-1",
    ]
    assert cli.main(["submit", *argv]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-1] == "42"
    body = posted(mock.calls[0])
    assert body["overrides"] == {"width": 64, "height": 48}
    assert (body["frames"], body["split"], body["priority"], body["name"]) == (
        "0-9",
        {"tile": 32},
        -1,
        "ball",
    )


def test_submit_requires_worker_pools_and_status_names_them(
    mock: responses.RequestsMock, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "ball.json"
    scene.write_text(json.dumps({"root": {"children": [{"type": "sphere"}]}}))
    warning = "no worker ... lack big-memory; start workers with --tags big-memory"
    job = job_json(9, requires=["big-memory", "fast"], warning=warning)
    mock.post(f"{URL}/v1/jobs", status=201, json=job)
    mock.get(f"{URL}/v1/jobs/9", json=job)
    argv = [str(scene), "--requires", "fast, big-memory"]
    assert cli.main(["submit", *argv]) == 0
    assert posted(mock.calls[0])["requires"] == ["fast", "big-memory"]
    assert "requires" not in posted_without_requires(tmp_path, mock)
    assert cli.main(["status", "9"]) == 0
    out = capsys.readouterr().out
    assert "requires big-memory, fast" in out
    assert f"warning  {warning}" in out


def posted_without_requires(
    tmp_path: Path, mock: responses.RequestsMock
) -> dict[str, Any]:
    """The body of a submission without --requires (no field at all)."""
    scene = tmp_path / "plain.json"
    scene.write_text(json.dumps({"root": {"children": [{"type": "sphere"}]}}))
    assert cli.main(["submit", str(scene)]) == 0
    return posted(mock.calls[-1])


def test_submit_wait_and_fetch(
    mock: responses.RequestsMock, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "ball.json"
    scene.write_text(json.dumps({"root": {}}))
    frames = [{"frame": 0, "time": 12.0, "done": True, "url": "/v1/jobs/5/frames/0"}]
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(5, state="queued"))
    mock.get(
        f"{URL}/v1/jobs/5",
        json=job_json(5, state="done", frames=frames, frames_done=1, frames_total=1),
    )
    mock.get(f"{URL}/v1/jobs/5/frames/0", body=PNG)
    out_dir = tmp_path / "frames"
    assert cli.main(["submit", str(scene), "--out", str(out_dir)]) == 0
    captured = capsys.readouterr()
    assert captured.out.splitlines() == ["5"]
    assert "job 5 done" in captured.err and f"1 frame in {out_dir}" in captured.err
    assert (out_dir / "0000.png").read_bytes() == PNG


def test_submit_wait_on_a_failing_job(
    mock: responses.RequestsMock, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "ball.json"
    scene.write_text(json.dumps({"root": {}}))
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(5))
    mock.get(
        f"{URL}/v1/jobs/5",
        json=job_json(5, state="failed", error="frame 0: boom\nsecond line"),
    )
    assert cli.main(["submit", str(scene), "--wait", "--quiet"]) == 1
    captured = capsys.readouterr()
    assert captured.out.splitlines()[-1] == "5"
    assert (
        one_error_line(captured.err)
        == "dusk: error: job 5 failed: frame 0: boom second line"
    )


def test_a_missing_mesh_is_one_line(
    mock: responses.RequestsMock, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "s.json"
    scene.write_text(
        json.dumps({"root": {"children": [{"type": "mesh", "mesh": "gone.obj"}]}})
    )
    assert cli.main(["submit", str(scene)]) == 1
    captured = capsys.readouterr()
    line = one_error_line(captured.err)
    assert "root.children[0].mesh" in line and str(tmp_path / "gone.obj") in line
    assert captured.out == ""


def test_a_bad_scene_file_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "s.json"
    scene.write_text('{"root": ')
    assert cli.main(["submit", str(scene)]) == 1
    assert "not valid JSON" in one_error_line(capsys.readouterr().err)


def test_coordinator_errors_are_one_line(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs/99", status=404, json=error_body("not_found", "no job 99"))
    assert cli.main(["status", "99"]) == 1
    assert one_error_line(capsys.readouterr().err) == "dusk: error: no job 99"


def test_unauthorized_says_where_the_token_came_from(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(
        f"{URL}/v1/jobs", status=401, json=error_body("unauthorized", "unknown token")
    )
    assert cli.main(["jobs"]) == 1
    assert one_error_line(capsys.readouterr().err) == (
        "dusk: error: unknown token (token from DUSK_TOKEN)"
    )


def test_unreachable_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr("dusk.http.Transport._pause", lambda self, attempt: None)
    assert cli.main(["--coordinator", "127.0.0.1:9", "jobs"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith(
        "dusk: error: cannot reach the coordinator at http://127.0.0.1:9: "
    )


def test_global_options_after_the_command(
    mock: responses.RequestsMock,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.delenv("DUSK_TOKEN")
    monkeypatch.delenv("DUSK_COORDINATOR")
    (tmp_path / "address").write_text("coord.test:80")
    (tmp_path / "client.token").write_text("from-data\n")
    mock.get("http://coord.test:80/v1/jobs", json={"jobs": []})
    assert cli.main(["jobs", "--data", str(tmp_path)]) == 0
    assert mock.calls[0].request.headers["Authorization"] == "Bearer from-data"
    assert capsys.readouterr().out == "no jobs\n"


def test_status_summary(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json())
    assert cli.main(["status", "7"]) == 0
    out = capsys.readouterr().out
    assert 'job 7 "scene": running, priority 0' in out
    assert "frames   1/3 done" in out
    assert "tasks    6 queued, 2 leased, 4 done, 0 failed" in out
    assert "4.2 tiles/s, ETA 0:15" in out
    frame_rows = [
        line.split()
        for line in out.splitlines()
        if line.strip().startswith(("0 ", "1 "))
    ]
    assert frame_rows == [
        ["0", "16:30:00", "done", "1.900", "3.700", "0.0041"],
        ["1", "16:36:00", "pending", "-", "-", "-"],
    ]
    header = [line for line in out.splitlines() if line.strip().startswith("frame ")]
    assert header[0].split()[:5] == ["frame", "time", "of", "day", "state"]


def test_status_shows_the_coordinators_warning(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json(warning="no worker has asked for work"))
    assert cli.main(["status", "7"]) == 0
    assert "warning  no worker has asked for work" in capsys.readouterr().out


def test_status_shows_how_much_was_verified(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    verification = {"sampled": 14, "matched": 11, "mismatched": 1, "pending": 2}
    mock.get(f"{URL}/v1/jobs/7", json=job_json(verification=verification))
    assert cli.main(["status", "7"]) == 0
    line = next(
        x for x in capsys.readouterr().out.splitlines() if x.startswith("verified")
    )
    assert line == (
        "verified 11 of 14 sampled tiles rendered again and identical, "
        "1 different, 2 waiting for another worker"
    )


def test_status_says_nothing_of_verification_with_nothing_sampled(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json(verification={"sampled": 0}))
    assert cli.main(["status", "7"]) == 0
    assert "verified" not in capsys.readouterr().out


def test_status_shows_no_time_for_a_frame_not_started(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    frames = job_json()["frames"]
    frames[1].update(tiles_done=0, tiles_total=4, wall_seconds=0.0, cpu_seconds=0.0)
    mock.get(f"{URL}/v1/jobs/7", json=job_json(frames=frames))
    assert cli.main(["status", "7"]) == 0
    row = [line for line in capsys.readouterr().out.splitlines() if "16:36" in line]
    assert row[0].split() == ["1", "16:36:00", "pending", "-", "-", "-"]


def test_status_shows_tiles_of_a_frame_in_progress(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    frames = job_json()["frames"]
    frames[1].update(tiles_done=3, tiles_total=4, wall_seconds=1.5)
    mock.get(f"{URL}/v1/jobs/7", json=job_json(frames=frames))
    assert cli.main(["status", "7"]) == 0
    row = [line for line in capsys.readouterr().out.splitlines() if "16:36" in line]
    assert row[0].split() == ["1", "16:36:00", "3/4", "tiles", "1.500", "-", "-"]


def test_status_shows_the_error(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(
        f"{URL}/v1/jobs/7", json=job_json(state="failed", error="frame 1: bad mesh")
    )
    assert cli.main(["status", "7"]) == 0
    assert "error    frame 1: bad mesh" in capsys.readouterr().out


def test_status_json_is_the_raw_job(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json(extra_field="kept"))
    assert cli.main(["status", "7", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == job_json(extra_field="kept")


def test_jobs_one_line_each(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(
        f"{URL}/v1/jobs",
        json={"jobs": [job_json(9, name="big one"), job_json(8, state="done")]},
    )
    assert cli.main(["jobs"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2
    assert lines[0].split()[:3] == ["9", "running", "1/3"] and lines[0].endswith(
        "big one"
    )
    assert lines[1].split()[:2] == ["8", "done"]


def test_jobs_json(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs", json={"jobs": [job_json(9)]})
    assert cli.main(["jobs", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"jobs": [job_json(9)]}


def test_fetch_prints_folder_and_count(
    mock: responses.RequestsMock, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json())
    mock.get(f"{URL}/v1/jobs/7/frames/0", body=PNG)
    assert cli.main(["fetch", "7", "--out", str(tmp_path / "o"), "-q"]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == f"1 frame in {tmp_path / 'o'}"
    assert "1 of 3 frames finished" in captured.err


def test_wait_prints_the_outcome(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json(state="done", frames_done=3))
    assert cli.main(["wait", "7", "-q"]) == 0
    assert capsys.readouterr().out.strip() == "job 7 done: 3/3 frames"


def test_actions(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.post(f"{URL}/v1/jobs/7/cancel", json=job_json(state="cancelled"))
    mock.post(f"{URL}/v1/jobs/7/pause", json=job_json(state="paused"))
    mock.post(f"{URL}/v1/jobs/7/resume", json=job_json(state="running"))
    mock.post(f"{URL}/v1/jobs/7/retry", json=job_json(state="queued"))
    mock.patch(f"{URL}/v1/jobs/7", json=job_json(priority=-3))
    mock.delete(f"{URL}/v1/jobs/7", status=204)
    assert cli.main(["cancel", "7"]) == 0
    assert cli.main(["pause", "7"]) == 0
    assert cli.main(["resume", "7"]) == 0
    assert cli.main(["retry", "7"]) == 0
    assert cli.main(["priority", "7", "-3"]) == 0
    assert cli.main(["delete", "7", "--force"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "job 7 cancelled: 1/3 frames kept",
        "job 7 paused: nothing more is handed out; 2 tasks already leased will finish",
        "job 7 running: 2 frames to render",
        "job 7 queued: 2 frames to render",
        "job 7 priority -3",
        "job 7 deleted",
    ]
    assert posted(mock.calls[4]) == {"priority": -3}


def test_no_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([]) == 2
    assert "a command is required" in capsys.readouterr().err


def test_a_bad_job_id_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        cli.main(["status", "seven"])
    assert caught.value.code == 2
    assert "not a job id: 'seven'" in capsys.readouterr().err


def test_an_unwritable_out_folder_is_one_line(
    mock: responses.RequestsMock, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    mock.get(f"{URL}/v1/jobs/7", json=job_json())
    assert cli.main(["fetch", "7", "--out", str(blocker / "frames")]) == 1
    assert f"cannot create {blocker / 'frames'}" in one_error_line(
        capsys.readouterr().err
    )
