"""Large asset uploads are streamed to disk, not held in memory.

Four 48 MiB OBJ uploads at once (a small mesh padded with comments, so the
body's size is what is tested, not the mesh's) leave the coordinator's
peak resident memory far below one body's size: each is spooled to disk
while it is hashed, read back through the renderer's OBJ loader, and
moved into place. (The build before read each body whole: four would
have held 192 MiB at least.) A body over the limit is refused `413` and a
misnamed one `400 bad_asset`, and neither leaves anything behind.
"""

from __future__ import annotations

import hashlib
import signal
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import requests
from farm import Coordinator

#: Each upload's size, and the coordinator's peak RSS must stay under
#: this (it holds about 20 MiB idle).
SIZE = 48 << 20
PEAK_LIMIT = 96 << 20


def padded_obj(size: int, seed: int) -> bytes:
    """A one-triangle OBJ of `size` bytes, mostly comment lines."""
    mesh = f"# upload {seed}\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".encode()
    line = b"# " + b"x" * 1021 + b"\n"
    return mesh + line * ((size - len(mesh)) // len(line))


def peak_rss(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    raise AssertionError("no VmHWM in /proc/PID/status")


@pytest.fixture
def coordinator(tmp_path: Path) -> Iterator[Coordinator]:
    c = Coordinator(
        tmp_path / "farm", args=["--max-asset-bytes", str(64 << 20)]
    ).start()
    yield c
    c.kill(signal.SIGTERM)


def put(c: Coordinator, name: str, body: bytes) -> requests.Response:
    return requests.put(
        f"{c.url}/v1/assets/{name}",
        data=body,
        headers=c.auth("client"),
        timeout=300,
    )


def test_four_large_uploads_at_once_stay_out_of_memory(
    coordinator: Coordinator,
) -> None:
    assert coordinator.proc is not None
    bodies = [padded_obj(SIZE, i) for i in range(4)]
    names = [hashlib.sha256(b).hexdigest() for b in bodies]
    with ThreadPoolExecutor(4) as pool:
        answers = list(pool.map(lambda nb: put(coordinator, *nb), zip(names, bodies)))
    assert [a.status_code for a in answers] == [201] * 4, [a.text for a in answers]
    peak = peak_rss(coordinator.proc.pid)
    assert peak < PEAK_LIMIT, f"peak RSS {peak >> 20} MiB"
    stored = coordinator.data / "assets"
    for name, body in zip(names, bodies):
        assert (stored / name).read_bytes() == body
    assert not list((coordinator.data / "spool").glob("*")), "spool emptied"
    print(f"four {SIZE >> 20} MiB uploads at once: peak RSS {peak >> 20} MiB")


def test_oversized_and_misnamed_uploads_leave_nothing(
    coordinator: Coordinator,
) -> None:
    big = padded_obj(65 << 20, 0)
    r = put(coordinator, hashlib.sha256(big).hexdigest(), big)
    assert r.status_code == 413, r.text
    body = padded_obj(1 << 20, 1)
    r = put(coordinator, "0" * 64, body)
    assert r.status_code == 400 and r.json()["error"]["code"] == "bad_asset", r.text
    assert "hashes to" in r.json()["error"]["message"]
    assert not list((coordinator.data / "spool").glob("*"))
    assert not (coordinator.data / "assets").exists() or not list(
        (coordinator.data / "assets").iterdir()
    )
