"""Pausing and resuming a job mid-render, end to end: once paused, the
farm hands out nothing more from the job while the tiles already leased
finish and are kept; resumed, it runs to the end with every tile rendered
once and frames byte-identical to a local render.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

from farm import (
    ROOT,
    Coordinator,
    Worker,
    animate_locally,
    dusk,
    files,
    submit,
    wait_until,
)

KEYFRAMES = ROOT / "scenes" / "keyframes.json"
FRAMES, SIZE = "0-3", "128x96"


def test_a_paused_job_hands_out_nothing_and_resumes_with_nothing_lost(
    tmp_path: Path,
) -> None:
    coordinator = Coordinator(tmp_path / "farm").start()
    worker = Worker(coordinator, "w1").start()
    try:
        job = submit(
            coordinator,
            str(KEYFRAMES),
            "--frames",
            FRAMES,
            "--size",
            SIZE,
            "--tile",
            "16",
        )
        # Pause while the worker holds a tile, so that tile must be kept.
        wait_until(
            "a few tiles done and one being rendered",
            lambda: (t := coordinator.job(job)["tasks"])["done"] >= 3
            and t["leased"] == 1,
            timeout=60,
            poll=0.01,
        )
        paused = dusk(coordinator, "pause", str(job)).stdout
        assert f"job {job} paused: nothing more is handed out" in paused, paused
        at_pause = coordinator.job(job)["tasks"]

        # The tile the worker holds finishes and is kept (well before its
        # 30 s lease could lapse); nothing follows.
        wait_until(
            "the leased tile to be accepted",
            lambda: coordinator.job(job)["tasks"]["leased"] == 0,
            timeout=10,
        )
        held = coordinator.job(job)
        time.sleep(2.0)
        still = coordinator.job(job)
        assert still["state"] == "paused"
        assert still["tasks"]["done"] == at_pause["done"] + at_pause["leased"]
        assert still["tasks"] == held["tasks"], "nothing leased while paused"
        assert (
            0
            < still["tasks"]["done"]
            < still["tasks"]["queued"] + still["tasks"]["done"]
        )
        assert (
            worker.proc is not None and worker.proc.poll() is None
        ), "the worker waits"
        refused = dusk(coordinator, "resume", str(job + 1000), check=False)
        assert refused.returncode != 0

        resumed = dusk(coordinator, "resume", str(job)).stdout
        assert f"job {job} running:" in resumed, resumed
        wait_until(
            "the resumed job to finish",
            lambda: coordinator.job(job)["state"] == "done",
            timeout=120,
        )
        again = dusk(coordinator, "pause", str(job), check=False)
        assert again.returncode != 0 and "only a queued or running job" in again.stderr

        dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / "farm_frames"))
        animate_locally(KEYFRAMES, tmp_path / "local", FRAMES, SIZE)
        assert files(tmp_path / "farm_frames") == files(tmp_path / "local")
        done = coordinator.job(job)["tasks"]["done"]
        assert worker.log.read_text().count("tile uploaded") == done, "each tile once"
    finally:
        worker.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)
