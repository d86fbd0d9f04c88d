"""Verification of workers by re-rendering.

dusk's pixels depend only on the scene, the time, the settings and the
position, so a tile rendered twice on one build is the same bytes. With
`--verify-fraction 1` every accepted tile is rendered again by another
worker and compared; a mismatch is decided by a third worker. Here one of
three workers is a faulty machine (`DUSK_FAULT_CORRUPT_TILES=1`, a switch
compiled only into test builds, spoils a pixel of every tile it renders).
It must be caught and quarantined, given no more work, shown in `dusk
workers` with the evidence, and every frame holding its tiles rendered
again, so that the job's frames end byte-identical to a local render.
"""

from __future__ import annotations

import signal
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
from test_events import open_stream

KEYFRAMES = ROOT / "scenes" / "keyframes.json"
FRAMES = ("0-19x5", "48x40")


def worker(c: Coordinator, name: str) -> dict[str, Any] | None:
    r = c.get("/v1/workers")
    r.raise_for_status()
    return next((w for w in r.json()["workers"] if w["name"] == name), None)


def metrics(c: Coordinator) -> dict[str, float]:
    """The unlabelled series of `/metrics`, by name."""
    r = c.get("/metrics")
    r.raise_for_status()
    values = {}
    for line in r.text.splitlines():
        name, _, value = line.partition(" ")
        if not line.startswith("#") and "{" not in name:
            values[name] = float(value)
    return values


def settled(c: Coordinator, job: int) -> bool:
    """The job is done, with no check waiting and no suspect frame left."""
    view = c.job(job)
    v = view["verification"]
    return view["state"] == "done" and v["pending"] == 0 and v["suspect_frames"] == 0


def test_a_faulty_worker_is_caught_quarantined_and_its_frames_rendered_again(
    tmp_path: Path,
) -> None:
    c = Coordinator(tmp_path / "farm", args=["--verify-fraction", "1"]).start()
    stream = open_stream(c)
    faulty = Worker(c, "faulty", env={"DUSK_FAULT_CORRUPT_TILES": "1"})
    honest = [Worker(c, f"honest-{i}") for i in (1, 2)]
    try:
        job = submit(
            c,
            str(KEYFRAMES),
            "--frames",
            FRAMES[0],
            "--size",
            FRAMES[1],
            "--tile",
            "20",
            "--name",
            "verified",
        )
        # The faulty machine starts first, so that some tiles are its own.
        faulty.start()
        wait_until(
            "the faulty worker's first tiles",
            lambda: (worker(c, "faulty") or {}).get("tiles_done", 0) >= 3,
            timeout=60,
        )
        for w in honest:
            w.start()
        wait_until(
            "the faulty worker quarantined",
            lambda: (worker(c, "faulty") or {}).get("state") == "quarantined",
            timeout=120,
        )
        # The quarantine's requeue tells open pages as a requeue does.
        stream.wait_for(
            "the quarantine's requeue event",
            lambda e: e.kind == "job"
            and e.data["job"] == job
            and e.data["change"] == "requeued"
            and e.data["state"] in ("queued", "running"),
            timeout=10,
        )
        stream.wait_for(
            "the quarantine event",
            lambda e: e.kind == "worker"
            and e.data == {"name": "faulty", "change": "quarantined"},
            timeout=10,
        )
        wait_until("verification settled", lambda: settled(c, job), timeout=180)

        # The evidence names the tile and its three renders; the honest
        # workers are not quarantined.
        record = worker(c, "faulty")
        assert record is not None
        evidence = record["quarantine"]
        assert evidence["convicted"] == "faulty"
        roles = {r["role"]: r for r in evidence["renders"]}
        assert set(roles) == {"accepted", "check", "decider"}
        assert "faulty" in (roles["accepted"]["worker"], roles["check"]["worker"])
        assert roles["decider"]["worker"].startswith("honest-")
        digests = {r["digest"] for r in evidence["renders"]}
        assert len(digests) == 2, "two agree, the faulty one differs"
        for w in honest:
            assert worker(c, w.name)["state"] != "quarantined"
        listing = dusk(c, "workers").stdout
        assert "faulty quarantined" in listing and "decider by honest-" in listing

        v = c.job(job)["verification"]
        assert v["sampled"] >= 24 and v["convicted"] >= 1, v
        assert v["matched"] > 0 and v["undecided"] == 0, v
        assert "verified" in dusk(c, "status", str(job)).stdout

        # /metrics counts the same (one replica decided everything).
        m = metrics(c)
        assert m["dusk_checks_sampled_total"] == v["sampled"], m
        assert m["dusk_checks_matched_total"] == v["matched"], m
        assert m["dusk_checks_mismatched_total"] == v["mismatched"], m
        assert m["dusk_checks_dropped_total"] == v["dropped"], m
        assert m["dusk_workers_quarantined_total"] == v["convicted"], m
        assert m["dusk_checks_pending"] == 0, m

        # No more work for it: what it had was fenced and given to others.
        done_then = record["tiles_done"]
        assert record["task"] is None

        # Its tiles were rendered again: the frames are the local render's.
        dusk(c, "fetch", str(job), "--out", str(tmp_path / "farm_frames"))
        animate_locally(KEYFRAMES, tmp_path / "local", *FRAMES)
        local = files(tmp_path / "local")
        assert len(local) == 4
        assert files(tmp_path / "farm_frames") == local
        assert worker(c, "faulty")["tiles_done"] == done_then

        # Lifted by name, it may work again.
        out = dusk(c, "unquarantine", "faulty").stdout
        assert "may take work again" in out
        assert worker(c, "faulty")["state"] != "quarantined"
    finally:
        stream.close()
        for w in [faulty, *honest]:
            w.kill(signal.SIGTERM)
        c.kill(signal.SIGTERM)
