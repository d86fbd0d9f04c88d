"""A worker of the previous release against the current coordinator: the
`dusk-worker` binary in DUSK_OLD_WORKER, built from an earlier commit by
tests/compat/build_old_worker.sh (`make test-compat` builds it from
aee46dd, from before worker tags, and sets the variable), renders a tiled
job submitted through the current client byte-identical to the current
`dusk-render animate`, and the job is pinned to the old worker's build.
Beside it, a current worker with `--tags x` renders a job that requires
`x`, which the old worker (whose lease requests carry no tags) never takes,
and an EXR job, which the old worker (older than formats: no `formats`
feature) never takes either, even while idle; its frame is byte-identical
to `dusk-render animate --hdr`.

Without DUSK_OLD_WORKER the test is skipped (`make e2e` has no old build);
set to a file that is not there, it fails.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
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

OLD_WORKER_ENV = "DUSK_OLD_WORKER"
KEYFRAMES = ROOT / "scenes" / "keyframes.json"
FRAMES, SIZE = "0-9x3", "64x48"
JOB = ("--frames", FRAMES, "--size", SIZE, "--tile", "32")
TASKS = 4 * 2 * 2  # frames 0, 3, 6, 9 in 2×2 tiles of 32
EXR_JOB = ("--frames", "3", "--size", SIZE, "--tile", "32", "--format", "exr")
EXR_TASKS = 2 * 2


def old_worker_binary() -> Path:
    value = os.environ.get(OLD_WORKER_ENV)
    if not value:
        pytest.skip(
            f"{OLD_WORKER_ENV} is not set: `make test-compat` builds the previous "
            "release's dusk-worker (tests/compat/build_old_worker.sh) and runs this test"
        )
    path = Path(value)
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.fail(
            f"{OLD_WORKER_ENV}={value}: no executable there "
            "(run tests/compat/build_old_worker.sh, or unset it to skip)",
            pytrace=False,
        )
    return path


def start_old_worker(binary: Path, coordinator: Coordinator, name: str) -> Worker:
    """A single-threaded worker of `binary`, with only the flags the old
    release has (one coordinator URL, no --tags); `Worker.kill` and `.log`
    work on it as on a current one."""
    worker = Worker(coordinator, name)
    env = dict(os.environ, RUST_LOG="info")
    for variable in ("DUSK_WORKER_TAGS", "DUSK_WORKER_TOKEN", "DUSK_COORDINATOR"):
        env.pop(variable, None)
    with open(worker.log, "a") as log:
        worker.proc = subprocess.Popen(
            [
                str(binary),
                "--coordinator",
                coordinator.url,
                "--token-file",
                str(coordinator.token_file("worker")),
                "--threads",
                "1",
                "--name",
                name,
                "--cache",
                str(worker.home / f"cache-{name}"),
            ],
            stdout=subprocess.DEVNULL,
            stderr=log,
            env=env,
        )
    return worker


def logged_build(worker: Worker) -> str | None:
    """The renderer build the worker's start-up line names."""
    text = worker.log.read_text() if worker.log.exists() else ""
    found = re.search(r'worker started.*?build="?(dusk-renderer [^"\s]+)', text)
    return found.group(1) if found else None


def uploads(worker: Worker) -> list[int]:
    """The jobs of the tiles the worker's log says the coordinator accepted."""
    text = worker.log.read_text() if worker.log.exists() else ""
    return [int(j) for j in re.findall(r"tile uploaded task=\d+ job=(\d+)", text)]


