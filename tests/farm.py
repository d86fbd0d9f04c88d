"""Real farm processes for the end-to-end tests: a coordinator (or several
replicas of one over PostgreSQL and S3), workers and the `dusk` client, on
loopback ports, each stopped by the test that started it.

The binaries come from `DUSK_BIN` (the Makefile points it at the test
profile's build, which `make unit` has already compiled); the client is the
`dusk` command installed in this Python's virtual environment.
"""

from __future__ import annotations

import os
import resource
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import requests

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(os.environ.get("DUSK_BIN", ROOT / "target" / "debug"))
DUSK = Path(sys.executable).parent / "dusk"


def free_port() -> int:
    """A loopback port nobody listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_until(
    what: str, ready: Any, timeout: float = 120.0, poll: float = 0.05
) -> Any:
    """Polls `ready()` until it returns something truthy."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = ready()
        if value:
            return value
        time.sleep(poll)
    raise TimeoutError(f"timed out after {timeout} s waiting for {what}")


@dataclass
class Coordinator:
    """A `dusk-coordinator` with its own data folder. `args` and `env` are
    added to its command line and environment; token files, when given,
    are passed as --client-token-file / --worker-token-file (replicas of
    one farm share them), else the tokens are DATA/client.token and
    DATA/worker.token. `start()` may be called again after `kill()`: same
    data folder, same port."""

    data: Path
    port: int = 0
    args: list[str] = field(default_factory=list)
    env: dict[str, str] = field(default_factory=dict)
    client_token_file: Path | None = None
    worker_token_file: Path | None = None
    #: The process's open-file limit (soft and hard), if lowered.
    nofile: int | None = None
    #: Where its log goes (default DATA/coordinator.log); elsewhere for a
    #: data folder on a disk that fills.
    log_file: Path | None = None
    proc: subprocess.Popen[str] | None = None
    url: str = ""

    @property
    def log(self) -> Path:
        return self.log_file or self.data / "coordinator.log"

    def start(self) -> Coordinator:
        self.data.mkdir(parents=True, exist_ok=True)
        tokens: list[str] = []
        if self.client_token_file is not None:
            tokens += ["--client-token-file", str(self.client_token_file)]
        if self.worker_token_file is not None:
            tokens += ["--worker-token-file", str(self.worker_token_file)]
        env = dict(os.environ, **self.env)
        for name in ("DUSK_CLIENT_TOKEN", "DUSK_WORKER_TOKEN", "DUSK_DATA"):
            env.pop(name, None)
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen(
                [
                    str(BIN / "dusk-coordinator"),
                    "--data",
                    str(self.data),
                    "--listen",
                    f"127.0.0.1:{self.port}",
                    *tokens,
                    *self.args,
                ],
                stdout=subprocess.PIPE,
                stderr=log,
                env=env,
                text=True,
                preexec_fn=self._limits if self.nofile is not None else None,
            )
        assert self.proc.stdout is not None
        address = self.proc.stdout.readline().strip()
        if not address:
            raise RuntimeError(f"coordinator did not start; see {self.log}")
        self.port = int(address.rsplit(":", 1)[1])
        self.url = f"http://{address}"
        return self

    def _limits(self) -> None:
        assert self.nofile is not None
        resource.setrlimit(resource.RLIMIT_NOFILE, (self.nofile, self.nofile))

    def token_file(self, role: str) -> Path:
        explicit = (
            self.client_token_file if role == "client" else self.worker_token_file
        )
        return explicit if explicit is not None else self.data / f"{role}.token"

    def token(self, role: str) -> str:
        return self.token_file(role).read_text().strip()

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def kill(self, sig: int = signal.SIGKILL) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(sig)
            self.proc.wait(timeout=30)

    def get(self, path: str, role: str = "client") -> requests.Response:
        return requests.get(self.url + path, headers=self.auth(role), timeout=30)

    def auth(self, role: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.token(role)}"}

    def job(self, job: int) -> dict[str, Any]:
        r = self.get(f"/v1/jobs/{job}")
        r.raise_for_status()
        return r.json()


def replica(
    root: Path,
    name: str,
    database: str,
    objects: str,
    s3_endpoint: str,
    s3_env: dict[str, str],
    args: Sequence[str] = (),
) -> Coordinator:
    """A replica of the farm in `root`: data folder `root/NAME`, the token
    files `root/client.token` and `root/worker.token` (the first replica to
    start creates them), the shared database and objects."""
    return Coordinator(
        root / name,
        args=[
            "--database",
            database,
            "--objects",
            objects,
            "--s3-endpoint",
            s3_endpoint,
            "--replica",
            name,
            *args,
        ],
        env=dict(s3_env),
        client_token_file=root / "client.token",
        worker_token_file=root / "worker.token",
    )


