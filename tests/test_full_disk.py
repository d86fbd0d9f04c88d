"""A coordinator whose data folder (a small tmpfs: its SQLite database,
objects and spool) fills up under a farm, then has room again.

While the disk is full, writes are refused with the API's named error
(`507 insufficient_storage`, the JSON error body), reads go on, and
nothing acknowledged before is lost: a finished job's frame is still
served, the queued job is still queued with no task failed. Once the
ballast is removed the coordinator carries on by itself (no restart): the
worker's refused requests succeed on a later try and the job ends with
frames byte-identical to `dusk-render animate`, each tile accepted once.

Needs root (to mount the tmpfs); skips otherwise.
"""

from __future__ import annotations

import hashlib
import io
import os
import random
import re
import signal
import sqlite3
from collections.abc import Iterator
from pathlib import Path

import pytest
import requests
from farm import (
    ROOT,
    Coordinator,
    Worker,
    animate_locally,
    dusk,
    files,
    lease_as,
    submit,
    upload_tile,
    wait_until,
)
from fulldisk import NOT_ROOT, Tmpfs, can_mount
from PIL import Image


@pytest.fixture(autouse=True)
def root() -> None:
    """Mounting needs root: without it the test is skipped when run by
    hand, and fails under `make test` (DUSK_REQUIRE_SERVICES=1), as the
    other services' tests do, so CI can never pass without running it."""
    if can_mount():
        return
    if os.environ.get("DUSK_REQUIRE_SERVICES") == "1":
        pytest.fail(f"{NOT_ROOT} (DUSK_REQUIRE_SERVICES=1)", pytrace=False)
    pytest.skip(NOT_ROOT)


KEYFRAMES = ROOT / "scenes" / "keyframes.json"
SIZE = "64x64"
FRAMES = "0-19x5"
JOB = ("--size", SIZE, "--tile", "32")
TASKS = 4 * 4
# Room for the database, a few jobs' tiles and frames, not much more.
TMPFS_BYTES = 16 << 20


def metric(coordinator: Coordinator, name: str) -> int:
    text = coordinator.get("/metrics").text
    found = re.search(rf"^{re.escape(name)} (\d+)$", text, re.M)
    assert found, f"no {name} in /metrics:\n{text}"
    return int(found.group(1))


def acceptances(data: Path, job: int) -> list[tuple[int, int]]:
    """(task, epoch) of each acceptance record of the job."""
    db = sqlite3.connect(f"file:{data / 'dusk.sqlite'}?mode=ro", uri=True)
    try:
        return db.execute(
            "SELECT task_id, epoch FROM acceptances WHERE job_id = ? ORDER BY task_id",
            (job,),
        ).fetchall()
    finally:
        db.close()


@pytest.fixture
def disk(tmp_path: Path) -> Iterator[Tmpfs]:
    tmpfs = Tmpfs(tmp_path / "data", TMPFS_BYTES)
    try:
        tmpfs.mount()
    except Exception as e:  # noqa: BLE001 - any refusal means: cannot test here
        pytest.skip(f"cannot mount a tmpfs here: {e}")
    try:
        yield tmpfs
    finally:
        tmpfs.unmount()


