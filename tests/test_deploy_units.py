"""Checks of the bare-metal deployment files without a running systemd or
Prometheus (deploy/README.md, "A farm of 10 to 100 machines").

deploy/systemd/: the units pass `systemd-analyze verify` (which reports a
misspelt directive or a bad value only as a warning and still exits 0, so
every line it prints counts, bar the one saying that /usr/local/bin/dusk-*
is not installed here; a deliberately broken copy shows that this fails),
score as well-sandboxed in `systemd-analyze security --offline`, explain
every directive in a comment, carry the hardening and stop behaviour they
claim, pass only flags and variables the binaries know, and the worker's
stop helper finishes a tile and then gives it back as the unit says. The
units' command lines, with systemd's substitutions done by the test (the
tokens and certificate in credential directories made as systemd makes
them), run a small farm over HTTPS that renders a job.

deploy/monitoring/: alerts.yml is a Prometheus rule file whose expressions
use only metrics and labels the coordinator exports (parsed from
coordinator/src/metrics.rs and coordinator/API.md; a misspelt name is shown
to fail), with the job names prometheus.yml scrapes; with promtool (Debian's
`prometheus` package; or DUSK_PROMTOOL=PATH) also `promtool check rules`,
`promtool check config` and the cases in alerts.test.yml.

Runs in about ten seconds; needs systemd-analyze for the unit checks (they
skip without it) and the built binaries for the flag checks and the farm
(DUSK_BIN, as the other tests).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import requests
import yaml
from farm import DUSK, free_port, wait_until
from test_tls import make_pki

ROOT = Path(__file__).resolve().parent.parent
SYSTEMD = ROOT / "deploy" / "systemd"
MONITORING = ROOT / "deploy" / "monitoring"
BIN = Path(os.environ.get("DUSK_BIN", ROOT / "target" / "debug"))
README = ROOT / "deploy" / "README.md"

COORDINATOR = SYSTEMD / "dusk-coordinator.service"
WORKER = SYSTEMD / "dusk-worker.service"
TEMPLATE = SYSTEMD / "dusk-worker@.service"
TLS_DROP_IN = SYSTEMD / "dusk-coordinator.service.d" / "tls.conf"
UNITS = (COORDINATOR, WORKER, TEMPLATE)
# What systemd-analyze verifies: the template through an instance (the
# template itself is found beside it); the coordinator with its drop-in
# directory, which systemd-analyze reads from beside the unit.
VERIFY_NAMES = (
    "dusk-coordinator.service",
    "dusk-worker.service",
    "dusk-worker@1.service",
)

# The one message allowed: the binaries are not installed on this machine.
NOT_INSTALLED = re.compile(
    r"^[\w@.-]+\.service: Command /usr/local/bin/dusk-(coordinator|worker) "
    r"is not executable: No such file or directory$"
)


# --- Unit files ------------------------------------------------------------


@dataclass(frozen=True)
class Directive:
    section: str
    key: str
    value: str
    line: int
    explained: bool


def parse_unit(path: Path) -> list[Directive]:
    """The directives of a unit file, continuation lines joined, each with
    whether a comment (or the same key, repeated) stands right above it."""
    out: list[Directive] = []
    section = ""
    previous = ""  # "comment", "blank", "section" or the key of a directive
    lines = path.read_text().splitlines()
    i = 0
    while i < len(lines):
        raw = lines[i]
        text = raw.strip()
        number = i + 1
        i += 1
        if not text:
            previous = "blank"
        elif text[0] in "#;":
            previous = "comment"
        elif text.startswith("["):
            assert text.endswith("]"), f"{path.name}:{number}: {raw}"
            section = text[1:-1]
            previous = "section"
        else:
            key, sep, value = text.partition("=")
            assert sep, f"{path.name}:{number}: not KEY=VALUE: {raw}"
            while value.endswith("\\") and i < len(lines):
                value = value[:-1] + " " + lines[i].strip()
                i += 1
            key = key.strip()
            explained = previous in ("comment", key)
            out.append(Directive(section, key, value.strip(), number, explained))
            previous = key
    return out


def values(directives: Sequence[Directive], key: str) -> list[str]:
    return [d.value for d in directives if d.key == key]


def one(directives: Sequence[Directive], key: str) -> str:
    found = values(directives, key)
    assert len(found) == 1, f"{key}= given {len(found)} times: {found}"
    return found[0]


def seconds(span: str) -> float:
    """A systemd time span ("660s", "10min", "5min 20s", "90") in seconds."""
    units = {"": 1, "s": 1, "sec": 1, "m": 60, "min": 60, "h": 3600, "ms": 0.001}
    total = 0.0
    for number, unit in re.findall(r"(\d+(?:\.\d+)?)\s*([a-z]*)", span):
        total += float(number) * units[unit]
    return total


def systemd_analyze() -> str:
    found = shutil.which("systemd-analyze")
    if found is None:
        pytest.skip(
            "systemd-analyze is not installed (Debian: apt-get install systemd)"
        )
    return found


def verify(folder: Path, names: Sequence[str] = VERIFY_NAMES) -> list[str]:
    """What `systemd-analyze verify` reports about the units in `folder`,
    bar the binaries not being installed here: empty when they are fine."""
    proc = subprocess.run(
        [systemd_analyze(), "verify", "--man=no", *(str(folder / n) for n in names)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    lines = [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
    problems = [line for line in lines if not NOT_INSTALLED.match(line)]
    if proc.returncode != 0 and len(problems) == 0 and len(lines) == 0:
        problems.append(
            f"systemd-analyze verify exited {proc.returncode} saying nothing"
        )
    return problems


def copy_units(target: Path) -> Path:
    shutil.copytree(SYSTEMD, target)
    return target


def test_units_pass_systemd_analyze_verify() -> None:
    assert verify(SYSTEMD) == []


@pytest.mark.parametrize(
    ("path", "good", "bad", "message"),
    [
        (COORDINATOR, "ProtectSystem=strict", "ProtectSytem=strict", "Unknown key"),
        (WORKER, "ProtectHome=yes", "ProtectHome=yess", "Failed to parse"),
        (TEMPLATE, "KillMode=mixed", "KillMode=mixd", "Failed to parse"),
        (
            TLS_DROP_IN,
            "LoadCredential=tls.key",
            "LoadCredentail=tls.key",
            "Unknown key",
        ),
    ],
    ids=["misspelt-key", "bad-boolean", "bad-kill-mode", "misspelt-key-in-drop-in"],
)
def test_verify_fails_on_a_broken_copy(
    tmp_path: Path, path: Path, good: str, bad: str, message: str
) -> None:
    folder = copy_units(tmp_path / "systemd")
    broken = folder / path.relative_to(SYSTEMD)
    lines = broken.read_text().splitlines(keepends=True)
    at = [n for n, line in enumerate(lines) if line.startswith(good)]
    assert len(at) == 1, f"{good} in {path.name}"
    lines[at[0]] = lines[at[0]].replace(good, bad)
    broken.write_text("".join(lines))
    problems = verify(folder)
    assert any(message in p and broken.name in p for p in problems), problems


def test_units_are_sandboxed_per_systemd_analyze_security(tmp_path: Path) -> None:
    analyze = systemd_analyze()
    for unit in UNITS:
        proc = subprocess.run(
            [analyze, "security", "--offline=true", "--no-pager", str(unit)],
            capture_output=True,
            text=True,
            timeout=60,
        )
        found = re.search(r"Overall exposure level for \S+: (\d+\.\d+)", proc.stdout)
        if found is None:
            pytest.skip(
                f"systemd-analyze security --offline does not work here: {proc.stderr}"
            )
        # 0 is fully locked down, 10 not at all; systemd calls < 2 "OK".
        assert float(found.group(1)) <= 2.0, proc.stdout


@pytest.mark.parametrize("path", [*UNITS, TLS_DROP_IN], ids=lambda p: p.name)
def test_every_directive_is_explained(path: Path) -> None:
    unexplained = [
        f"{path.name}:{d.line}: {d.key}" for d in parse_unit(path) if not d.explained
    ]
    assert unexplained == []


HARDENING = {
    "DynamicUser": "yes",
    "ProtectSystem": "strict",
    "ProtectHome": "yes",
    "PrivateTmp": "yes",
    "NoNewPrivileges": "yes",
    "PrivateDevices": "yes",
    "CapabilityBoundingSet": "",
    "UMask": "0077",
    "Type": "exec",
    "Restart": "always",
    "After": "network-online.target",
    "Wants": "network-online.target",
    "WantedBy": "multi-user.target",
}


@pytest.mark.parametrize("path", UNITS, ids=lambda p: p.name)
def test_units_are_hardened_and_restart(path: Path) -> None:
    unit = parse_unit(path)
    for key, value in HARDENING.items():
        assert one(unit, key) == value, key
    assert seconds(one(unit, "RestartSec")) >= 1
    # Tokens come as credentials, and every credential ExecStart reads is loaded.
    loaded = {
        v.split(":", 1)[0]: v.split(":", 1)[1] for v in values(unit, "LoadCredential")
    }
    exec_start = one(unit, "ExecStart")
    used = set(re.findall(r"\$\{CREDENTIALS_DIRECTORY\}/([\w.-]+)", exec_start))
    assert used and used <= set(loaded), (used, loaded)
    assert all(src.startswith("/etc/dusk/") for src in loaded.values())
    args = shlex.split(exec_start)
    assert args[0].startswith("/usr/local/bin/dusk-")
    # The one writable place is the unit's own managed directory.
    if path == COORDINATOR:
        state = one(unit, "StateDirectory")
        assert args[args.index("--data") + 1] == f"/var/lib/{state}"
        assert "CacheDirectory" not in {d.key for d in unit}
    else:
        cache = one(unit, "CacheDirectory")
        assert args[args.index("--cache") + 1] == f"/var/cache/{cache}"
        assert one(unit, "User") == "dusk-worker", "shared by every worker unit"


def abandoned_exit() -> int:
    """The worker's exit status after a second signal (worker/src/shutdown.rs)."""
    text = (ROOT / "worker" / "src" / "shutdown.rs").read_text()
    found = re.search(r"pub const ABANDONED_EXIT: i32 = (\d+);", text)
    assert found is not None
    return int(found.group(1))


