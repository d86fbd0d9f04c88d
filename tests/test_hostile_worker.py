"""Hostile worker requests through real HTTP.

A PNG whose ICC profile inflates to far more than the tile (a
decompression bomb in an ancillary chunk), four at a time, leaves the
coordinator's peak memory far below what inflating them would take; palette
PNGs and bad CRCs are refused with `bad_tile`; an upload under a stale
lease is refused before a byte of it is decoded; and a worker name that
would break `/metrics` (or any listing) is refused at the door.
"""

from __future__ import annotations

import io
import signal
import struct
import zlib
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import requests
from farm import ROOT, Coordinator, dusk, lease_as
from farm import upload_tile as upload
from PIL import Image

#: What each bomb's profile inflates to.
INFLATED = 256 << 20
#: The coordinator's peak resident memory must stay under this (the
#: issue asked for 300 MB; it peaks near 15 MiB, and the build before the
#: chunk check reached 81 MiB with these four, taking them as tiles).
PEAK_LIMIT = 64 << 20


@pytest.fixture
def coordinator(tmp_path: Path) -> Iterator[Coordinator]:
    c = Coordinator(tmp_path / "farm").start()
    yield c
    c.kill(signal.SIGTERM)


def chunk(kind: bytes, data: bytes) -> bytes:
    return (
        struct.pack(">I", len(data))
        + kind
        + data
        + struct.pack(">I", zlib.crc32(kind + data))
    )


def png(mode: str = "RGB", size: int = 16) -> bytes:
    buffer = io.BytesIO()
    Image.new(mode, (size, size)).save(buffer, format="PNG")
    return buffer.getvalue()


def bomb() -> bytes:
    """A valid 16×16 RGB PNG with an iCCP chunk whose zlib stream
    inflates to INFLATED zero bytes (about 250 KB on the wire)."""
    stream = zlib.compressobj(9)
    block = bytes(1 << 20)
    profile = b"".join(stream.compress(block) for _ in range(INFLATED >> 20))
    profile += stream.flush()
    good = png()
    after_header = 8 + 12 + 13
    icc = chunk(b"iCCP", b"bomb\x00\x00" + profile)
    return good[:after_header] + icc + good[after_header:]


def peak_rss(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    raise AssertionError("no VmHWM in /proc/PID/status")


def leases(coordinator: Coordinator, n: int) -> list[dict]:
    dusk(
        coordinator,
        "submit",
        str(ROOT / "scenes" / "keyframes.json"),
        "--frames",
        "0",
        "--size",
        "64x64",
        "--tile",
        "16",
    )
    return [lease_as(coordinator, f"hostile-{i}") for i in range(n)]


def test_four_png_bombs_at_once_leave_memory_alone(coordinator: Coordinator) -> None:
    held = leases(coordinator, 4)
    payload = bomb()
    assert len(payload) < 1 << 20
    with ThreadPoolExecutor(4) as pool:
        answers = list(pool.map(lambda l: upload(coordinator, l, payload), held))
    for r in answers:
        assert r.status_code == 400, r.text
        error = r.json()["error"]
        assert error["code"] == "bad_tile" and "iCCP" in error["message"], error
    assert coordinator.proc is not None
    peak = peak_rss(coordinator.proc.pid)
    assert peak < PEAK_LIMIT, f"peak RSS {peak >> 20} MiB after four bombs"
    # The leases are still live: a good tile is taken after all that.
    assert upload(coordinator, held[0], png()).status_code == 200


def test_palettes_bad_crcs_and_stale_leases_are_refused(
    coordinator: Coordinator,
) -> None:
    (lease,) = leases(coordinator, 1)
    r = upload(coordinator, lease, png("P"))
    assert r.status_code == 400 and "palette" in r.json()["error"]["message"], r.text
    broken = bytearray(png())
    broken[8 + 25 + 8] ^= 0xFF  # the first IDAT's first byte
    r = upload(coordinator, lease, bytes(broken))
    assert r.status_code == 400 and "CRC" in r.json()["error"]["message"], r.text
    # Under a stale epoch nothing is decoded.
    r = upload(
        coordinator, lease, b"\x89PNG\r\n\x1a\nnot a tile", epoch=lease["epoch"] + 1
    )
    assert r.status_code == 409 and r.json()["error"]["code"] == "stale_lease", r.text


def test_a_worker_name_that_would_break_a_line_is_refused(
    coordinator: Coordinator,
) -> None:
    bad = [("x\ny", "b"), ("a b", "b"), ('q"', "b"), ("", "b"), ("x" * 129, "b")]
    for name, build in bad + [("w", ""), ("w", "b\x1b[31m")]:
        r = requests.post(
            f"{coordinator.url}/v1/lease",
            json={"worker": name, "build": build},
            headers=coordinator.auth("worker"),
            timeout=10,
        )
        assert r.status_code == 400, (name, build, r.text)
        assert r.json()["error"]["code"] == "bad_request"
    (lease,) = leases(coordinator, 1)
    assert upload(coordinator, lease, png()).status_code == 200
    text = requests.get(
        f"{coordinator.url}/metrics", headers=coordinator.auth("worker"), timeout=10
    ).text
    assert 'dusk_worker_tiles_total{worker="hostile-0"} 1' in text, text
    for line in text.splitlines():
        if not line.startswith("#"):
            series, value = line.rsplit(" ", 1)
            assert series.startswith("dusk_"), line
            float(value)


def test_a_task_that_does_not_exist_is_404_not_409(coordinator: Coordinator) -> None:
    worker = coordinator.auth("worker")
    for route, body in [
        ("heartbeat", {"epoch": 1}),
        ("release", {"epoch": 1}),
        ("fail", {"epoch": 1, "worker": "w", "message": "m"}),
    ]:
        r = requests.post(
            f"{coordinator.url}/v1/tasks/99999/{route}",
            json=body,
            headers=worker,
            timeout=10,
        )
        assert r.status_code == 404, (route, r.text)
        assert r.json()["error"]["code"] == "not_found", (route, r.text)


def test_trailing_bytes_after_the_json_are_refused(coordinator: Coordinator) -> None:
    r = requests.post(
        f"{coordinator.url}/v1/lease",
        data=b'{"worker": "w", "build": "b"} trailing',
        headers={**coordinator.auth("worker"), "Content-Type": "application/json"},
        timeout=10,
    )
    assert r.status_code == 400 and "after the JSON value" in r.text, r.text


def test_a_method_a_route_does_not_take_gets_the_json_error(
    coordinator: Coordinator,
) -> None:
    r = requests.delete(
        f"{coordinator.url}/v1/lease", headers=coordinator.auth("worker"), timeout=10
    )
    assert r.status_code == 405, r.text
    assert r.json()["error"]["code"] == "method_not_allowed", r.text
