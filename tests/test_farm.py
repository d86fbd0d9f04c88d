"""The render farm end to end: a real coordinator, real workers and the
Python client on loopback ports. Distributed frames must be byte-identical
to `dusk-render` of the same scene, however they were tiled and whoever
rendered them, and must survive killed workers and a killed coordinator.
"""

from __future__ import annotations

import re
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from farm import (
    ROOT,
    Coordinator,
    Worker,
    animate_locally,
    dusk,
    files,
    free_port,
    render_still,
    submit,
    wait_until,
)

KEYFRAMES = ROOT / "scenes" / "keyframes.json"
# Frames of about a second each, so that a kill lands mid-task.
SLOW_FRAMES = ("--frames", "0-19x4", "--size", "160x160", "--aa", "5")


@pytest.fixture
def farm(tmp_path: Path) -> Iterator[tuple[Coordinator, list[Worker]]]:
    """A coordinator and three single-threaded workers."""
    coordinator = Coordinator(tmp_path / "farm").start()
    workers = [Worker(coordinator, f"w{i}").start() for i in range(3)]
    yield coordinator, workers
    for w in workers:
        w.kill(signal.SIGTERM)
    coordinator.kill(signal.SIGTERM)


def test_uneven_tiles_match_a_local_animation(farm, tmp_path: Path) -> None:
    coordinator, _ = farm
    job = submit(
        coordinator,
        str(KEYFRAMES),
        "--frames",
        "0-19x5",
        "--size",
        "48x40",
        "--tile",
        "20",
        "--name",
        "tiles",
        "--wait",
    )
    dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / "farm_frames"))
    animate_locally(KEYFRAMES, tmp_path / "local", "0-19x5", "48x40")
    local, remote = files(tmp_path / "local"), files(tmp_path / "farm_frames")
    assert sorted(remote) == ["0000.png", "0005.png", "0010.png", "0015.png"]
    assert remote == local
    status = coordinator.job(job)
    assert status["state"] == "done"
    assert all(
        f["rmse"] is not None and f["wall_seconds"] > 0 for f in status["frames"]
    )


def test_frame_split_with_a_mesh_asset(farm, tmp_path: Path) -> None:
    coordinator, _ = farm
    scene = ROOT / "scenes" / "phong.json"
    job = submit(coordinator, str(scene), "--size", "40x32", "--wait")
    dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / "farm_frames"))
    render_still(scene, tmp_path / "local.png", "40x32")
    assert (tmp_path / "farm_frames" / "0000.png").read_bytes() == (
        tmp_path / "local.png"
    ).read_bytes()