def stop_helper(unit: Sequence[Directive]) -> tuple[list[str], int]:
    """The worker's ExecStop as argv (systemd's "$$" undone, the "-" prefix
    dropped) and the grace it gives a tile, in seconds."""
    value = one(unit, "ExecStop")
    assert value.startswith("-"), "a failing helper must not fail the unit"
    argv = shlex.split(value[1:].replace("$$", "$"))
    assert argv[:2] == ["/bin/sh", "-c"] and len(argv) == 3
    grace = re.findall(r"\btimeout (\d+) ", argv[2])
    assert len(grace) == 1, argv[2]
    return argv, int(grace[0])


@pytest.mark.parametrize("path", [WORKER, TEMPLATE], ids=lambda p: p.name)
def test_worker_stop_gives_a_tile_time_then_gives_it_back(path: Path) -> None:
    unit = parse_unit(path)
    _, grace = stop_helper(unit)
    assert grace >= 300, "a tile may take minutes"
    # Each stop phase is bounded by TimeoutStopSec: the helper must end by
    # itself first, so that systemd then sends KillSignal, not SIGKILL.
    assert seconds(one(unit, "TimeoutStopSec")) > grace
    assert one(unit, "KillMode") == "mixed"
    # The second signal: any the worker handles (ctrlc: SIGINT, SIGTERM, SIGHUP).
    assert one(unit, "KillSignal") in ("SIGINT", "SIGTERM", "SIGHUP")
    assert str(abandoned_exit()) in one(unit, "SuccessExitStatus").split()


