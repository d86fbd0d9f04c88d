"""A job's frames as a video: H.264 in an MP4 (or any container ffmpeg knows).

>>> import dusk.video
>>> dusk.video.encode("out/city", "city.mp4", fps=30)   # out/city/0000.png, 0022.png, ...

Frames are taken in frame order whatever their numbers (a job rendered
with ``--frames 0-509x22`` has 0000, 0022, 0044, ...): they are linked
into a temporary folder under contiguous numbers and read from there.
Each frame becomes one video frame at ``fps`` frames a second. The video is
H.264 (libx264, CRF 18: visually lossless for renders) in yuv420p, the
pixel format every player takes; yuv420p needs even sizes, so an odd
width or height is padded by one black column or row.

ffmpeg is the ``ffmpeg`` on ``PATH``, else the binary the
``imageio-ffmpeg`` package ships (a dependency of the client).
"""

from __future__ import annotations

import importlib
import os
import secrets
import shutil
import subprocess
import tempfile
from collections.abc import Iterable
from pathlib import Path

from .errors import DuskError

DEFAULT_FPS = 30.0
#: libx264's constant-quality setting: 18 is visually lossless, 23 its default.
CRF = 18


def find_ffmpeg() -> str:
    """The ffmpeg to run: ``ffmpeg`` on PATH, else imageio-ffmpeg's binary."""
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        module = importlib.import_module("imageio_ffmpeg")
    except ImportError:
        raise DuskError(
            None,
            "no_ffmpeg",
            "no ffmpeg: install ffmpeg on PATH, or `pip install imageio-ffmpeg`",
        ) from None
    try:
        return str(module.get_ffmpeg_exe())
    except Exception as err:  # imageio-ffmpeg raises RuntimeError without a binary
        raise DuskError(None, "no_ffmpeg", f"no ffmpeg: {err}") from err


def frame_files(folder: str | os.PathLike[str]) -> list[Path]:
    """The frames in ``folder`` (``0000.png``, ``0022.png``, ...), by frame number.

    Only files whose name is a number with a ``.png`` suffix count, as
    :meth:`dusk.Job.fetch` writes them.
    """
    directory = Path(folder)
    try:
        entries = list(directory.iterdir())
    except OSError as err:
        raise DuskError(
            None,
            "io_error",
            f"cannot read frames in {directory}: {err.strerror or err}",
        ) from err
    frames = [
        p
        for p in entries
        if p.suffix.lower() == ".png" and p.stem.isdigit() and p.is_file()
    ]
    return sorted(frames, key=lambda p: int(p.stem))


def encode(
    frames: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    fps: float = DEFAULT_FPS,
    *,
    ffmpeg: str | None = None,
) -> Path:
    """Encode frames into the video ``out``; return its path.

    ``frames`` is a folder of numbered frames (see :func:`frame_files`) or
    the image files in the order to show them (what ``job.fetch`` returns).
    ``ffmpeg`` overrides :func:`find_ffmpeg`. The video is written under a
    temporary name and renamed, so ``out`` is complete or absent. A missing
    ffmpeg or a failing one is a DuskError (codes ``no_ffmpeg``,
    ``ffmpeg_failed``, the latter with ffmpeg's last line of errors).
    """
    check_video_name(out)
    if isinstance(frames, (str, os.PathLike)):
        source = Path(frames)
        paths = frame_files(source)
        if not paths:
            raise DuskError(None, "no_frames", f"no frames to encode in {source}")
    else:
        paths = [Path(p) for p in frames]
        if not paths:
            raise DuskError(None, "no_frames", "no frames to encode")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not fps > 0:
        raise DuskError(
            None, "bad_request", f"fps: expected a positive number, got {fps!r}"
        )
    suffix = paths[0].suffix.lower()
    if any(p.suffix.lower() != suffix for p in paths):
        raise DuskError(
            None, "bad_request", "frames: all frames must be one image type"
        )
    for p in paths:
        if not p.is_file():
            raise DuskError(None, "io_error", f"no frame {p}")
    exe = ffmpeg or find_ffmpeg()
    video = Path(out)
    try:
        video.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise DuskError(
            None, "io_error", f"cannot create {video.parent}: {err.strerror or err}"
        ) from err
    partial = video.with_name(
        f".{video.stem}.{secrets.token_hex(4)}.part{video.suffix}"
    )
    with tempfile.TemporaryDirectory(prefix="dusk-video-") as tmp:
        for i, path in enumerate(paths):
            _link(path.resolve(), Path(tmp) / f"{i:06d}{suffix}")
        command = [
            exe,
            "-hide_banner",
            "-nostdin",
            "-loglevel",
            "error",
            "-y",
            "-framerate",
            f"{fps:g}",
            "-start_number",
            "0",
            "-i",
            str(Path(tmp) / f"%06d{suffix}"),
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",
            "-crf",
            str(CRF),
            "-movflags",
            "+faststart",
            str(partial),
        ]
        try:
            result = subprocess.run(
                command, capture_output=True, text=True, check=False
            )
        except OSError as err:
            raise DuskError(
                None, "no_ffmpeg", f"cannot run ffmpeg {exe}: {err.strerror or err}"
            ) from err
    if result.returncode != 0:
        partial.unlink(missing_ok=True)
        lines = [line.strip() for line in result.stderr.splitlines() if line.strip()]
        last = lines[-1] if lines else f"exit status {result.returncode}"
        raise DuskError(
            None, "ffmpeg_failed", f"ffmpeg failed to encode {video}: {last}"
        )
    try:
        os.replace(partial, video)
    except OSError as err:
        partial.unlink(missing_ok=True)
        raise DuskError(
            None, "io_error", f"cannot write {video}: {err.strerror or err}"
        ) from err
    return video


def _link(target: Path, link: Path) -> None:
    """A symbolic link, or a copy where links are not allowed (some Windows)."""
    try:
        link.symlink_to(target)
    except OSError:
        shutil.copyfile(target, link)


#: The containers an H.264 video is written in, by file suffix.
VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")


def check_video_name(out: str | os.PathLike[str]) -> None:
    """Refuse a video name whose suffix is not an H.264 container (``x.gif``
    would fail in ffmpeg after the whole job, or quietly be something else)."""
    suffix = Path(out).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise DuskError(
            None,
            "bad_request",
            f"--video {out}: the video is H.264, so name it "
            + ", ".join(VIDEO_SUFFIXES[:-1])
            + f" or {VIDEO_SUFFIXES[-1]}"
            + (f" (not {suffix})" if suffix else ""),
        )
