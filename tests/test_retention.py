"""Finished jobs are removed after `--retain-days`, or by hand.

A job rendered to the end, on a coordinator restarted with a retention
shorter than the time since it ended, is gone within a sweep, its frames
with it, while a job still queued stays. `dusk delete --older-than DAYS`
does the same by hand, and leaves jobs that ended more recently.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from farm import ROOT, Coordinator, Worker, dusk, submit, wait_until


@pytest.fixture
def coordinator(tmp_path: Path) -> Iterator[Coordinator]:
    c = Coordinator(tmp_path / "farm").start()
    yield c
    c.kill(signal.SIGTERM)


def rendered_job(c: Coordinator) -> int:
    job = submit(c, str(ROOT / "scenes" / "minimal.json"), "--size", "16x16")
    worker = Worker(c, "render-1").start()
    try:
        wait_until("the job done", lambda: c.job(job)["state"] == "done", timeout=120)
    finally:
        worker.kill(signal.SIGTERM)
    return job


def frames_of(c: Coordinator, job: int) -> list[Path]:
    return list((c.data / "jobs" / str(job)).rglob("*.png"))


def test_retention_removes_finished_jobs_and_keeps_waiting_ones(
    coordinator: Coordinator,
) -> None:
    done = rendered_job(coordinator)
    assert frames_of(coordinator, done)
    waiting = submit(coordinator, str(ROOT / "scenes" / "minimal.json"))
    time.sleep(1.0)
    coordinator.kill(signal.SIGTERM)
    # 0.5 s: the finished job ended longer ago than that.
    coordinator.args = ["--retain-days", str(0.5 / 86400)]
    coordinator.start()
    wait_until(
        "the finished job removed, its frames with it",
        lambda: coordinator.get(f"/v1/jobs/{done}").status_code == 404
        and not frames_of(coordinator, done),
        timeout=20,
    )
    assert coordinator.job(waiting)["state"] == "queued"
    assert "ended over --retain-days ago" in coordinator.log.read_text()


def test_delete_older_than_removes_only_jobs_that_ended_before(
    coordinator: Coordinator,
) -> None:
    done = rendered_job(coordinator)
    out = dusk(coordinator, "delete", "--older-than", "1").stdout
    assert "0 jobs deleted" in out
    assert coordinator.get(f"/v1/jobs/{done}").status_code == 200
    time.sleep(0.5)
    out = dusk(coordinator, "delete", "--older-than", str(0.2 / 86400)).stdout
    assert f"job {done} deleted" in out and "1 job deleted" in out
    assert coordinator.get(f"/v1/jobs/{done}").status_code == 404