# A stand-in for dusk-worker's signal handling (worker/README.md, "Stopping"):
# the first signal finishes the tile (FINISH seconds) and exits 0, a second
# gives it back and exits 130.
STUB = """
import signal, sys, time
finish = float(sys.argv[1])
signals = []
def on_signal(number, frame):
    signals.append(number)
    if len(signals) > 1:
        print("released", flush=True)
        sys.exit(130)
for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
    signal.signal(s, on_signal)
print("rendering", flush=True)
while not signals:
    time.sleep(0.01)
end = time.monotonic() + finish
while time.monotonic() < end:
    time.sleep(0.01)
print("uploaded", flush=True)
"""


@contextmanager
def stub_worker(finish: float) -> Iterator[subprocess.Popen[str]]:
    proc = subprocess.Popen(
        [sys.executable, "-c", STUB, str(finish)], stdout=subprocess.PIPE, text=True
    )
    # Reaped as soon as it exits, as systemd reaps the worker: a zombie
    # would still count as running for the helper's `tail --pid`.
    threading.Thread(target=proc.wait, daemon=True).start()
    try:
        assert proc.stdout is not None and proc.stdout.readline() == "rendering\n"
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)


def run_helper(argv: Sequence[str], mainpid: int | None) -> float:
    env = {k: v for k, v in os.environ.items() if k != "MAINPID"}
    if mainpid is not None:
        env["MAINPID"] = str(mainpid)
    start = time.monotonic()
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0, proc.stderr
    return time.monotonic() - start


