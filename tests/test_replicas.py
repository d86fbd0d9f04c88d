"""Two coordinator replicas over one PostgreSQL and one S3 bucket, three
workers spread over them and the Python client with both URLs, rendering a
tiled animation while one of the farm's parts fails under it: a replica
killed with SIGKILL (and started again), PostgreSQL restarted, S3 down
for a few seconds. However it fails, the job completes with frames
byte-identical to `dusk-render animate` and every task accepted exactly
once (one row in the `acceptances` table).

The kill test runs in `make test`; the service outages are marked `infra`
(`make test-infra`).
"""

from __future__ import annotations

import re
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import boto3
import pytest
import requests
import services
from botocore.config import Config
from farm import (
    ROOT,
    Coordinator,
    Worker,
    animate_locally,
    client_command,
    dusk,
    files,
    replica,
    submit,
    wait_until,
)

KEYFRAMES = ROOT / "scenes" / "keyframes.json"
FRAMES = "0-19x4"
FRAME_NUMBERS = range(0, 20, 4)
FRAME_COUNT = len(FRAME_NUMBERS)
SIZE = "160x160"
TILE = 64
TILES_PER_FRAME = 3 * 3  # 64, 64 and 32 pixels a side
TASKS = FRAME_COUNT * TILES_PER_FRAME
# Tiles of 0.1-1 s each (the middle ones cost most), so that failures land
# mid-task.
AA = "8"
JOB = ("--frames", FRAMES, "--size", SIZE, "--aa", AA, "--tile", str(TILE))
# Short leases, so that a lease whose answer died with a replica (or whose
# heartbeats died with the database) comes back soon.
LEASE_SECONDS = "3"
OBJECTS_PREFIX = "farm"


@dataclass
class ReplicaFarm:
    """PostgreSQL, the S3 server, two replicas (`r0`, `r1`) and three
    workers: w0 and w2 try r0 first, w1 tries r1 first."""

    root: Path
    postgres: services.Postgres
    s3: services.S3Server
    replicas: list[Coordinator]
    workers: list[Worker]

    def client(self, *args: str, first: int = 0) -> subprocess.CompletedProcess[str]:
        """`dusk` with both replicas' URLs, replica `first` first."""
        a, b = self.replicas[first], self.replicas[1 - first]
        return dusk(a, *args, fallbacks=[b])

    def acceptances(self, job: int) -> list[tuple[int, int, str]]:
        """(task, epoch, replica) of every acceptance row of the job."""
        out = self.postgres.psql(
            "SELECT task_id, epoch, replica FROM acceptances "
            f"WHERE job_id = {job} ORDER BY task_id, epoch"
        )
        rows = []
        for line in out.splitlines():
            task, epoch, name = line.split("|")
            rows.append((int(task), int(epoch), name))
        return rows

    def leased(self, job: int) -> int:
        return int(
            self.postgres.psql(
                f"SELECT COUNT(*) FROM tasks WHERE job_id = {job} AND state = 'leased'"
            )
        )

    def worker_logs(self) -> str:
        return "".join(w.log.read_text() for w in self.workers if w.log.exists())

    def s3_keys(self, prefix: str) -> list[str]:
        """The bucket's keys under OBJECTS_PREFIX/prefix, through an S3 client."""
        client = boto3.client(
            "s3",
            endpoint_url=self.s3.endpoint,
            aws_access_key_id=self.s3.access_key,
            aws_secret_access_key=self.s3.secret_key,
            region_name=self.s3.region,
            config=Config(s3={"addressing_style": "path"}),
        )
        keys: list[str] = []
        for page in client.get_paginator("list_objects_v2").paginate(
            Bucket=self.s3.bucket, Prefix=f"{OBJECTS_PREFIX}/{prefix}"
        ):
            keys += [o["Key"] for o in page.get("Contents", [])]
        return sorted(keys)


