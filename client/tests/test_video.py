"""Frames to video: frame order, odd sizes, ffmpeg's errors, `--video`."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import responses

import dusk
from dusk import DuskError, cli, video

from .conftest import TOKEN, URL, job_json, png_bytes

COLOURS = {0: (255, 0, 0), 22: (0, 255, 0), 44: (0, 0, 255)}


def ffmpeg_or_skip() -> str:
    try:
        return video.find_ffmpeg()
    except DuskError:
        pytest.skip("no ffmpeg on PATH and no imageio-ffmpeg")


@pytest.fixture
def frames(tmp_path: Path) -> Path:
    """out/0000.png, 0022.png, 0044.png: 5×3 pixels (odd), red, green, blue."""
    folder = tmp_path / "out"
    folder.mkdir()
    for n, rgb in COLOURS.items():
        (folder / f"{n:04d}.png").write_bytes(png_bytes(5, 3, rgb))
    (folder / "notes.txt").write_text("not a frame")
    return folder


def decoded_frames(ffmpeg: str, path: Path) -> list[tuple[int, int, int]]:
    """The mean colour of each frame of a video (decoded to raw 1×1 RGB)."""
    raw = subprocess.run(
        [ffmpeg, "-v", "error", "-i", str(path), "-vf", "scale=1:1", "-f", "rawvideo"]
        + ["-pix_fmt", "rgb24", "-"],
        capture_output=True,
        check=True,
    ).stdout
    return [(raw[i], raw[i + 1], raw[i + 2]) for i in range(0, len(raw), 3)]


def brightest(colour: tuple[int, int, int]) -> int:
    """Which channel of a colour is strongest: 0 red, 1 green, 2 blue."""
    return max(range(3), key=lambda i: colour[i])


def test_frame_files_are_in_frame_order(frames: Path) -> None:
    (frames / "0100.png").write_bytes(png_bytes(5, 3, (1, 1, 1)))
    names = [p.name for p in video.frame_files(frames)]
    assert names == ["0000.png", "0022.png", "0044.png", "0100.png"]


def test_encode_three_frames(frames: Path, tmp_path: Path) -> None:
    ffmpeg = ffmpeg_or_skip()
    out = video.encode(frames, tmp_path / "videos" / "out.mp4")
    assert out == tmp_path / "videos" / "out.mp4"
    assert out.stat().st_size > 0
    assert [p.name for p in out.parent.iterdir()] == ["out.mp4"]  # no leftovers
    probe = subprocess.run(
        [ffmpeg, "-hide_banner", "-i", str(out)],
        capture_output=True,
        text=True,
        check=False,
    ).stderr
    assert re.search(r"Video: h264 .*yuv420p.*, 6x4\b", probe), probe  # padded
    assert " 30 fps" in probe
    # Three frames, in frame order: red, green, blue.
    colours = decoded_frames(ffmpeg, out)
    assert len(colours) == 3
    assert [brightest(c) for c in colours] == [0, 1, 2]


def test_encode_a_list_at_another_rate(frames: Path, tmp_path: Path) -> None:
    ffmpeg = ffmpeg_or_skip()
    paths = sorted(frames.glob("*.png"), reverse=True)  # given order wins
    out = video.encode(paths, tmp_path / "back.mp4", fps=12)
    probe = subprocess.run(
        [ffmpeg, "-i", str(out)], capture_output=True, text=True, check=False
    )
    assert " 12 fps" in probe.stderr
    colours = decoded_frames(ffmpeg, out)
    assert [brightest(c) for c in colours] == [2, 1, 0]


def fake_ffmpeg(tmp_path: Path, body: str) -> str:
    path = tmp_path / "fake-ffmpeg"
    path.write_text(f"#!{sys.executable}\nimport sys, os, json\n{body}\n")
    path.chmod(0o755)
    return str(path)


def test_frames_are_fed_contiguously_in_order(frames: Path, tmp_path: Path) -> None:
    record = tmp_path / "seen.json"
    ffmpeg = fake_ffmpeg(
        tmp_path,
        f"""
args = sys.argv[1:]
folder = os.path.dirname(args[args.index("-i") + 1])
seen = {{n: os.path.basename(os.path.realpath(os.path.join(folder, n)))
        for n in sorted(os.listdir(folder))}}