def test_worker_stop_helper_finishes_the_tile_or_gives_it_back() -> None:
    unit = parse_unit(WORKER)
    argv, grace = stop_helper(unit)

    def helper(seconds: int) -> list[str]:
        """The same helper with a grace of `seconds` instead of minutes."""
        return [*argv[:2], argv[2].replace(f"timeout {grace} ", f"timeout {seconds} ")]

    # A tile that finishes within the grace: uploaded, exit 0, one signal.
    # (`tail --pid` looks once a second.)
    with stub_worker(finish=0.3) as worker:
        took = run_helper(helper(5), worker.pid)
        assert worker.wait(timeout=5) == 0
        assert worker.stdout is not None and worker.stdout.read() == "uploaded\n"
        assert took < 2.5, "the helper returns once the worker is gone"

    # One that does not: the helper gives up after the grace with the worker
    # still rendering; systemd then sends KillSignal, the second signal.
    with stub_worker(finish=60) as worker:
        took = run_helper(helper(1), worker.pid)
        assert 0.9 < took < 10 and worker.poll() is None
        worker.send_signal(getattr(signal, one(unit, "KillSignal")))
        status = worker.wait(timeout=5)
        assert worker.stdout is not None and worker.stdout.read() == "released\n"
        assert str(status) in one(unit, "SuccessExitStatus").split()

    # The worker already gone (systemd leaves MAINPID unset), or its PID stale.
    assert run_helper(helper(5), None) < 1
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    assert run_helper(helper(5), gone.pid) < 1


def test_template_differs_from_the_single_worker_only_by_instance() -> None:
    def normalised(path: Path) -> list[tuple[str, str, str]]:
        out = []
        for d in parse_unit(path):
            if d.value == "-/etc/dusk/worker-%i.env":
                continue  # the template's per-instance environment
            value = d.value.replace("%H-%i", "%H").replace("worker %i", "worker")
            out.append((d.section, d.key, value))
        return out

    assert normalised(TEMPLATE) == normalised(WORKER)
    assert "--name %H-%i" in one(parse_unit(TEMPLATE), "ExecStart")


def help_text(binary: str) -> str:
    path = BIN / binary
    if not path.exists():
        pytest.skip(f"{path} is not built (cargo build --workspace --bins)")
    return subprocess.run(
        [str(path), "--help"], capture_output=True, text=True, check=True, timeout=30
    ).stdout


def known_variables(help: str) -> set[str]:
    """The variables a binary's --help says it reads."""
    return set(re.findall(r"\[env: ([A-Z0-9_]+)=", help)) | set(
        re.findall(r"\b(AWS_[A-Z_]+|DUSK_[A-Z_]+)\b", help)
    )


def env_file_keys(path: Path) -> list[str]:
    """The variables an example environment file sets or shows (commented)."""
    return re.findall(r"^#?([A-Z][A-Z0-9_]*)=", path.read_text(), re.MULTILINE)


@pytest.mark.parametrize(
    ("units", "binary", "example"),
    [
        ((COORDINATOR, TLS_DROP_IN), "dusk-coordinator", "coordinator.env.example"),
        ((WORKER, TEMPLATE), "dusk-worker", "worker.env.example"),
    ],
    ids=["coordinator", "worker"],
)
def test_units_pass_only_flags_and_variables_the_binaries_know(
    units: Sequence[Path], binary: str, example: str
) -> None:
    help = help_text(binary)
    flags = set(re.findall(r"(--[a-z][a-z0-9-]*)", help))
    # Variables of the units' own: expanded in ExecStart, defaulted in the unit.
    own: set[str] = set()
    for path in units:
        unit = parse_unit(path)
        for exec_start in values(unit, "ExecStart"):
            used = {f for f in shlex.split(exec_start) if f.startswith("--")}
            assert used <= flags, f"{path.name}: {used - flags} not in {binary} --help"
            referenced = set(re.findall(r"\$\{?([A-Z_]+)\}?", exec_start))
            own |= referenced - {"CREDENTIALS_DIRECTORY"}
        for environment in values(unit, "Environment"):
            for name in re.findall(r"(?:^|\s)([A-Z_]+)=", environment):
                assert name in known_variables(help) | own, f"{path.name}: {name}"
    defaults = {
        name
        for path in units
        for environment in values(parse_unit(path), "Environment")
        for name in re.findall(r"(?:^|\s)([A-Z_]+)=", environment)
    }
    assert own <= defaults, f"ExecStart variables without a default: {own - defaults}"
    known = known_variables(help) | own | {"RUST_LOG"}
    keys = env_file_keys(SYSTEMD / example)
    assert keys and set(keys) <= known, f"{example}: {set(keys) - known}"
    # The example file's uncommented settings are none the unit must set
    # (a credential path) and none that would beat the token files.
    text = (SYSTEMD / example).read_text()
    for name in (
        "DUSK_TLS_CERT",
        "DUSK_TLS_KEY",
        "DUSK_CLIENT_TOKEN",
        "DUSK_WORKER_TOKEN",
    ):
        assert not re.search(rf"^{name}=", text, re.MULTILINE), name