@pytest.fixture
def replica_farm(
    postgres: services.Postgres, s3: services.S3Server, tmp_path: Path
) -> Iterator[ReplicaFarm]:
    root = tmp_path / "farm"
    root.mkdir()
    replicas = [
        replica(
            root,
            f"r{i}",
            postgres.url,
            f"s3://{s3.bucket}/{OBJECTS_PREFIX}",
            s3.endpoint,
            s3.env(),
            args=["--lease-seconds", LEASE_SECONDS],
        )
        for i in range(2)
    ]
    workers: list[Worker] = []
    try:
        # One at a time: the first creates the shared token files.
        for r in replicas:
            r.start()
        for i in range(3):
            first, other = replicas[i % 2], replicas[1 - i % 2]
            workers.append(
                Worker(first, f"w{i}", fallbacks=[other], folder=root).start()
            )
        yield ReplicaFarm(root, postgres, s3, replicas, workers)
    finally:
        for w in workers:
            w.kill(signal.SIGTERM)
        for r in replicas:
            r.kill(signal.SIGTERM)


def ready(coordinator: Coordinator) -> requests.Response:
    return requests.get(coordinator.url + "/v1/ready", timeout=30)


def both(
    f: Callable[[Coordinator], requests.Response], farm: ReplicaFarm
) -> list[requests.Response]:
    """`f` of both replicas, at once (a /v1/ready may take seconds)."""
    with ThreadPoolExecutor(2) as pool:
        return list(pool.map(f, farm.replicas))


def background_wait(farm: ReplicaFarm, job: int) -> subprocess.Popen[str]:
    """`dusk wait JOB` with r0 first, left running through the failure."""
    command, env = client_command(
        farm.replicas[0], "wait", str(job), "--quiet", fallbacks=[farm.replicas[1]]
    )
    return subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def finish(farm: ReplicaFarm, job: int, waiter: subprocess.Popen[str]) -> None:
    """The client's wait ends with the job done."""
    try:
        out, err = waiter.communicate(timeout=240)
    except subprocess.TimeoutExpired:
        waiter.kill()
        out, err = waiter.communicate()
        raise AssertionError(f"dusk wait {job} did not return:\n{out}\n{err}")
    assert waiter.returncode == 0, f"dusk wait {job}:\n{out}\n{err}"
    assert f"job {job} done: {FRAME_COUNT}/{FRAME_COUNT} frames" in out, out