def test_an_old_worker_renders_beside_a_tagged_current_one(tmp_path: Path) -> None:
    binary = old_worker_binary()
    coordinator = Coordinator(tmp_path / "farm").start()
    old = start_old_worker(binary, coordinator, "old")
    new = Worker(coordinator, "new", args=["--tags", "x"])
    try:
        old_build = wait_until("the old worker to start", lambda: logged_build(old))
        # The old worker alone takes the untagged job: it is pinned to its build.
        untagged = submit(coordinator, str(KEYFRAMES), *JOB, "--name", "old")
        pinned = wait_until(
            "the old worker's first lease",
            lambda: coordinator.job(untagged)["build"],
            timeout=60,
        )
        assert pinned == old_build

        # A job requiring x waits: the old worker asks for work but has no tags.
        tagged = submit(
            coordinator, str(KEYFRAMES), *JOB, "--requires", "x", "--name", "x"
        )

        def warned() -> str | None:
            out = dusk(coordinator, "status", str(tagged)).stdout
            return out if "lack x" in out else None

        wait_until("the tagged job to say no worker has x", warned, timeout=60)
        assert coordinator.job(tagged)["tasks"]["done"] == 0

        # An EXR job waits too, even once the old worker is idle: it writes
        # PNG only, and says so by leaving out the formats feature.
        exr = submit(coordinator, str(KEYFRAMES), *EXR_JOB, "--name", "exr")
        wait_until(
            "the old worker to finish its job",
            lambda: coordinator.job(untagged)["state"] == "done",
            timeout=300,
        )
        wait_until(
            "the EXR job to say no worker can write it",
            lambda: "older than output formats"
            in (coordinator.job(exr)["warning"] or ""),
            timeout=60,
        )
        time.sleep(3)  # the idle old worker asks again meanwhile
        assert coordinator.job(exr)["tasks"]["done"] == 0

        # A current worker with --tags x joins the same coordinator; it takes
        # the tagged job and none of the old build's.
        new.start()
        new_build = wait_until("the new worker to start", lambda: logged_build(new))
        assert new_build != old_build, "the two releases' renderer builds differ"
        for job in (untagged, tagged, exr):
            wait_until(
                f"job {job}",
                lambda job=job: coordinator.job(job)["state"] == "done",
                timeout=300,
            )
        # Both workers were heard from: one of the old job's build, one other.
        assert coordinator.job(untagged)["workers"] == {
            "compatible": 1,
            "other_build": 1,
            "missing_tags": 0,
        }
        status = dusk(coordinator, "status", str(untagged)).stdout
        assert f"build    {old_build}" in status, status
        for job in (untagged, tagged, exr):
            dusk(coordinator, "fetch", str(job), "--out", str(tmp_path / f"job{job}"))
        untagged_status, tagged_status = (
            coordinator.job(untagged),
            coordinator.job(tagged),
        )
    finally:
        old.kill(signal.SIGTERM)
        new.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)

    assert untagged_status["build"] == old_build
    assert tagged_status["build"] == new_build
    assert untagged_status["tasks"]["done"] == tagged_status["tasks"]["done"] == TASKS
    assert uploads(old) == [untagged] * TASKS, "the old worker rendered only its job"
    assert sorted(uploads(new)) == sorted(
        [tagged] * TASKS + [exr] * EXR_TASKS
    ), "the new worker rendered the tagged job and the EXR one"
    assert old.proc is not None and old.proc.returncode == 0, old.log.read_text()
    old_log = old.log.read_text()
    assert " ERROR " not in old_log and " WARN " not in old_log, old_log

    animate_locally(KEYFRAMES, tmp_path / "local", FRAMES, SIZE)
    local = files(tmp_path / "local")
    assert sorted(local) == ["0000.png", "0003.png", "0006.png", "0009.png"]
    assert files(tmp_path / f"job{untagged}") == local
    assert files(tmp_path / f"job{tagged}") == local
    animate_locally(
        KEYFRAMES,
        tmp_path / "hdr",
        "3",
        SIZE,
        "--hdr",
        str(tmp_path / "hdr" / "%04d.exr"),
    )
    fetched = tmp_path / f"job{exr}" / "0003.exr"
    assert fetched.read_bytes() == (tmp_path / "hdr" / "0003.exr").read_bytes()
