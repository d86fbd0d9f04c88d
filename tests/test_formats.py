"""Output formats end to end: an EXR job's frames, assembled from tiles,
are byte-identical to `dusk-render --hdr` (render and animate) of those
frames, and a PNG16 job's to `dusk-render animate --format png16`; `dusk
fetch --frames` writes only those frames (as NNNN.exr for EXR); an EXR or
PNG16 job is never leased to a worker older than formats (one that sends
no `formats` feature), whose presence the job's warning explains; an
unknown format is a 400; and a finished frame's thumbnail is the frame as
the PNG output tone-maps it, box-filtered, made once and kept.
"""

from __future__ import annotations

import io
import signal
import subprocess
from pathlib import Path

import numpy as np
import requests
from PIL import Image

from farm import BIN, ROOT, Coordinator, Worker, dusk, submit

KEYFRAMES = ROOT / "scenes" / "keyframes.json"
SIZE = "48x32"
TILE = "16"  # 6 tiles a frame


def render(*args: str) -> None:
    subprocess.run(
        [str(BIN / "dusk-render"), *args, "--size", SIZE, "--quiet"],
        check=True,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
    )


def named(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_farm_frames_match_local_renders_in_every_format(tmp_path: Path) -> None:
    coordinator = Coordinator(tmp_path / "farm").start()
    workers: list[Worker] = []
    try:
        exr = submit(
            coordinator,
            *(str(KEYFRAMES), "--frames", "0-4x2", "--size", SIZE, "--tile", TILE),
            *("--format", "exr"),
        )
        deep = submit(
            coordinator,
            *(str(KEYFRAMES), "--frames", "1,3", "--size", SIZE, "--tile", "24"),
            *("--format", "png16"),
        )
        assert coordinator.job(exr)["format"] == "exr"
        assert coordinator.job(exr)["requires"] == []

        # A worker older than formats (no `formats` feature) is given
        # neither job, and the job says why.
        old = requests.post(
            f"{coordinator.url}/v1/lease",
            json={"worker": "old-1", "build": "dusk-renderer 0.0.0+old"},
            headers=coordinator.auth("worker"),
            timeout=30,
        )
        assert old.status_code == 204, old.text
        assert "older than output formats" in coordinator.job(exr)["warning"]

        # An unknown format is refused with a clear 400.
        refused = requests.post(
            f"{coordinator.url}/v1/jobs",
            json={"scene": {"root": {}}, "format": "tiff"},
            headers=coordinator.auth("client"),
            timeout=30,
        )
        assert refused.status_code == 400
        assert refused.json()["error"] == {
            "code": "bad_request",
            "message": 'format: unknown format "tiff": expected png, png16 or exr',
        }

        workers = [Worker(coordinator, f"w{i}").start() for i in range(2)]
        for job in (exr, deep):
            dusk(coordinator, "wait", str(job), "-q")

        # The farm's frames, byte for byte against local renders.
        local = tmp_path / "local"
        render(
            "animate",
            *(str(KEYFRAMES), "--frames", "0-4x2"),
            *("--out", str(local / "%04d.png"), "--hdr", str(local / "%04d.exr")),
        )
        render(
            "animate",
            *(str(KEYFRAMES), "--frames", "1,3", "--format", "png16"),
            *("--out", str(tmp_path / "local16" / "%04d.png")),
        )
        farm_exr = tmp_path / "farm-exr"
        dusk(coordinator, "fetch", str(exr), "--out", str(farm_exr), "--frames", "0,4")
        assert named(farm_exr) == {
            name: (local / name).read_bytes() for name in ("0000.exr", "0004.exr")
        }
        farm16 = tmp_path / "farm-16"
        dusk(coordinator, "fetch", str(deep), "--out", str(farm16), "-q")
        assert named(farm16) == named(tmp_path / "local16")
        header = (farm16 / "0001.png").read_bytes()[:26]
        assert header[24:26] == bytes([16, 2]), "IHDR: 16-bit RGB"

        # `dusk-render --hdr` at the frame's time is the same EXR.
        frame2 = coordinator.job(exr)["frames"][1]
        assert frame2["frame"] == 2 and frame2["done"]
        still = tmp_path / "still"
        still.mkdir()
        render(
            *(str(KEYFRAMES), "--time", repr(frame2["time"])),
            *("-o", str(still / "a.png"), "--hdr", str(still / "a.exr")),
        )
        frame = coordinator.get(f"/v1/jobs/{exr}/frames/2")
        assert frame.headers["content-type"] == "image/x-exr"
        assert frame.content == (still / "a.exr").read_bytes()

        # The thumbnail of a finished EXR frame: its PNG output (the same
        # tone curve), each 2×2 block averaged; stored once, then served.
        thumb = tmp_path / "thumb.png"
        dusk(coordinator, "thumbnail", str(exr), "2", "-o", str(thumb), "--size", "24")
        got = np.asarray(Image.open(thumb).convert("RGB"), dtype=np.int64)
        full = np.asarray(Image.open(still / "a.png").convert("RGB"), dtype=np.int64)
        blocks = full.reshape(16, 2, 24, 2, 3).sum(axis=(1, 3))
        assert got.shape == (16, 24, 3)
        assert (got == (blocks + 2) // 4).all()
        thumbnails = coordinator.data / "jobs" / str(exr) / "thumbnails"
        stored = [p.relative_to(thumbnails) for p in thumbnails.rglob("*.png")]
        assert stored == [Path("0002/24.png")]
        again = coordinator.get(f"/v1/jobs/{exr}/frames/2/thumbnail?size=24")
        assert again.headers["content-type"] == "image/png"
        assert again.content == thumb.read_bytes()
        default = coordinator.get(f"/v1/jobs/{exr}/frames/2/thumbnail")
        assert Image.open(io.BytesIO(default.content)).size == (48, 32)  # never larger
        too_big = coordinator.get(f"/v1/jobs/{exr}/frames/2/thumbnail?size=4096")
        assert too_big.status_code == 400
        assert "16 to 1024" in too_big.json()["error"]["message"]
    finally:
        for w in workers:
            w.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)