json.dump({{"args": args, "seen": seen}}, open({str(record)!r}, "w"))
open(args[-1], "wb").write(b"video")
""",
    )
    out = video.encode(frames, tmp_path / "v.mp4", fps=24, ffmpeg=ffmpeg)
    assert out.read_bytes() == b"video"
    data = json.loads(record.read_text())
    assert data["seen"] == {
        "000000.png": "0000.png",
        "000001.png": "0022.png",
        "000002.png": "0044.png",
    }
    args = data["args"]
    for flag, value in [
        ("-framerate", "24"),
        ("-c:v", "libx264"),
        ("-pix_fmt", "yuv420p"),
        ("-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"),
    ]:
        assert args[args.index(flag) + 1] == value


def test_an_ffmpeg_failure_is_one_line_with_its_last_error(
    frames: Path, tmp_path: Path
) -> None:
    ffmpeg = fake_ffmpeg(
        tmp_path,
        "sys.stderr.write('[libx264] something\\nUnknown encoder \\'libx264\\'\\n\\n')\n"
        "sys.exit(1)",
    )
    with pytest.raises(DuskError) as caught:
        video.encode(frames, tmp_path / "v.mp4", ffmpeg=ffmpeg)
    assert caught.value.code == "ffmpeg_failed"
    assert str(caught.value) == (
        f"ffmpeg failed to encode {tmp_path / 'v.mp4'}: Unknown encoder 'libx264'"
    )
    assert not list(tmp_path.glob("*.mp4")) and not list(tmp_path.glob(".v.*"))


def test_no_ffmpeg_anywhere(monkeypatch: pytest.MonkeyPatch, frames: Path) -> None:
    monkeypatch.setattr("shutil.which", lambda name: None)
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    with pytest.raises(DuskError) as caught:
        video.encode(frames, frames / "v.mp4")
    assert caught.value.code == "no_ffmpeg"
    assert "pip install imageio-ffmpeg" in str(caught.value)


def test_no_frames(tmp_path: Path) -> None:
    with pytest.raises(DuskError, match="no frames to encode in"):
        video.encode(tmp_path, tmp_path / "v.mp4")


def mock_done_job(mock: responses.RequestsMock) -> None:
    frames = [
        {"frame": n, "time": 12.0, "done": True, "url": f"/v1/jobs/7/frames/{n}"}
        for n in COLOURS
    ]
    mock.get(
        f"{URL}/v1/jobs/7",
        json=job_json(7, state="done", frames=frames, frames_done=3, frames_total=3),
    )
    for n, rgb in COLOURS.items():
        mock.get(f"{URL}/v1/jobs/7/frames/{n}", body=png_bytes(5, 3, rgb))


def test_job_fetch_with_video(
    client: dusk.Client, mock: responses.RequestsMock, tmp_path: Path
) -> None:
    ffmpeg_or_skip()
    mock_done_job(mock)
    paths = dusk.Job(client, 7).fetch(tmp_path / "f", video=tmp_path / "job.mp4")
    assert [p.name for p in paths] == ["0000.png", "0022.png", "0044.png"]
    assert (tmp_path / "job.mp4").stat().st_size > 0


def test_dusk_fetch_video(
    mock: responses.RequestsMock,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    ffmpeg_or_skip()
    monkeypatch.setenv("DUSK_COORDINATOR", URL)
    monkeypatch.setenv("DUSK_TOKEN", TOKEN)
    mock_done_job(mock)
    out = tmp_path / "job.mp4"
    argv = ["fetch", "7", "--out", str(tmp_path / "f"), "--video", str(out)]
    assert cli.main([*argv, "--fps", "24", "-q"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        f"3 frames in {(tmp_path / 'f').resolve()}",
        f"video {out.resolve()}: 3 frames at 24 fps",
    ]
    assert out.stat().st_size > 0


def test_dusk_submit_video_needs_out(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("DUSK_TOKEN", TOKEN)
    scene = tmp_path / "s.json"
    scene.write_text('{"root": {}}')
    assert cli.main(["submit", str(scene), "--video", str(tmp_path / "v.mp4")]) == 1
    assert "--video needs --out DIR" in capsys.readouterr().err


def test_a_video_named_for_another_format_is_refused_before_any_work(
    frames: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(DuskError, match=r"name it \.mp4, \.mkv or \.mov \(not \.gif\)"):
        video.encode(frames, tmp_path / "v.gif")
    # The CLI refuses before it submits or waits for anything.
    scene = tmp_path / "s.json"
    scene.write_text("{}")
    code = cli.main(
        ["submit", str(scene), "--out", str(tmp_path / "o"), "--video", "x.gif"]
    )
    assert code == 1
    assert "the video is H.264" in capsys.readouterr().err
