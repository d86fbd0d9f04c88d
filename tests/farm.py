"""Real farm processes for the end-to-end tests: a coordinator, workers and
the `dusk` client, on loopback ports, each stopped by the test that started
it.

The binaries come from `DUSK_BIN` (the Makefile points it at the test
profile's build, which `make unit` has already compiled); the client is the
`dusk` command installed in this Python's virtual environment.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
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
    data: Path
    port: int = 0
    args: list[str] = field(default_factory=list)
    proc: subprocess.Popen[str] | None = None
    url: str = ""

    def start(self) -> Coordinator:
        self.data.mkdir(parents=True, exist_ok=True)
        with open(self.data / "coordinator.log", "a") as log:
            self.proc = subprocess.Popen(
                [
                    str(BIN / "dusk-coordinator"),
                    "--data",
                    str(self.data),
                    "--listen",
                    f"127.0.0.1:{self.port}",
                    *self.args,
                ],
                stdout=subprocess.PIPE,
                stderr=log,
                text=True,
            )
        assert self.proc.stdout is not None
        address = self.proc.stdout.readline().strip()
        if not address:
            raise RuntimeError(
                f"coordinator did not start; see {self.data / 'coordinator.log'}"
            )
        self.port = int(address.rsplit(":", 1)[1])
        self.url = f"http://{address}"
        return self

    def token(self, role: str) -> str:
        return (self.data / f"{role}.token").read_text().strip()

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


@dataclass
class Worker:
    coordinator: Coordinator
    name: str
    threads: int = 1
    proc: subprocess.Popen[bytes] | None = None

    @property
    def log(self) -> Path:
        return self.coordinator.data / f"{self.name}.log"

    def start(self) -> Worker:
        env = dict(os.environ, RUST_LOG="info")
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen(
                [
                    str(BIN / "dusk-worker"),
                    "--coordinator",
                    self.coordinator.url,
                    "--token-file",
                    str(self.coordinator.data / "worker.token"),
                    "--threads",
                    str(self.threads),
                    "--name",
                    self.name,
                    "--cache",
                    str(self.coordinator.data / f"cache-{self.name}"),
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


def dusk(
    coordinator: Coordinator, *args: str, check: bool = True
) -> subprocess.CompletedProcess[str]:
    """Runs the `dusk` client against `coordinator`."""
    env = dict(os.environ, DUSK_DATA=str(coordinator.data))
    env.pop("DUSK_COORDINATOR", None)
    env.pop("DUSK_TOKEN", None)
    result = subprocess.run(
        [str(DUSK), "--coordinator", coordinator.url, *args],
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


def submit(coordinator: Coordinator, *args: str) -> int:
    """Submits through the client; the job id is the last line of output."""
    return int(dusk(coordinator, "submit", *args).stdout.strip().splitlines()[-1])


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