def expand(
    unit: Sequence[Directive],
    env: dict[str, str],
    specifiers: dict[str, str],
    paths: dict[str, str],
) -> list[str]:
    """ExecStart as systemd would run it: specifiers (%H, %i, %d) and
    variables (${X}: one argument; $X: split at spaces) substituted, with
    the installed paths (`paths`) moved to where this test keeps them."""
    line = re.sub(
        r"%([a-zA-Z])", lambda m: specifiers[m.group(1)], one(unit, "ExecStart")
    )
    argv: list[str] = []
    for word in shlex.split(line):
        if re.fullmatch(r"\$[A-Z_]+", word):
            argv += env.get(word[1:], "").split()
            continue
        word = re.sub(r"\$\{([A-Z_]+)\}", lambda m: env[m.group(1)], word)
        for installed, here in paths.items():
            word = word.replace(installed, here)
        argv.append(word)
    return argv


def unit_environment(
    paths: Sequence[Path], specifiers: dict[str, str]
) -> dict[str, str]:
    """The variables the units' Environment= lines set, drop-ins last."""
    env: dict[str, str] = {}
    for path in paths:
        for value in values(parse_unit(path), "Environment"):
            for item in shlex.split(value):
                name, _, setting = item.partition("=")
                env[name] = re.sub(
                    r"%([a-zA-Z])", lambda m: specifiers[m.group(1)], setting
                )
    return env


def credentials(
    folder: Path, unit_files: Sequence[Path], sources: dict[str, Path]
) -> Path:
    """A credentials directory as systemd makes one: the LoadCredential=
    files copied read-only (`sources` maps their /etc paths to stand-ins)."""
    folder.mkdir()
    for path in unit_files:
        for value in values(parse_unit(path), "LoadCredential"):
            name, source = value.split(":", 1)
            copy = folder / name
            shutil.copyfile(sources[source], copy)
            copy.chmod(0o400)
    folder.chmod(0o500)
    return folder


def test_the_units_command_lines_run_a_farm_over_https(tmp_path: Path) -> None:
    """The coordinator's ExecStart with the TLS drop-in and a worker
    template's, run with systemd's substitutions done here (the tokens and
    the certificate in credential directories, the state and cache in
    tmp_path), render a job for the client; the worker is named HOST-1 in
    the metrics, which the worker token (Prometheus's) may read; the stop
    helper stops the idle worker at once and SIGTERM the coordinator."""

    for binary in ("dusk-coordinator", "dusk-worker"):
        if not (BIN / binary).exists():
            pytest.skip(f"{BIN / binary} is not built (cargo build --workspace --bins)")

    host = socket.gethostname()
    pki = make_pki(tmp_path / "pki", "test farm")
    etc = tmp_path / "etc"
    etc.mkdir()
    tokens = {"client": etc / "client.token", "worker": etc / "worker.token"}
    for role, path in tokens.items():
        path.write_text(f"{role}-{os.urandom(8).hex()}\n")
    sources = {
        "/etc/dusk/client.token": tokens["client"],
        "/etc/dusk/worker.token": tokens["worker"],
        "/etc/dusk/tls/farm.pem": pki.cert,
        "/etc/dusk/tls/farm.key": pki.key,
    }
    base = {"PATH": os.environ["PATH"], "HOME": str(tmp_path), "RUST_LOG": "info"}
    processes: list[subprocess.Popen[bytes]] = []
    try:
        # The coordinator, as the unit and tls.conf start it.
        files = [COORDINATOR, TLS_DROP_IN]
        creds = credentials(tmp_path / "coordinator-creds", files, sources)
        specifiers = {"H": host, "d": str(creds)}
        port = free_port()
        env = {
            **base,
            **unit_environment(files, specifiers),
            "CREDENTIALS_DIRECTORY": str(creds),
            # What /etc/dusk/coordinator.env would say on a one-machine test.
            "DUSK_LISTEN": f"127.0.0.1:{port}",
        }
        paths = {
            "/usr/local/bin/": f"{BIN}/",
            "/var/lib/dusk-coordinator": str(tmp_path / "state"),
        }
        argv = expand(parse_unit(COORDINATOR), env, specifiers, paths)
        with open(tmp_path / "coordinator.log", "wb") as log:
            coordinator = subprocess.Popen(argv, env=env, stdout=log, stderr=log)
        processes.append(coordinator)
        url = f"https://127.0.0.1:{port}"
        wait_until(
            "the coordinator",
            lambda: (tmp_path / "state" / "address").exists(),
            timeout=60,
        )
        assert (tmp_path / "state" / "address").read_text() == f"{url}\n"

        # A worker of the template, instance 1, as worker.env would set it up.
        creds = credentials(tmp_path / "worker-creds", [TEMPLATE], sources)
        specifiers = {"H": host, "i": "1", "d": str(creds)}
        env = {
            **base,
            **unit_environment([TEMPLATE], specifiers),
            "CREDENTIALS_DIRECTORY": str(creds),
            "DUSK_COORDINATOR": url,
            "DUSK_CA_FILE": str(pki.ca),
            "DUSK_WORKER_OPTS": "--threads 1",
        }
        paths = {
            "/usr/local/bin/": f"{BIN}/",
            "/var/cache/dusk-worker": str(tmp_path / "cache"),
        }
        argv = expand(parse_unit(TEMPLATE), env, specifiers, paths)
        with open(tmp_path / "worker.log", "wb") as log:
            worker = subprocess.Popen(argv, env=env, stdout=log, stderr=log)
        processes.append(worker)

        client = [
            str(DUSK),
            "--coordinator",
            url,
            "--token-file",
            str(tokens["client"]),
        ]
        submitted = subprocess.run(
            [
                *client,
                "--ca-file",
                str(pki.ca),
                "submit",
                str(ROOT / "scenes" / "keyframes.json"),
                "--frames",
                "0",
                "--size",
                "32x32",
                "--tile",
                "16",
                "--wait",
                "-q",
            ],
            capture_output=True,
            text=True,
            timeout=120,
            env=base,
        )
        assert submitted.returncode == 0, (
            submitted.stderr + (tmp_path / "worker.log").read_text()
        )
        metrics = requests.get(
            f"{url}/metrics",
            headers={"Authorization": f"Bearer {tokens['worker'].read_text().strip()}"},
            verify=str(pki.ca),
            timeout=30,
        )
        assert metrics.status_code == 200
        assert f'dusk_worker_tiles_total{{worker="{host}-1"}} 4' in metrics.text

        # systemctl stop: the ExecStop helper; the idle worker exits 0 at once
        # (reaped at once, as systemd would).
        threading.Thread(target=worker.wait, daemon=True).start()
        took = run_helper(stop_helper(parse_unit(TEMPLATE))[0], worker.pid)
        assert worker.wait(timeout=10) == 0 and took < 3
        coordinator.send_signal(
            getattr(signal, one(parse_unit(COORDINATOR), "KillSignal"))
        )
        assert coordinator.wait(timeout=30) == 0
    finally:
        for proc in processes:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)