def check_job(
    farm: ReplicaFarm, job: int, tmp_path: Path, killed: bool = False
) -> None:
    """Frames byte-identical to a local animation, fetched through the
    client (r0 first); one acceptance row per task; every frame done with
    its error estimate; no replica answered 500 (a dependency away is a
    503); the frames, and no tiles, in the bucket. With `killed` (a
    replica was killed), tiles may be left of a frame whose writer died
    between recording it written and deleting its tiles (no "frame
    written" in any log): nothing ever deletes those (a known leak)."""
    out = tmp_path / "farm_frames"
    farm.client("fetch", str(job), "--out", str(out), "--quiet")
    animate_locally(
        KEYFRAMES, tmp_path / "local", FRAMES, SIZE, "--aa", AA, "--threads", "2"
    )
    local, remote = files(tmp_path / "local"), files(out)
    assert len(local) == FRAME_COUNT
    assert sorted(remote) == sorted(local)
    assert remote == local, "farm frames differ from dusk-render animate's"

    tasks = int(farm.postgres.psql(f"SELECT COUNT(*) FROM tasks WHERE job_id = {job}"))
    assert tasks == TASKS
    rows = farm.acceptances(job)
    assert len(rows) == TASKS, f"{len(rows)} acceptance rows for {TASKS} tasks"
    assert len({task for task, _, _ in rows}) == TASKS, "a task accepted twice"
    # Each accepted epoch is the task's final lease, and every task is done.
    matched = farm.postgres.psql(
        "SELECT COUNT(*) FROM tasks t JOIN acceptances a "
        "ON a.task_id = t.id AND a.epoch = t.epoch "
        f"WHERE t.job_id = {job} AND t.state = 'done'"
    )
    assert int(matched) == TASKS
    # No worker was told "accepted" twice for a task.
    new = re.findall(
        r"tile uploaded task=(\d+) .*already_accepted=false", farm.worker_logs()
    )
    assert len(new) == len(set(new)), "a task was accepted as new twice"

    status = farm.client("status", str(job)).stdout
    assert re.search(rf"^job {job} .*: done", status, re.M), status
    table = re.findall(
        r"^\s*(\d+)\s+[\d:.]+\s+(\S+)\s+[\d.]+\s+[\d.]+\s+(\S+)$", status, re.M
    )
    assert len(table) == FRAME_COUNT, status
    for frame, state, rmse in table:
        assert state == "done", status
        assert rmse != "-" and float(rmse) > 0, f"frame {frame} has no rmse:\n{status}"

    for r in farm.replicas:
        lines = r.log.read_text().splitlines()
        faults = [line for line in lines if 'code="internal"' in line]
        assert not faults, f"{r.data.name} answered 500:\n" + "\n".join(faults)

    frames = [f"{OBJECTS_PREFIX}/jobs/{job}/frames/{n:04}.png" for n in FRAME_NUMBERS]
    assert farm.s3_keys(f"jobs/{job}/frames/") == frames
    left = farm.s3_keys(f"jobs/{job}/tiles/")
    logs = "".join(r.log.read_text() for r in farm.replicas)
    logged = {int(f) for f in re.findall(rf"frame written job={job} frame=(\d+)", logs)}
    unlogged = set(FRAME_NUMBERS) - logged if killed else set()
    stray = [k for k in left if int(k.split("/")[-2]) not in unlogged]
    assert not stray, f"tiles left after assembly: {stray}"


def test_a_killed_replica_loses_nothing(
    replica_farm: ReplicaFarm, tmp_path: Path
) -> None:
    farm = replica_farm
    r0, r1 = farm.replicas
    job = submit(r0, str(KEYFRAMES), *JOB, "--name", "replicas", fallbacks=[r1])
    waiter = background_wait(farm, job)

    # Kill mid-frame (a frame is 9 tiles): a kill just after r0 accepted a
    # frame's last tile leaves the frame claimed by the dead r0, and the
    # sweep takes it over only once the claim lapses, 30 s later.
    def r0_busy() -> bool:
        rows = farm.acceptances(job)
        return len(rows) >= 12 and sum(r == "r0" for _, _, r in rows) >= 3

    wait_until("r0 to accept some tiles", r0_busy, timeout=120, poll=0.1)
    r0.kill(signal.SIGKILL)
    assert not r0.running
    # Mid-job: some but not all tiles in, and workers holding leases.
    at_kill = len(farm.acceptances(job))
    assert 0 < at_kill < TASKS, at_kill
    assert farm.leased(job) > 0, "no task was in flight at the kill"

    # r1 carries the farm alone for a while.
    wait_until(
        "r1 alone to accept tiles",
        lambda: len(farm.acceptances(job)) >= min(at_kill + 6, TASKS),
        timeout=120,
        poll=0.1,
    )
    during = farm.acceptances(job)
    assert len(during) < TASKS, "the job finished before r0 came back"

    # Back on the same data folder and port.
    port = r0.port
    r0.start()
    assert r0.port == port
    answer = ready(r0)
    assert answer.status_code == 200, answer.text
    assert answer.json()["replica"] == "r0"
    finish(farm, job, waiter)

    logs = farm.worker_logs()
    assert f"failing over to {r1.url}" in logs, "no worker noticed r0's death"
    replicas = {name for _, _, name in farm.acceptances(job)}
    assert replicas >= {"r0", "r1"}, replicas
    check_job(farm, job, tmp_path, killed=True)


