"""Workers end to end: `dusk workers` and GET /v1/workers list a farm's two
workers with their host, build, task and tile counts, page by page; `dusk
drain` mid-job makes one finish its task and exit 0, the other renders the
rest, the frames are byte-identical to `dusk-render animate`, and the
drained worker is then listed `offline`, with when it was drained.
"""

from __future__ import annotations

import signal
import socket
from pathlib import Path
from typing import Any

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
# Tiles of about 0.4 s each (aa 12), so that the drain comes mid-job.
FRAMES, SIZE, TILE, AA = "0-9x9", "128x128", "64", "12"
TASKS = 2 * 2 * 2  # frames 0 and 9 in 2×2 tiles of 64


def workers(coordinator: Coordinator, query: str = "") -> dict[str, Any]:
    r = coordinator.get(f"/v1/workers{query}")
    r.raise_for_status()
    body: dict[str, Any] = r.json()
    return body


def by_name(coordinator: Coordinator) -> dict[str, dict[str, Any]]:
    return {w["name"]: w for w in workers(coordinator)["workers"]}


def test_workers_are_listed_and_a_drained_worker_finishes_its_task_and_exits(
    tmp_path: Path,
) -> None:
    coordinator = Coordinator(tmp_path / "farm").start()
    a = Worker(coordinator, "a").start()
    b = Worker(coordinator, "b").start()
    try:
        job = submit(
            coordinator,
            str(KEYFRAMES),
            *("--frames", FRAMES, "--size", SIZE, "--tile", TILE, "--aa", AA),
        )

        def both_working() -> dict[str, dict[str, Any]] | None:
            seen = by_name(coordinator)
            done = all(seen.get(n, {}).get("tiles_done", 0) >= 1 for n in "ab")
            return seen if done else None

        seen = wait_until("both workers to render a tile", both_working, timeout=60)
        build = coordinator.job(job)["build"]
        for name in "ab":
            w = seen[name]
            assert w["host"] == socket.gethostname(), w
            assert w["build"] == build, w
            assert w["state"] in ("rendering", "idle"), w
            assert w["failures"] == 0 and w["seconds_per_tile"] > 0, w
            if w["task"] is not None:
                assert w["task"]["job"] == job and w["task"]["since"] is not None
        table = dusk(coordinator, "workers").stdout.splitlines()
        assert table[0].split()[:2] == ["NAME", "STATE"]
        assert [line.split()[0] for line in table[1:]] == ["a", "b"]

        # One page at a time.
        first = workers(coordinator, "?limit=1")
        assert [w["name"] for w in first["workers"]] == ["a"]
        second = workers(coordinator, f"?limit=1&after={first['next']}")
        assert [w["name"] for w in second["workers"]] == ["b"]
        assert second["next"] is None

        drained = dusk(coordinator, "drain", "a").stdout
        # Draining, or (when it asked for work between the two) drained.
        assert drained.startswith(("worker a draining", "worker a drained")), drained
        assert coordinator.job(job)["state"] == "running", "drained mid-job"
        assert a.proc is not None
        assert a.proc.wait(timeout=60) == 0
        assert "drained" in a.log.read_text()

        wait_until(
            "the other worker to finish the job",
            lambda: coordinator.job(job)["state"] == "done",
            timeout=120,
        )
        dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / "farm_frames"))
        animate_locally(KEYFRAMES, tmp_path / "local", FRAMES, SIZE, "--aa", AA)
        assert files(tmp_path / "farm_frames") == files(tmp_path / "local")

        after = by_name(coordinator)
        assert after["a"]["state"] == "offline" and after["a"]["drained"] is not None
        assert after["a"]["task"] is None and after["a"]["drain_requested"] is None
        assert after["b"]["state"] == "idle"
        assert after["a"]["tiles_done"] + after["b"]["tiles_done"] == TASKS
        uploaded = a.log.read_text().count("tile uploaded")
        assert after["a"]["tiles_done"] == uploaded
        # A drained worker cannot be drained again: it is gone.
        again = dusk(coordinator, "drain", "a", check=False)
        assert again.returncode == 1 and "offline" in again.stderr
    finally:
        for w in (a, b):
            w.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)
