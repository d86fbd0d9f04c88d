"""Worker pools end to end: a job that requires tags goes only to workers
that have them all, says at once in `dusk status` which tags no worker
has, and is rendered byte-identical to a local render once such a worker
joins; a job without requirements goes to any worker.
"""

from __future__ import annotations

import signal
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
JOB = ("--frames", "0-9x3", "--size", "48x32", "--tile", "24")


def test_a_job_goes_only_to_workers_with_the_tags_it_requires(tmp_path: Path) -> None:
    coordinator = Coordinator(tmp_path / "farm").start()
    plain = Worker(coordinator, "plain").start()
    fast = Worker(coordinator, "fast", args=["--tags", "fast"]).start()
    big = Worker(coordinator, "big", args=["--tags", "big-memory,fast"])
    try:
        job = submit(coordinator, str(KEYFRAMES), *JOB, "--requires", "big-memory,fast")

        def warned() -> str | None:
            out = dusk(coordinator, "status", str(job)).stdout
            return out if "lack big-memory" in out else None

        status = wait_until("the job to say no worker has its tags", warned, timeout=60)
        assert "requires big-memory, fast" in status
        assert coordinator.job(job)["tasks"]["done"] == 0, "no untagged worker took one"

        # Any worker takes a job without requirements.
        anyone = submit(coordinator, str(KEYFRAMES), *JOB, "--wait")
        assert coordinator.job(anyone)["state"] == "done"
        assert coordinator.job(job)["tasks"]["done"] == 0

        big.start()
        wait_until(
            "the tagged worker to render the job",
            lambda: coordinator.job(job)["state"] == "done",
            timeout=300,
        )
        dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / "farm_frames"))
        animate_locally(KEYFRAMES, tmp_path / "local", "0-9x3", "48x32")
        assert files(tmp_path / "farm_frames") == files(tmp_path / "local")
        log = big.log.read_text()
        assert log.count("tile uploaded") == coordinator.job(job)["tasks"]["done"]
    finally:
        for w in (plain, fast, big):
            w.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)
