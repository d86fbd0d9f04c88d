"""Moving up: an embedded farm (SQLite and its data folder) copied by
`dusk-coordinator migrate` to a real PostgreSQL and a real S3 server, then
served from there by a replica. Finished frames come back byte for byte
with the same status and error sums; a job stopped half-way carries on and
ends byte-identical to a local render; running the migration again copies
nothing and still verifies.
"""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path
from typing import Any

import services
from farm import (
    BIN,
    ROOT,
    Coordinator,
    Worker,
    animate_locally,
    dusk,
    files,
    replica,
    submit,
    wait_until,
)

KEYFRAMES = ROOT / "scenes" / "keyframes.json"
DONE = ("--frames", "0-9x3", "--size", "64x48", "--tile", "32")
HALF = ("--frames", "0-19x4", "--size", "64x48", "--tile", "32")


def migrate(
    data: Path, postgres: services.Postgres, s3: services.S3Server, objects: str
) -> str:
    result = subprocess.run(
        [
            str(BIN / "dusk-coordinator"),
            "migrate",
            "--data",
            str(data),
            "--to-database",
            postgres.url,
            "--to-objects",
            objects,
            "--s3-endpoint",
            s3.endpoint,
        ],
        env=dict(os.environ, **s3.env()),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout


def one_task(coordinator: Coordinator, home: Path) -> None:
    """A worker that renders one task and exits."""
    subprocess.run(
        [
            str(BIN / "dusk-worker"),
            "--coordinator",
            coordinator.url,
            "--token-file",
            str(coordinator.token_file("worker")),
            "--threads",
            "1",
            "--name",
            "once",
            "--cache",
            str(home / "cache-once"),
            "--once",
        ],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        timeout=300,
    )


def frames_view(job: dict[str, Any]) -> list[dict[str, Any]]:
    return [dict(f) for f in job["frames"]]


def test_an_embedded_farm_moves_up_with_its_history(
    postgres: services.Postgres, s3: services.S3Server, tmp_path: Path
) -> None:
    embedded = Coordinator(tmp_path / "embedded").start()
    worker = Worker(embedded, "w").start()
    done = submit(embedded, str(KEYFRAMES), *DONE, "--name", "done", "--wait")
    worker.kill(signal.SIGTERM)
    half = submit(embedded, str(KEYFRAMES), *HALF, "--name", "half")
    one_task(embedded, tmp_path)
    before = embedded.job(done)
    assert embedded.job(half)["tasks"]["done"] == 1
    dusk(embedded, "fetch", str(done), "--out", str(tmp_path / "before"))
    embedded.kill(signal.SIGTERM)

    objects = f"s3://{s3.bucket}/moved"
    first = migrate(embedded.data, postgres, s3, objects)
    assert "2 job(s) copied, 0 already there" in first, first
    again = migrate(embedded.data, postgres, s3, objects)
    assert "0 job(s) copied, 2 already there" in again, again
    assert "0 object(s) copied" in again, again

    moved = replica(
        tmp_path / "moved",
        "r1",
        postgres.url,
        objects,
        s3.endpoint,
        s3.env(),
    )
    moved.client_token_file = embedded.token_file("client")
    moved.worker_token_file = embedded.token_file("worker")
    moved.start()
    carrying_on = Worker(moved, "w2", folder=tmp_path / "w2")
    try:
        after = moved.job(done)
        assert frames_view(after) == frames_view(before), "status and error sums"
        assert (after["state"], after["frames_done"]) == ("done", before["frames_done"])
        dusk(moved, "fetch", str(done), "--out", str(tmp_path / "after"))
        assert files(tmp_path / "after") == files(tmp_path / "before")

        # The half-done job carries on from its accepted tile.
        carrying_on.start()
        wait_until(
            "the half-done job to finish on the new farm",
            lambda: moved.job(half)["state"] == "done",
            timeout=300,
        )
        dusk(moved, "fetch", str(half), "--out", str(tmp_path / "half"))
        animate_locally(KEYFRAMES, tmp_path / "local", "0-19x4", "64x48")
        assert files(tmp_path / "half") == files(tmp_path / "local")
        accepted = postgres.psql(
            f"SELECT COUNT(*), COUNT(DISTINCT task_id) FROM acceptances WHERE job_id = {half}"
        ).split("|")
        tasks = postgres.psql(f"SELECT COUNT(*) FROM tasks WHERE job_id = {half}")
        assert accepted == [tasks, tasks], "each tile accepted once"
    finally:
        carrying_on.kill(signal.SIGTERM)
        moved.kill(signal.SIGTERM)