# --- Alert rules ---------------------------------------------------------

RULES = MONITORING / "alerts.yml"
PROMETHEUS = MONITORING / "prometheus.yml"
BLACKBOX = MONITORING / "blackbox.yml"
ALERT_TESTS = MONITORING / "alerts.test.yml"

# Labels Prometheus adds to every scraped series, and the series it makes
# itself or gets from the blackbox exporter (prometheus.yml).
TARGET_LABELS = {"job", "instance"}
OTHER_METRICS: dict[str, set[str]] = {"up": set(), "probe_success": set()}
AGGREGATIONS = {
    "sum", "min", "max", "avg", "count", "group", "stddev", "stdvar",
    "topk", "bottomk", "quantile", "count_values",
}  # fmt: skip
FUNCTIONS = {
    "abs", "absent", "absent_over_time", "avg_over_time", "ceil", "changes",
    "clamp", "clamp_max", "clamp_min", "count_over_time", "delta", "deriv",
    "floor", "histogram_quantile", "holt_winters", "idelta", "increase",
    "irate", "label_join", "label_replace", "last_over_time", "ln", "log2",
    "log10", "max_over_time", "min_over_time", "predict_linear",
    "present_over_time", "quantile_over_time", "rate", "resets", "round",
    "scalar", "sort", "sort_desc", "sqrt", "stddev_over_time",
    "stdvar_over_time", "sum_over_time", "time", "timestamp", "vector",
}  # fmt: skip
GROUPING = {"by", "without", "on", "ignoring", "group_left", "group_right"}
KEYWORDS = {"and", "or", "unless", "bool", "offset"}

TOKEN = re.compile(
    r"""(?P<braces>\{[^{}]*\})
      |(?P<range>\[[^\]]*\])
      |(?P<string>"(?:\\.|[^"\\])*")
      |(?P<number>\d+(?:\.\d+)?(?:ms|[smhdwy])?)
      |(?P<ident>[A-Za-z_:][A-Za-z0-9_:]*)
      |(?P<other>\S)""",
    re.VERBOSE,
)
MATCHER = re.compile(r'\s*([A-Za-z_]\w*)\s*(=~|!~|!=|=)\s*"((?:\\.|[^"\\])*)"\s*,?')


@dataclass(frozen=True)
class Exported:
    """What the coordinator's /metrics has: each metric with its labels, and
    the values of the `state` labels."""

    labels: dict[str, set[str]]
    states: dict[str, set[str]]


