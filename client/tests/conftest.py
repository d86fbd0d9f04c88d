"""Shared fixtures: a fake coordinator (``responses``), a scene on disk, job JSON."""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any, cast

import pytest
import responses

import dusk

URL = "http://coord.test"
REPO = Path(__file__).resolve().parents[2]
TOKEN = "client-secret"


@pytest.fixture
def mock() -> Iterator[responses.RequestsMock]:
    """A fake coordinator at URL; every request must be one registered."""
    with responses.RequestsMock(assert_all_requests_are_fired=False) as rsps:
        yield rsps


@pytest.fixture
def client() -> dusk.Client:
    """A client that retries at once (no backoff), so retry tests are fast."""
    return dusk.Client(URL, TOKEN, backoff=0)


MESH_A = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
MESH_B = b"v 0 0 0\nv 0 0 1\nv 0 1 0\nf 1 2 3\n"


def scene_with_meshes() -> dict[str, Any]:
    """Two meshes, one used twice, one under a keyframe node."""
    return {
        "materials": {"clay": {"kd": [0.8, 0.4, 0.2]}},
        "root": {
            "children": [
                {"type": "sphere"},
                {
                    "name": "group",
                    "children": [
                        {"type": "mesh", "mesh": "assets/a.obj", "mat": "clay"},
                        {"type": "mesh", "mesh": "assets/b.obj", "smooth": True},
                    ],
                },
                {
                    "type": "keyframe",
                    "t0": 1,
                    "t1": 2,
                    "children": [{"type": "mesh", "mesh": "assets/a.obj"}],
                },
            ]
        },
        "lights": [{"pos": [5, 5, 5]}],
    }


@pytest.fixture
def scene_file(tmp_path: Path) -> Path:
    """scene.json with assets/a.obj and assets/b.obj beside it."""
    folder = tmp_path / "project"
    (folder / "assets").mkdir(parents=True)
    (folder / "assets" / "a.obj").write_bytes(MESH_A)
    (folder / "assets" / "b.obj").write_bytes(MESH_B)
    path = folder / "scene.json"
    path.write_text(json.dumps(scene_with_meshes()))
    return path


def job_json(job_id: int = 7, **fields: Any) -> dict[str, Any]:
    """A job as GET /v1/jobs/{id} returns it (API.md's example), with changes."""
    job: dict[str, Any] = {
        "id": job_id,
        "name": "scene",
        "priority": 0,
        "state": "running",
        "error": None,
        "build": "dusk-renderer 0.1.0+3fa2c1d09e7b",
        "created": 1765760000.5,
        "width": 256,
        "height": 256,
        "split": {"tile": 128},
        "frames_total": 3,
        "frames_done": 1,
        "tasks": {"queued": 6, "leased": 2, "done": 4, "failed": 0},
        "tiles_per_second": 4.2,
        "eta_seconds": 15.0,
        "frames": [
            {
                "frame": 0,
                "time": 16.5,
                "done": True,
                "wall_seconds": 1.9,
                "cpu_seconds": 3.7,
                "rmse": 0.0041,
                "url": f"/v1/jobs/{job_id}/frames/0",
            },
            {
                "frame": 1,
                "time": 16.6,
                "done": False,
                "wall_seconds": None,
                "cpu_seconds": None,
                "rmse": None,
                "url": f"/v1/jobs/{job_id}/frames/1",
            },
            {
                "frame": 2,
                "time": 16.7,
                "done": False,
                "wall_seconds": None,
                "cpu_seconds": None,
                "rmse": None,
                "url": f"/v1/jobs/{job_id}/frames/2",
            },
        ],
    }
    job.update(fields)
    return job


def error_body(code: str, message: str) -> dict[str, Any]:
    return {"error": {"code": code, "message": message}}


def posted(call: Any) -> dict[str, Any]:
    """The JSON body of a recorded request."""
    body = call.request.body
    assert isinstance(body, (bytes, str)), body
    return cast(dict[str, Any], json.loads(body))


def png_bytes(width: int, height: int, rgb: tuple[int, int, int]) -> bytes:
    """A real PNG of one colour (8-bit RGB), written with zlib and struct."""

    def chunk(tag: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(tag + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)

    row = b"\x00" + bytes(rgb) * width
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(row * height))
        + chunk(b"IEND", b"")
    )


def renderer_binary() -> Path | None:
    """The renderer built in this checkout (release first), if any."""
    for build in ("release", "debug"):
        binary = REPO / "target" / build / "dusk-render"
        if binary.is_file():
            return binary
    return None


@pytest.fixture
def fake_coordinator_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """The test talks to the fake coordinator, whatever the real environment says."""
    for name in ("DUSK_COORDINATOR", "DUSK_DATA", "DUSK_TOKEN"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("DUSK_COORDINATOR", URL)
    monkeypatch.setenv("DUSK_TOKEN", TOKEN)