@pytest.mark.infra
def test_a_postgres_restart_mid_job_is_survived(
    replica_farm: ReplicaFarm, tmp_path: Path
) -> None:
    farm = replica_farm
    r0, r1 = farm.replicas
    job = submit(r0, str(KEYFRAMES), *JOB, "--name", "pg-restart", fallbacks=[r1])
    waiter = background_wait(farm, job)
    wait_until(
        "some tiles", lambda: len(farm.acceptances(job)) >= 10, timeout=120, poll=0.1
    )
    at_stop = len(farm.acceptances(job))
    in_flight = farm.leased(job)
    port = farm.postgres.port
    # postgres.restart() is stop() then start(): split, to look in between,
    # and to keep the database away for longer than a heartbeat.
    farm.postgres.stop()
    stopped = time.monotonic()
    for answer in both(ready, farm):
        assert answer.status_code == 503, answer.text
        error = answer.json()["error"]
        assert error["code"] == "not_ready"
        assert "store (postgres)" in error["message"], error
    time.sleep(max(0.0, 2.0 - (time.monotonic() - stopped)))
    farm.postgres.start()
    assert farm.postgres.port == port
    assert 0 < at_stop < TASKS and in_flight > 0, (at_stop, in_flight)
    wait_until(
        "both replicas ready again",
        lambda: all(a.status_code == 200 for a in both(ready, farm)),
        timeout=60,
    )
    finish(farm, job, waiter)
    for r in farm.replicas:
        log = r.log.read_text()
        assert "LISTEN connection" in log, f"{r.data.name} never lost PostgreSQL"
    # (check_job also checks that the database away was a 503, unavailable,
    # never a 500, internal.)
    check_job(farm, job, tmp_path)


@pytest.mark.infra
def test_an_s3_outage_loses_nothing(replica_farm: ReplicaFarm, tmp_path: Path) -> None:
    farm = replica_farm
    r0, r1 = farm.replicas
    job = submit(r0, str(KEYFRAMES), *JOB, "--name", "s3-outage", fallbacks=[r1])
    waiter = background_wait(farm, job)
    wait_until(
        "some tiles", lambda: len(farm.acceptances(job)) >= 10, timeout=120, poll=0.1
    )
    port = farm.s3.port
    farm.s3.stop()
    stopped = time.monotonic()
    at_stop = len(farm.acceptances(job))
    assert 0 < at_stop < TASKS, at_stop
    assert farm.leased(job) > 0, "no task was in flight at the outage"
    for answer in both(ready, farm):
        assert answer.status_code == 503, answer.text
        error = answer.json()["error"]
        assert error["code"] == "not_ready"
        assert error["message"].startswith("not ready: objects"), error
    time.sleep(max(0.0, 5.0 - (time.monotonic() - stopped)))
    # No tile is accepted without being stored: at most the uploads past
    # S3 already when it stopped, one a worker, went in during the outage.
    during = len(farm.acceptances(job))
    assert during <= at_stop + len(farm.workers), (at_stop, during)
    farm.s3.start()
    assert farm.s3.port == port
    wait_until(
        "both replicas ready again",
        lambda: all(a.status_code == 200 for a in both(ready, farm)),
        timeout=60,
    )
    for answer in both(ready, farm):
        assert answer.json()["objects"].startswith(f"s3://{farm.s3.bucket}/"), answer
    finish(farm, job, waiter)
    # The replicas retried S3 through the outage: no request was refused
    # for it (no 503 to a worker), no frame was left to the sweep.
    for r in farm.replicas:
        log = r.log.read_text()
        refused = [line for line in log.splitlines() if 'code="unavailable"' in line]
        assert not refused, f"{r.data.name} refused requests:\n" + "\n".join(refused)
        assert "writing the frame" not in log, f"{r.data.name} failed a frame"
    # Some upload was held through the outage and then accepted.
    waits = [
        float(total) - float(render)
        for render, total in re.findall(
            r"tile uploaded .*render_seconds=([\d.]+) .*seconds=([\d.]+) ",
            farm.worker_logs(),
        )
    ]
    assert max(waits) > 2.0, "no upload waited for S3"
    check_job(farm, job, tmp_path)