@dataclass
class Worker:
    """A single-threaded `dusk-worker` of `coordinator`, trying the
    `fallbacks` after it (`--coordinator URL1,URL2,...`); log and asset
    cache in `folder` (default: the coordinator's data folder)."""

    coordinator: Coordinator
    name: str
    threads: int = 1
    fallbacks: list[Coordinator] = field(default_factory=list)
    folder: Path | None = None
    args: list[str] = field(default_factory=list)
    #: Added to its environment (a test's fault injection).
    env: dict[str, str] = field(default_factory=dict)
    proc: subprocess.Popen[bytes] | None = None
    # Another build's folder of binaries (benchmarks compare builds).
    bin: Path | None = None

    @property
    def home(self) -> Path:
        return self.folder if self.folder is not None else self.coordinator.data

    @property
    def log(self) -> Path:
        return self.home / f"{self.name}.log"

    def start(self) -> Worker:
        env = dict(os.environ, RUST_LOG="info", **self.env)
        urls = ",".join(c.url for c in [self.coordinator, *self.fallbacks])
        self.home.mkdir(parents=True, exist_ok=True)
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen(
                [
                    str((self.bin or BIN) / "dusk-worker"),
                    "--coordinator",
                    urls,
                    "--token-file",
                    str(self.coordinator.token_file("worker")),
                    "--threads",
                    str(self.threads),
                    "--name",
                    self.name,
                    "--cache",
                    str(self.home / f"cache-{self.name}"),
                    *self.args,
                ],
                stdout=subprocess.DEVNULL,
                stderr=log,
                env=env,
            )
        return self

    def kill(self, sig: int = signal.SIGKILL) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(sig)
            self.proc.wait(timeout=60)


def client_command(
    coordinator: Coordinator, *args: str, fallbacks: Sequence[Coordinator] = ()
) -> tuple[list[str], dict[str, str]]:
    """The `dusk` command line and environment for `coordinator`, then the
    `fallbacks` (`--coordinator URL1,URL2,...`), with its client token."""
    env = dict(os.environ, DUSK_DATA=str(coordinator.data))
    env.pop("DUSK_COORDINATOR", None)
    env.pop("DUSK_TOKEN", None)
    urls = ",".join(c.url for c in [coordinator, *fallbacks])
    command = [str(DUSK), "--coordinator", urls]
    if coordinator.client_token_file is not None:
        command += ["--token-file", str(coordinator.client_token_file)]
    return [*command, *args], env


def dusk(
    coordinator: Coordinator,
    *args: str,
    check: bool = True,
    fallbacks: Sequence[Coordinator] = (),
) -> subprocess.CompletedProcess[str]:
    """Runs the `dusk` client against `coordinator` (then `fallbacks`)."""
    command, env = client_command(coordinator, *args, fallbacks=fallbacks)
    result = subprocess.run(
        command,
        env=env,
        check=False,
        capture_output=True,
        text=True,
        timeout=600,
    )
    if check and result.returncode != 0:
        raise AssertionError(
            f"dusk {' '.join(args)} failed:\n{result.stdout}\n{result.stderr}"
        )
    return result


def submit(
    coordinator: Coordinator, *args: str, fallbacks: Sequence[Coordinator] = ()
) -> int:
    """Submits through the client; the job id is the last line of output."""
    out = dusk(coordinator, "submit", *args, fallbacks=fallbacks).stdout
    return int(out.strip().splitlines()[-1])


def lease_as(coordinator: Coordinator, worker: str, build: str = "b") -> dict[str, Any]:
    """One lease by hand, as worker `worker` of `build`, without waiting
    (a job runs on the build that leased it first)."""
    r = requests.post(
        f"{coordinator.url}/v1/lease",
        json={"worker": worker, "build": build},
        headers=coordinator.auth("worker"),
        timeout=10,
    )
    r.raise_for_status()
    return r.json()


def upload_tile(
    coordinator: Coordinator,
    lease: dict[str, Any],
    body: bytes,
    epoch: int | None = None,
) -> requests.Response:
    """Uploads `body` as `lease`'s tile (under `epoch` if given), with
    placeholder timings and error sums."""
    return requests.put(
        f"{coordinator.url}/v1/tasks/{lease['task']}/tile",
        params={
            "epoch": lease["epoch"] if epoch is None else epoch,
            "wall_seconds": 1,
            "cpu_seconds": 1,
            "variance": 0,
            "pixels": 0,
            "passes": 1,
        },
        data=body,
        headers=coordinator.auth("worker"),
        timeout=60,
    )


def animate_locally(scene: Path, out: Path, frames: str, size: str, *args: str) -> None:
    """`dusk-render animate` of the same job: the reference farm frames must equal."""
    subprocess.run(
        [
            str(BIN / "dusk-render"),
            "animate",
            str(scene),
            "--out",
            str(out / "%04d.png"),
            "--frames",
            frames,
            "--size",
            size,
            "--quiet",
            *args,
        ],
        check=True,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
    )


def render_still(scene: Path, out: Path, size: str) -> None:
    """`dusk-render` of a still scene."""
    subprocess.run(
        [
            str(BIN / "dusk-render"),
            str(scene),
            "-o",
            str(out),
            "--size",
            size,
            "--quiet",
        ],
        check=True,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
    )


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.png"))}
