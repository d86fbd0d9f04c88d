"""Output formats, fetching some frames and thumbnails, against a fake coordinator."""

from __future__ import annotations

from pathlib import Path

import pytest
import responses

import dusk
from dusk import DuskError
from dusk.frames import parse_frames

from .conftest import URL, job_json, posted

EXR = b"\x76\x2f\x31\x01" + b"exr bytes" * 10
PNG = b"\x89PNG\r\n\x1a\n" + b"thumbnail"


def all_done() -> list[dict]:
    frames = job_json()["frames"]
    for f in frames:
        f.update(done=True)
    return frames


def test_submit_sends_the_format(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(7, format="exr"))
    scene = {"root": {}}
    job = client.submit(scene, format="exr")
    assert posted(mock.calls[0])["format"] == "exr"
    assert job.last_status is not None and job.last_status.format == "exr"
    client.submit(scene)
    assert "format" not in posted(mock.calls[1])


def test_an_unknown_format_is_refused_before_anything_is_sent(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    with pytest.raises(DuskError, match="unknown format 'tiff'") as err:
        client.submit({"root": {}}, format="tiff")  # type: ignore[arg-type]
    assert err.value.code == "bad_request"
    assert not mock.calls


def test_a_status_without_format_is_png() -> None:
    assert dusk.JobStatus.from_json(job_json()).format == "png"


def test_fetch_writes_exr_frames_and_only_those_asked_for(
    client: dusk.Client, mock: responses.RequestsMock, tmp_path: Path
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json(frames=all_done(), format="exr"))
    mock.get(f"{URL}/v1/jobs/7/frames/0", body=EXR)
    mock.get(f"{URL}/v1/jobs/7/frames/2", body=EXR + b"2")
    paths = dusk.Job(client, 7).fetch(tmp_path, frames="0-2x2")
    assert paths == [tmp_path / "0000.exr", tmp_path / "0002.exr"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["0000.exr", "0002.exr"]
    assert (tmp_path / "0002.exr").read_bytes() == EXR + b"2"


def test_fetch_of_a_frame_the_job_lacks_is_refused(
    client: dusk.Client, mock: responses.RequestsMock, tmp_path: Path
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json(frames=all_done()))
    with pytest.raises(DuskError, match="job 7 has no frame 5") as err:
        dusk.Job(client, 7).fetch(tmp_path, frames=[1, 5])
    assert err.value.code == "bad_frames"


def test_no_video_of_exr_frames(
    client: dusk.Client, mock: responses.RequestsMock, tmp_path: Path
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json(format="exr"))
    with pytest.raises(DuskError, match="EXR"):
        dusk.Job(client, 7).fetch(tmp_path, video=tmp_path / "v.mp4")


def test_thumbnail_is_fetched_with_its_size_and_written(
    client: dusk.Client, mock: responses.RequestsMock, tmp_path: Path
) -> None:
    mock.get(f"{URL}/v1/jobs/7/frames/2/thumbnail", body=PNG)
    out = tmp_path / "t.png"
    assert dusk.Job(client, 7).thumbnail(2, out, size=64) == PNG
    assert out.read_bytes() == PNG
    assert mock.calls[0].request.url.endswith("/thumbnail?size=64")
    assert [p.name for p in tmp_path.iterdir()] == ["t.png"]


def test_frame_lists_parse_as_the_renderer_reads_them() -> None:
    assert parse_frames("0-9x3") == [0, 3, 6, 9]
    assert parse_frames("3, 5-7,3") == [3, 5, 6, 7]
    for bad in ["", "a", "5-3", "0-9x0", "1-"]:
        with pytest.raises(DuskError) as err:
            parse_frames(bad)
        assert err.value.code == "bad_frames"