def exported() -> Exported:
    source = (ROOT / "coordinator" / "src" / "metrics.rs").read_text()
    in_code = set(re.findall(r'"(dusk_[a-z_]+)",\s*"(?:gauge|counter)"', source))
    api = (ROOT / "coordinator" / "API.md").read_text()
    metrics = api[api.index("## Metrics") :]
    labels: dict[str, set[str]] = {}
    for name, kind, label_cell in re.findall(
        r"^\| `(dusk_[a-z_]+)` \| (gauge|counter) \|(.*)\|$", metrics, re.MULTILINE
    ):
        found = re.match(r"\s*`(\w+)`", label_cell)
        labels[name] = {found.group(1)} if found else set()
    assert (
        in_code and set(labels) == in_code
    ), "API.md's Metrics table and metrics.rs differ"
    assert "dusk_tasks{{state=" in source and "dusk_jobs{{state=" in source
    model = (ROOT / "coordinator" / "src" / "store" / "model.rs").read_text()
    task_states = set(re.findall(r'Self::\w+ => "(\w+)"', model))
    job_list = re.search(r"^- `state`: (.*?)\.$", api, re.MULTILINE | re.DOTALL)
    assert job_list is not None
    job_states = set(re.findall(r"`(\w+)`", job_list.group(1)))
    assert {"queued", "leased", "done", "failed"} <= task_states
    assert {"running", "failed", "cancelled"} <= job_states
    return Exported(labels, {"dusk_tasks": task_states, "dusk_jobs": job_states})


def scrape_jobs() -> set[str]:
    config = yaml.safe_load(PROMETHEUS.read_text())
    return {job["job_name"] for job in config["scrape_configs"]}


def expr_problems(expr: str, known: Exported, jobs: set[str]) -> list[str]:
    """What in a PromQL expression is not something the farm exports: unknown
    metrics, labels, label values, jobs and functions."""
    metrics = {**known.labels, **OTHER_METRICS}
    tokens = [(m.lastgroup, m.group()) for m in TOKEN.finditer(expr)]
    problems: list[str] = []
    used: list[str] = []
    grouping: set[str] = set()
    i = 0
    while i < len(tokens):
        kind, text = tokens[i]
        following = tokens[i + 1] if i + 1 < len(tokens) else ("", "")
        i += 1
        if kind != "ident":
            continue
        if text in GROUPING:
            if following[1] == "(":
                while i < len(tokens) and tokens[i][1] != ")":
                    if tokens[i][0] == "ident":
                        grouping.add(tokens[i][1])
                    i += 1
            continue
        if following[1] == "(":
            if text not in FUNCTIONS | AGGREGATIONS:
                problems.append(f"unknown function {text}()")
            continue
        if text in KEYWORDS or (text in AGGREGATIONS and following[1] in GROUPING):
            continue
        if text not in metrics:
            problems.append(f"unknown metric {text}")
            continue
        used.append(text)
        if following[0] == "braces":
            body = following[1][1:-1]
            matchers = MATCHER.findall(body)
            if "".join(m[0] for m in MATCHER.finditer(body)) != body:
                problems.append(f"cannot read the matchers {following[1]}")
            for label, op, value in matchers:
                if label not in metrics[text] | TARGET_LABELS:
                    problems.append(f"{text} has no label {label}")
                elif op == "=" and label == "state" and value not in known.states[text]:
                    problems.append(f"{text} has no state {value}")
                elif op == "=" and label == "job" and value not in jobs:
                    problems.append(f"no scrape job {value} in prometheus.yml")
    available = (
        set().union(*(metrics[m] for m in used)) | TARGET_LABELS if used else set()
    )
    problems += [
        f"no metric here has a label {g}" for g in sorted(grouping - available)
    ]
    if not used:
        problems.append("uses no metric")
    return problems


def rules() -> list[dict[str, Any]]:
    return [
        rule
        for group in yaml.safe_load(RULES.read_text())["groups"]
        for rule in group["rules"]
    ]


DURATION = re.compile(r"^(\d+(ms|[smhdwy]))+$")


def test_alerts_are_a_prometheus_rule_file() -> None:
    document = yaml.safe_load(RULES.read_text())
    assert set(document) == {"groups"}
    names = [g["name"] for g in document["groups"]]
    assert len(names) == len(set(names)) and names
    alerts: list[str] = []
    for group in document["groups"]:
        assert set(group) <= {"name", "interval", "limit", "rules"} and group["rules"]
        for rule in group["rules"]:
            assert set(rule) <= {
                "alert",
                "expr",
                "for",
                "keep_firing_for",
                "labels",
                "annotations",
            }
            assert {"alert", "expr", "for", "labels", "annotations"} <= set(rule), rule
            assert re.fullmatch(r"Dusk[A-Z][A-Za-z]+", rule["alert"])
            assert isinstance(rule["expr"], str) and rule["expr"].strip()
            assert DURATION.match(rule["for"]), rule["for"]
            assert rule["labels"]["severity"] in ("warning", "critical")
            annotations = rule["annotations"]
            assert set(annotations) == {"summary", "description"}
            assert all(isinstance(v, str) and len(v) > 20 for v in annotations.values())
            alerts.append(rule["alert"])
    assert len(alerts) == len(set(alerts))
    # What the brief of deploy/README.md promises to watch.
    exprs = " ".join(r["expr"] for r in rules())
    for needle in ("up{", "probe_success", "dusk_queue_depth", "dusk_worker_failures_total",
                   "dusk_jobs{", "dusk_worker_last_seen_seconds"):  # fmt: skip
        assert needle in exprs, needle


