"""A frame's history and requeueing it, end to end: the attempts of a task
that fails on real workers, with their workers, errors and render logs
(`dusk log`); a done job's frames rendered again (`dusk requeue`) to the
same bytes, the old image served meanwhile; and `dusk status` into a closed
pipe ending quietly.
"""

from __future__ import annotations

import hashlib
import re
import signal
import subprocess
from pathlib import Path

from farm import (
    ROOT,
    Coordinator,
    Worker,
    client_command,
    dusk,
    files,
    submit,
    wait_until,
)

KEYFRAMES = ROOT / "scenes" / "keyframes.json"


def test_a_failed_tile_shows_every_attempt_with_its_log(tmp_path: Path) -> None:
    coordinator = Coordinator(tmp_path / "farm").start()
    workers = [Worker(coordinator, f"w{i}").start() for i in range(2)]
    try:
        # A malformed mesh stored by a coordinator from before meshes were
        # checked at upload (today's refuses it: test_farm.py): it fails on
        # every worker that tries it.
        broken = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"
        (tmp_path / "broken.obj").write_bytes(broken)
        (coordinator.data / "assets").mkdir(exist_ok=True)
        (coordinator.data / "assets" / hashlib.sha256(broken).hexdigest()).write_bytes(
            broken
        )
        scene = (ROOT / "scenes" / "phong.json").read_text()
        scene = re.sub(r'"assets/[a-z_]+\.obj"', '"broken.obj"', scene)
        (tmp_path / "broken.json").write_text(scene)
        job = submit(coordinator, str(tmp_path / "broken.json"), "--size", "16x16")
        wait_until("the job to fail", lambda: coordinator.job(job)["state"] == "failed")

        frame = coordinator.job(job)["frames"][0]
        assert frame["state"] == "failed"
        history = coordinator.get(f"/v1/jobs/{job}/frames/0/attempts").json()
        assert history["state"] == "failed"
        (task,) = history["tasks"]
        assert task["tile"] == 0 and task["state"] == "failed"
        attempts = task["attempts"]
        assert [a["outcome"] for a in attempts] == ["failed"] * 3
        assert {a["worker"] for a in attempts} <= {"w0", "w1"}
        for a in attempts:
            assert "malformed OBJ" in a["message"], a
            assert a["ended"] >= a["started"]
            assert a["log"].startswith(a["worker"]), a["log"]
            assert "frame 0 " in a["log"] and "failed: " in a["log"]
            # No path on the worker's machine reaches the farm.
            assert ".cache" not in a["message"] and str(tmp_path) not in a["message"]

        log = dusk(coordinator, "log", str(job), "0").stdout
        assert f"job {job} frame 0" in log and ": failed" in log
        assert "tile 0 (16×16 at 0,0): failed, 3 attempts" in log
        assert log.count("attempt ") == 3 and "malformed OBJ" in log
        assert "| w" in log, "the render log is shown"
        only = dusk(coordinator, "log", str(job), "0", "--tile", "0").stdout
        assert only == log
        missing = dusk(coordinator, "log", str(job), "0", "--tile", "5", check=False)
        assert missing.returncode != 0 and "has no tile 5" in missing.stderr
    finally:
        for w in workers:
            w.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)


def test_requeued_frames_render_again_to_the_same_bytes(tmp_path: Path) -> None:
    coordinator = Coordinator(tmp_path / "farm").start()
    worker = Worker(coordinator, "w1").start()
    try:
        job = submit(
            coordinator,
            str(KEYFRAMES),
            "--frames",
            "0-3",
            "--size",
            "48x32",
            "--tile",
            "16",
            "--wait",
        )
        dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / "first"))
        first = files(tmp_path / "first")
        done = coordinator.job(job)
        assert done["state"] == "done"

        out = dusk(coordinator, "requeue", str(job), "--frames", "1,3").stdout
        assert f"job {job}: 2 frames queued again (1, 3)" in out, out
        wait_until(
            "the job to be done again", lambda: coordinator.job(job)["state"] == "done"
        )
        again = coordinator.job(job)
        generations = {f["frame"]: f["generation"] for f in again["frames"]}
        assert generations == {0: 0, 1: 1, 2: 0, 3: 1}
        assert again["tasks"]["done"] == done["tasks"]["done"]
        dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / "second"))
        assert files(tmp_path / "second") == first
        history = coordinator.get(f"/v1/jobs/{job}/frames/1/attempts").json()
        assert all(
            [a["outcome"] for a in t["attempts"]] == ["done", "done"]
            for t in history["tasks"]
        )

        # A frame the job lacks is refused, naming it; nothing changes.
        refused = dusk(coordinator, "requeue", str(job), "--frames", "2,9", check=False)
        assert refused.returncode != 0 and "no frame 9" in refused.stderr
        assert coordinator.job(job)["state"] == "done"

        # Requeued with its worker gone: the frame before stays served
        # until the new one is written.
        worker.kill(signal.SIGTERM)
        dusk(coordinator, "requeue", str(job), "--frames", "2")
        assert coordinator.job(job)["frames"][2]["state"] == "pending"
        frame = coordinator.get(f"/v1/jobs/{job}/frames/2")
        assert frame.status_code == 200 and frame.content == first["0002.png"]
    finally:
        worker.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)


def test_no_worker_is_said_plainly_and_status_into_a_closed_pipe_ends_quietly(
    tmp_path: Path,
) -> None:
    coordinator = Coordinator(tmp_path / "farm").start()
    try:
        job = submit(coordinator, str(KEYFRAMES), "--size", "8x8")
        command, env = client_command(coordinator, "status", str(job))
        piped = subprocess.run(
            " ".join(f"'{c}'" for c in command) + " | true",
            shell=True,
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert piped.returncode == 0
        assert (
            "Traceback" not in piped.stderr and "BrokenPipe" not in piped.stderr
        ), piped.stderr

        # A cancelled job requeued on a farm no worker has asked for work.
        dusk(coordinator, "cancel", str(job))
        out = dusk(coordinator, "requeue", str(job), "--frames", "0-2").stdout
        assert f"job {job}: 3 frames queued again (0, 1, 2)" in out, out
        assert "warning: no connected worker can take this job's tasks" in out, out
        assert coordinator.job(job)["state"] == "queued"
    finally:
        coordinator.kill(signal.SIGTERM)