def test_a_full_data_disk_refuses_writes_loses_nothing_and_recovers(
    disk: Tmpfs, tmp_path: Path
) -> None:
    # Its log off the disk that fills.
    log = tmp_path / "coordinator.log"
    # Short leases: the lease held by hand lapses soon.
    coordinator = Coordinator(
        disk.folder, args=["--lease-seconds", "3"], log_file=log
    ).start()
    workers: list[Worker] = []
    try:
        # Acknowledged before the disk fills: a finished job, and a job
        # queued with no worker yet.
        workers.append(Worker(coordinator, "w0", folder=tmp_path).start())
        done = submit(coordinator, str(KEYFRAMES), "--frames", "0", *JOB, "--wait")
        workers[0].kill(signal.SIGTERM)
        frame = coordinator.get(f"/v1/jobs/{done}/frames/0")
        assert frame.status_code == 200
        queued = submit(coordinator, str(KEYFRAMES), "--frames", FRAMES, *JOB)
        # A lease taken by hand, whose tile comes once the disk is full (of
        # the workers' build, which the job is then bound to).
        build = re.search(r'build="([^"]+)"', workers[0].log.read_text())
        assert build, "no build in the worker's log"
        held = lease_as(coordinator, "by-hand", build.group(1))

        ballast = disk.fill()
        assert ballast > TMPFS_BYTES // 2, ballast
        # The sampler sees it within its period.
        wait_until(
            "the sampler to see the full disk",
            lambda: metric(coordinator, "dusk_data_free_bytes") == 0,
            timeout=15,
            poll=0.5,
        )
        assert metric(coordinator, "dusk_data_bytes") >= ballast

        # A write is refused by name; nothing of it is left.
        mesh = b"# padding " + b"x" * 65536 + b"\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
        sha = hashlib.sha256(mesh).hexdigest()
        refused = requests.put(
            f"{coordinator.url}/v1/assets/{sha}",
            data=mesh,
            headers=coordinator.auth("client"),
            timeout=30,
        )
        assert refused.status_code == 507, refused.text
        error = refused.json()["error"]
        assert error["code"] == "insufficient_storage", error
        assert "disk is full" in error["message"], error
        assert not list((disk.folder / "spool").glob("*")), "a partial spool file"
        # So is a tile, whole and under a live lease: the objects are full.
        _, _, w, h = held["rect"]
        png = io.BytesIO()
        Image.new("RGB", (w, h)).save(png, "PNG")
        tile = upload_tile(coordinator, held, png.getvalue())
        assert tile.status_code == 507, tile.text
        assert tile.json()["error"]["code"] == "insufficient_storage"
        assert "objects: data folder: the disk is full" in tile.text, tile.text

        # A worker meets the full disk (its lease or its tile) and backs
        # off; the coordinator keeps serving what it acknowledged.
        worker = Worker(coordinator, "w1", folder=tmp_path).start()
        workers.append(worker)
        wait_until(
            "the worker to be refused for the full disk",
            lambda: worker.log.exists()
            and "507 insufficient_storage" in worker.log.read_text(),
            timeout=30,
            poll=0.2,
        )
        again = coordinator.get(f"/v1/jobs/{done}/frames/0")
        assert again.status_code == 200 and again.content == frame.content
        status = coordinator.job(queued)
        assert status["state"] in ("queued", "running"), status
        assert metric(coordinator, 'dusk_tasks{state="failed"}') == 0
        assert coordinator.running, "the coordinator died of a full disk"

        # Room again: no restart, the job finishes.
        disk.free()
        wait_until(
            "the job to finish once there is room",
            lambda: coordinator.job(queued)["state"] == "done",
            timeout=90,
            poll=0.2,
        )
        wait_until(
            "the sampler to see the room",
            lambda: metric(coordinator, "dusk_data_free_bytes") > TMPFS_BYTES // 2,
            timeout=15,
            poll=0.5,
        )

        out = tmp_path / "farm_frames"
        dusk(coordinator, "fetch", str(queued), "--out", str(out), "--quiet")
        animate_locally(KEYFRAMES, tmp_path / "local", FRAMES, SIZE)
        local, remote = files(tmp_path / "local"), files(out)
        assert len(local) == 4 and remote == local, "frames differ from a local render"
        rows = acceptances(disk.folder, queued)
        assert len(rows) == TASKS and len({t for t, _ in rows}) == TASKS, rows
        log = worker.log.read_text()
        assert "task failed" not in log, log
        # The refused tile's lease lapsed: the task was rendered again, by
        # the worker, and no attempt of the job counts as a failure.
        outcomes = [
            (a["worker"], a["outcome"])
            for n in (0, 5, 10, 15)
            for t in coordinator.get(f"/v1/jobs/{queued}/frames/{n}/attempts").json()[
                "tasks"
            ]
            for a in t["attempts"]
        ]
        assert ("by-hand", "lapsed") in outcomes, outcomes
        assert all(o != "failed" for _, o in outcomes), outcomes
        assert metric(coordinator, 'dusk_tasks{state="failed"}') == 0
        faults = [
            line
            for line in coordinator.log.read_text().splitlines()
            if 'code="internal"' in line
        ]
        assert not faults, "a full disk answered as a fault:\n" + "\n".join(faults)
    finally:
        for w in workers:
            w.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)


def test_a_frame_whose_write_meets_a_full_disk_is_written_once_there_is_room(
    disk: Tmpfs, tmp_path: Path
) -> None:
    coordinator = Coordinator(disk.folder, log_file=tmp_path / "coordinator.log")
    coordinator.start()
    try:
        job = submit(coordinator, str(KEYFRAMES), "--frames", "0", *JOB)
        leases = [lease_as(coordinator, f"hand{i}") for i in range(4)]
        # Noise: tiles of a page each (they fit), a frame of three (not).
        rng = random.Random(7)
        tiles = {}
        for lease in leases:
            _, _, w, h = lease["rect"]
            image = Image.frombytes("RGB", (w, h), rng.randbytes(w * h * 3))
            png = io.BytesIO()
            image.save(png, "PNG")
            tiles[lease["task"]] = (lease["rect"], image)
            if lease is not leases[-1]:
                assert upload_tile(coordinator, lease, png.getvalue()).ok
        # Room for the last tile and its record, a page at a time, and no
        # more: the frame's write then meets the full disk.
        disk.fill()
        for _ in range(64):
            last = upload_tile(coordinator, leases[-1], png.getvalue())
            if last.status_code != 507:
                break
            disk.give_back(4096)
        assert last.status_code == 200, last.text
        assert last.json()["frame_done"] is True
        wait_until(
            "the frame's write to meet the full disk",
            lambda: "writing the frame" in coordinator.log.read_text(),
            timeout=10,
        )
        # Not written, nor lost: its tiles wait, the job is not failed.
        assert coordinator.get(f"/v1/jobs/{job}/frames/0").status_code == 409
        assert coordinator.job(job)["state"] == "running"
        assert list((disk.folder / "jobs" / str(job) / "tiles").rglob("*.png"))

        disk.free()
        wait_until(
            "the frame to be written once there is room",
            lambda: coordinator.job(job)["state"] == "done",
            timeout=10,
            poll=0.2,
        )
        frame = coordinator.get(f"/v1/jobs/{job}/frames/0")
        assert frame.status_code == 200
        written = Image.open(io.BytesIO(frame.content)).convert("RGB")
        for (x, y, w, h), image in tiles.values():
            assert written.crop((x, y, x + w, y + h)).tobytes() == image.tobytes()
        assert "trying again" in coordinator.log.read_text()
    finally:
        coordinator.kill(signal.SIGTERM)