def test_alerts_use_only_what_the_coordinator_exports() -> None:
    known, jobs = exported(), scrape_jobs()
    problems = {r["alert"]: expr_problems(r["expr"], known, jobs) for r in rules()}
    assert {name: p for name, p in problems.items() if p} == {}


@pytest.mark.parametrize(
    ("good", "bad", "problem"),
    [
        ("dusk_queue_depth", "dusk_queue_dept", "unknown metric dusk_queue_dept"),
        ('dusk_jobs{state="failed"}', 'dusk_jobs{stat="failed"}', "has no label stat"),
        ('dusk_jobs{state="failed"}', 'dusk_jobs{state="faild"}', "has no state faild"),
        ("increase(dusk_tiles", "incrase(dusk_tiles", "unknown function incrase()"),
        ("max by (worker)", "max by (wroker)", "has a label wroker"),
        ('job="dusk-coordinator"', 'job="dusk-coordinators"', "no scrape job"),
    ],
    ids=["metric", "label", "state", "function", "grouping", "job"],
)
def test_a_misspelling_in_an_alert_is_caught(good: str, bad: str, problem: str) -> None:
    known, jobs = exported(), scrape_jobs()
    broken = [r["expr"].replace(good, bad) for r in rules() if good in r["expr"]]
    assert broken, f"no rule has {good}"
    for expr in broken:
        assert any(problem in p for p in expr_problems(expr, known, jobs)), expr


def test_prometheus_config_scrapes_what_the_rules_need() -> None:
    config = yaml.safe_load(PROMETHEUS.read_text())
    assert config["rule_files"] == ["alerts.yml"]
    jobs = {job["job_name"]: job for job in config["scrape_configs"]}
    coordinator = jobs["dusk-coordinator"]
    # /metrics needs a token; the metrics of every replica, not of a balancer.
    assert coordinator["authorization"]["type"] == "Bearer"
    assert len(coordinator["static_configs"][0]["targets"]) >= 2
    ready = jobs["dusk-ready"]
    modules = yaml.safe_load(BLACKBOX.read_text())["modules"]
    assert set(ready["params"]["module"]) <= set(modules)
    assert all(t.endswith("/v1/ready") for t in ready["static_configs"][0]["targets"])
    assert modules["dusk_ready"]["http"]["valid_status_codes"] == [200]


def test_readme_shows_the_rules_as_they_are() -> None:
    """The rules quoted in deploy/README.md are those of alerts.yml."""
    by_name = {r["alert"]: r for r in rules()}
    shown = 0
    for block in re.findall(r"```yaml\n(.*?)```", README.read_text(), re.DOTALL):
        for rule in yaml.safe_load(block) or []:
            if isinstance(rule, dict) and "alert" in rule:
                assert rule["expr"] == by_name[rule["alert"]]["expr"], rule["alert"]
                assert rule["for"] == by_name[rule["alert"]]["for"], rule["alert"]
                shown += 1
    assert shown >= 2


def promtool() -> str:
    found = os.environ.get("DUSK_PROMTOOL") or shutil.which("promtool")
    if not found:
        pytest.skip(
            "promtool is not installed (Debian's prometheus package has it; "
            "or DUSK_PROMTOOL=PATH)"
        )
    return found


def test_promtool_checks_and_unit_tests_pass(tmp_path: Path) -> None:
    tool = promtool()
    for args in (["check", "rules", RULES.name], ["test", "rules", ALERT_TESTS.name]):
        proc = subprocess.run(
            [tool, *args], cwd=MONITORING, capture_output=True, text=True, timeout=60
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
    # check config opens the files the config names: give it stand-ins.
    shutil.copy(RULES, tmp_path / RULES.name)
    config = PROMETHEUS.read_text()
    for path in sorted(set(re.findall(r"/etc/prometheus/[\w.-]+", config))):
        stand_in = tmp_path / Path(path).name
        stand_in.write_text("stand-in\n")
        config = config.replace(path, str(stand_in))
    (tmp_path / PROMETHEUS.name).write_text(config)
    proc = subprocess.run(
        [tool, "check", "config", PROMETHEUS.name],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