def test_a_malformed_mesh_is_refused_at_submission_with_its_path(
    farm, tmp_path: Path
) -> None:
    coordinator, _ = farm
    (tmp_path / "assets").mkdir()
    (tmp_path / "assets" / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    scene = (ROOT / "scenes" / "phong.json").read_text()
    scene = re.sub(r'"assets/[a-z_]+\.obj"', '"assets/bad.obj"', scene)
    (tmp_path / "broken.json").write_text(scene)
    refused = dusk(
        coordinator,
        "submit",
        str(tmp_path / "broken.json"),
        "--size",
        "16x16",
        check=False,
    )
    assert refused.returncode != 0
    message = refused.stderr
    assert "'assets/bad.obj'" in message and ".mesh" in message, message
    assert (
        "not a mesh the renderer can load" in message and "out of bounds" in message
    ), message
    assert coordinator.get("/v1/jobs").json()["jobs"] == [], "nothing was queued"


def accepted_tasks(workers: list[Worker]) -> list[int]:
    """Task ids the workers' logs say the coordinator accepted."""
    found: list[int] = []
    for w in workers:
        text = w.log.read_text() if w.log.exists() else ""
        found += [int(t) for t in re.findall(r"tile uploaded task=(\d+)", text)]
    return found


def test_a_killed_worker_loses_nothing(tmp_path: Path) -> None:
    coordinator = Coordinator(tmp_path / "farm", args=["--lease-seconds", "2"]).start()
    workers = [Worker(coordinator, f"w{i}").start() for i in range(2)]
    try:
        job = submit(coordinator, str(KEYFRAMES), *SLOW_FRAMES)

        # Kill w0 right after it has taken its next task, so that it dies
        # holding a lease. (Waiting for any first frame instead raced: the
        # two workers finish their first frames together, and w0 could be
        # uploading, not rendering, when the kill came.)
        def w0_rendering() -> bool:
            uploads = len(accepted_tasks(workers[:1]))
            leased = coordinator.job(job)["tasks"]["leased"]
            return (
                uploads >= 1
                and leased == 2
                and len(accepted_tasks(workers[:1])) == uploads
            )

        wait_until("w0's first tile", lambda: accepted_tasks(workers[:1]))
        wait_until("w0 on its next task", w0_rendering)
        workers[0].kill(signal.SIGKILL)
        wait_until(
            "the job", lambda: coordinator.job(job)["state"] == "done", timeout=300
        )
        # The killed worker's lease lapsed and its task went back to the
        # queue (whichever sweep found it: the periodic one, or a lease
        # request's), and was rendered by the other worker.
        frames = [f["frame"] for f in coordinator.job(job)["frames"]]
        tries = [
            [(a["worker"], a["outcome"]) for a in t["attempts"]]
            for f in frames
            for t in coordinator.get(f"/v1/jobs/{job}/frames/{f}/attempts").json()[
                "tasks"
            ]
        ]
        lapsed = [t for t in tries if ("w0", "lapsed") in t]
        assert len(lapsed) == 1, tries
        assert lapsed[0][-1] == ("w1", "done"), lapsed
        dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / "farm_frames"))
    finally:
        for w in workers:
            w.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)
    animate_locally(KEYFRAMES, tmp_path / "local", "0-19x4", "160x160", "--aa", "5")
    assert files(tmp_path / "farm_frames") == files(tmp_path / "local")


def test_a_killed_coordinator_resumes_without_rendering_twice(tmp_path: Path) -> None:
    port = free_port()
    data = tmp_path / "farm"
    coordinator = Coordinator(data, port=port, args=["--lease-seconds", "3"]).start()
    workers = [Worker(coordinator, f"w{i}").start() for i in range(2)]
    try:
        job = submit(coordinator, str(KEYFRAMES), *SLOW_FRAMES, "--tile", "64")
        wait_until("some tiles", lambda: coordinator.job(job)["tasks"]["done"] >= 4)
        coordinator.kill(signal.SIGKILL)
        time.sleep(0.5)
        coordinator = Coordinator(
            data, port=port, args=["--lease-seconds", "3"]
        ).start()
        wait_until(
            "the job", lambda: coordinator.job(job)["state"] == "done", timeout=300
        )
        dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / "farm_frames"))
        status = coordinator.job(job)
    finally:
        for w in workers:
            w.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)
    animate_locally(KEYFRAMES, tmp_path / "local", "0-19x4", "160x160", "--aa", "5")
    assert files(tmp_path / "farm_frames") == files(tmp_path / "local")
    accepted = accepted_tasks(workers)
    total = status["tasks"]["done"]
    assert total == 5 * 3 * 3
    assert len(accepted) == total, "every task accepted exactly once"
    assert len(set(accepted)) == total


def test_adaptive_sampling_tiles_match_a_local_animation(farm, tmp_path: Path) -> None:
    """`--target-error` stops each pixel on its own samples: uneven tiles on
    three workers give the bytes `dusk-render animate` gives."""
    coordinator, _ = farm
    job = submit(
        coordinator,
        str(KEYFRAMES),
        "--frames",
        "0-19x10",
        "--size",
        "48x40",
        "--tile",
        "20",
        "--target-error",
        "0.02",
        "--name",
        "adaptive",
        "--wait",
    )
    dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / "farm_frames"))
    animate_locally(
        KEYFRAMES,
        tmp_path / "local",
        "0-19x10",
        "48x40",
        "--set",
        "render.targetError=0.02",
    )
    assert files(tmp_path / "farm_frames") == files(tmp_path / "local")
    assert all(f["rmse"] is not None for f in coordinator.job(job)["frames"])
