"""The dashboard's reads of a job, end to end with real processes: the
plan route says what `dusk-render explain` prints for the job's effective
scene (meshes loaded from the stored assets), with the overrides it was
submitted with; the timeline gives each frame its place in the
preview-first dispatch order with its first lease and finish, consistent
with the job's start and end; the job list filters by state and name; the
farm overview counts the job's tiles and shows its frames. Through the
Python client's methods as well as plain HTTP.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
from pathlib import Path

import requests

from dusk import Client
from farm import BIN, ROOT, Coordinator, Worker, submit, wait_until

PHONG = ROOT / "scenes" / "phong.json"
KEYFRAMES = ROOT / "scenes" / "keyframes.json"


def client_of(coordinator: Coordinator) -> Client:
    return Client(coordinator.url, token=coordinator.token("client"))


def test_the_plan_is_what_explain_prints_for_the_effective_scene(
    tmp_path: Path,
) -> None:
    coordinator = Coordinator(tmp_path / "farm").start()
    try:
        job = submit(
            coordinator, str(PHONG), "--frames", "0", "--size", "64x48", "--aa", "1"
        )
        # The effective scene as a worker gets it, its meshes named by their
        # hashes beside it, is what `dusk-render explain` is asked about.
        here = tmp_path / "effective"
        here.mkdir()
        scene = coordinator.get(f"/v1/jobs/{job}/scene", role="worker")
        scene.raise_for_status()
        (here / "scene.json").write_text(scene.text)
        for name in ("torus_lowpoly.obj", "waves.obj"):
            data = (ROOT / "scenes" / "assets" / name).read_bytes()
            shutil.copyfile(
                ROOT / "scenes" / "assets" / name,
                here / hashlib.sha256(data).hexdigest(),
            )
        explained = subprocess.run(
            [str(BIN / "dusk-render"), "explain", str(here / "scene.json")],
            check=True,
            capture_output=True,
            text=True,
        ).stdout

        answer = coordinator.get(f"/v1/jobs/{job}/plan")
        assert answer.status_code == 200, answer.text
        body = answer.json()
        assert body["job"] == job
        assert body["plan"].strip() == explained.strip()
        assert "mesh" in body["plan"], body["plan"]
        assert body["overrides"] == {"width": 64, "height": 48, "aa": 1}
        # Asked again (from the replica's memory), the same.
        plan = client_of(coordinator).job(job).plan()
        assert (plan.job, plan.plan, plan.overrides) == (
            job,
            body["plan"],
            body["overrides"],
        )
        missing = coordinator.get(f"/v1/jobs/{job + 100}/plan")
        assert missing.status_code == 404
        assert missing.json()["error"]["code"] == "not_found"
    finally:
        coordinator.kill()


def test_the_timeline_follows_the_preview_first_order_from_start_to_end(
    tmp_path: Path,
) -> None:
    coordinator = Coordinator(tmp_path / "farm").start()
    worker = Worker(coordinator, "w1").start()
    try:
        job = submit(
            coordinator,
            str(KEYFRAMES),
            "--frames",
            "0-6",
            "--size",
            "48x32",
            "--tile",
            "16",
            "--name",
            "Timeline at dusk",
        )
        wait_until(
            "the job to be done",
            lambda: coordinator.job(job)["state"] == "done",
            timeout=300,
        )
        status = coordinator.job(job)
        started, ended = status["started"], status["ended"]
        assert started is not None and ended is not None and started <= ended
        assert abs(status["duration_seconds"] - (ended - started)) < 1e-6

        answer = coordinator.get(f"/v1/jobs/{job}/timeline")
        assert answer.status_code == 200, answer.text
        frames = answer.json()["frames"]
        assert [f["frame"] for f in frames] == list(range(7))
        by_dispatch = sorted(frames, key=lambda f: f["dispatch"])
        assert sorted(f["dispatch"] for f in frames) == list(range(7))
        # Preview-first: the first frame, the middle, the quarters, ...
        assert [f["frame"] for f in by_dispatch] == [0, 4, 2, 6, 1, 5, 3]
        # One worker takes the frames in dispatch order, each after the last.
        leased = [f["first_leased"] for f in by_dispatch]
        assert leased == sorted(leased), by_dispatch
        for f in frames:
            assert f["state"] == "done"
            assert started <= f["first_leased"] <= f["finished"] <= ended + 1e-6
            assert f["wall_seconds"] > 0 and f["cpu_seconds"] > 0
            assert f["rmse"] is not None
        assert min(leased) == started

        client = client_of(coordinator)
        timeline = client.job(job).timeline()
        assert [(t.frame, t.dispatch) for t in timeline] == [
            (f["frame"], f["dispatch"]) for f in frames
        ]
        # The list's filters and the farm overview see the same job.
        assert [j.id for j in client.jobs(state="done", name="AT DUSK")] == [job]
        assert client.jobs(state="running") == []
        refused = requests.get(
            coordinator.url + "/v1/jobs?state=finished",
            headers=coordinator.auth("client"),
            timeout=30,
        )
        assert refused.status_code == 400
        assert "queued, running, paused, done" in refused.json()["error"]["message"]
        farm = client.farm()
        assert farm["jobs"]["done"] == 1
        assert sum(n for _, n in farm["tiles_per_minute"]) == 7 * 3 * 2
        assert len(farm["tiles_per_minute"]) == 60
        assert {f["frame"] for f in farm["recent_frames"]} == set(range(7))
        assert farm["workers"]["idle"] + farm["workers"]["rendering"] == 1
        thumb = coordinator.get(farm["recent_frames"][0]["thumbnail_url"])
        assert thumb.status_code == 200
        assert thumb.headers["content-type"] == "image/png"
    finally:
        worker.kill()
        coordinator.kill()
