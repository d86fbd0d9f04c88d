"""The farm across hosts, with a real network in between: three hosts made
of Linux network namespaces on one Ethernet segment (tests/netns.py: a
bridge in a fourth namespace, a veth pair to each host, 10.231.0.0/24
inside them only).

- host `srv` (10.231.0.1): PostgreSQL and the S3 server
  (deploy/local/services.py, on its own loopback) and two coordinator
  replicas listening on 10.231.0.1, with --lease-seconds 3;
- hosts `b` and `c`: two single-threaded workers each, given both
  replicas' URLs;
- the `dusk` client runs on `srv` with both URLs.

A tiled animation (scenes/keyframes.json, 5 frames of 9 tiles, 45 tasks
of 0.1-1 s) runs while the network fails under it:

- `test_a_host_cut_off_past_its_leases`: midway, while host b's workers
  hold leases, b's link goes down at the switch (its packets are lost
  both ways, its connections stall, nothing is refused) for 3× the lease,
  then comes back;
- `test_latency_dropped_connections_and_a_cut`: host b's workers reach
  the replicas through a user-space proxy on b (tests/faultproxy.py) that
  delays every chunk by 50-100 ms each way, kills about one chunk in 20
  mid-stream, with a reset or a close (the connection dies after part of
  a request or answer went through), and loses the answers to the first
  two tile uploads (accepted, but the worker never hears it); midway host
  c's link goes down for 3× the lease, so b carries the job alone
  through that proxy. The uploads retried after a lost answer must be
  answered already_accepted.

Both check the same four things: the cut-off host's late uploads and
heartbeats are refused as stale (409 stale_lease in the replicas' logs,
"result dropped" in its workers'); the tasks its workers held at the cut
were accepted from the other host's workers under a higher epoch, and
nothing of the cut-off host was accepted while it was away; the frames
fetched through the client are byte-identical to `dusk-render animate`
of the same settings; and every task was accepted exactly once (one
acceptance row per task, as many rows as tasks).

Not tested: real packet loss and reordering. This machine's kernel has no
`netem` qdisc, so the faults are a link down (at the switch), latency and
connection loss added in user space; TCP under the proxy always sees a
clean link.

It needs root (namespaces, veth) and `ip`, and skips with the reason
otherwise. The two take 30 s on a quiet 2-core machine (a minute when it
is busy), so both are marked `infra` (`make test-infra`; `make
test-multihost` runs just these).
"""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import netns
import pytest
import services
from conftest import require
from farm import BIN, DUSK, ROOT, animate_locally, files, wait_until

pytestmark = pytest.mark.infra

KEYFRAMES = ROOT / "scenes" / "keyframes.json"
FRAMES = "0-19x4"
FRAME_NUMBERS = range(0, 20, 4)
FRAME_COUNT = len(FRAME_NUMBERS)
SIZE = "160x160"
TILE = 64
TASKS = FRAME_COUNT * 3 * 3  # tiles of 64, 64 and 32 pixels a side
AA = "8"
JOB = ("--frames", FRAMES, "--size", SIZE, "--aa", AA, "--tile", str(TILE))
LEASE_SECONDS = 3.0
# Longer than a lease and the heartbeats' retries: the leases of the
# cut-off host lapse, and others take its tasks.
OUTAGE_SECONDS = 3 * LEASE_SECONDS
# After the cut, requests that had reached a replica before it finish in
# well under this; from then on the store knows nothing new of the host.
SETTLE_SECONDS = 0.75
OBJECTS = "s3://dusk/farm"
PROXY_DELAY = "0.05-0.1"
PROXY_DROP = "0.05"
# Answers to tile uploads lost after the replica accepted the tile.
PROXY_LOST_UPLOAD_ANSWERS = 2
FAULTPROXY = Path(__file__).resolve().parent / "faultproxy.py"
DROPPED = "result dropped"

# Logs: replicas log refusals (409s) at debug, workers a heartbeat's.
COORDINATOR_LOG = "info,dusk_coordinator::error=debug"
WORKER_LOG = "info,dusk_worker::heartbeat=debug"


def read_lines(
    proc: subprocess.Popen[bytes],
    done: Callable[[list[str]], bool],
    what: str,
    timeout: float = 120.0,
) -> list[str]:
    """Lines of `proc`'s stdout until `done(lines)`; fails on a timeout or
    if the process ends first."""
    assert proc.stdout is not None
    fd = proc.stdout.fileno()
    buffer = b""
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    while not done(lines):
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
        readable, _, _ = select.select([fd], [], [], min(left, 1.0))
        if not readable:
            continue
        chunk = os.read(fd, 4096)
        if not chunk:
            raise RuntimeError(f"{what}: the process exited ({proc.poll()})")
        buffer += chunk
        *complete, buffer = buffer.split(b"\n")
        lines += [line.decode() for line in complete]
    return lines


@dataclass
class Process:
    """A process the test started on a host (by `ip netns exec`, which
    execs it: the pid is the program's own)."""

    name: str
    proc: subprocess.Popen[bytes]
    log: Path

    @property
    def running(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 30.0) -> None:
        """SIGTERM, then SIGKILL if it is still there after `timeout`."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=30)
        if self.proc.stdout is not None:
            self.proc.stdout.close()

    def text(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""


def clean_env(**extra: str) -> dict[str, str]:
    """This environment without any DUSK_* or AWS_* setting, plus `extra`."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("DUSK_", "AWS_"))}
    env.update(extra)
    return env


@dataclass
class MultiHostFarm:
    """The three hosts and what runs on them (see the module's doc)."""

    root: Path
    net: netns.Network
    processes: list[Process] = field(default_factory=list)
    postgres_url: str = ""
    postgres_port: int = 0
    s3_endpoint: str = ""
    s3_env: dict[str, str] = field(default_factory=dict)
    replica_urls: list[str] = field(default_factory=list)
    workers: dict[str, list[Process]] = field(default_factory=dict)
    proxy: Process | None = None

    @property
    def client_token(self) -> Path:
        return self.root / "client.token"

    @property
    def worker_token(self) -> Path:
        return self.root / "worker.token"

    def start(
        self,
        host: str,
        name: str,
        command: Sequence[str],
        env: dict[str, str],
        stdout: bool = False,
    ) -> Process:
        log = self.root / "logs" / f"{name}.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "ab") as err:
            proc = subprocess.Popen(
                self.net[host].command(*command),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE if stdout else subprocess.DEVNULL,
                stderr=err,
                env=env,
            )
        process = Process(name, proc, log)
        self.processes.append(process)
        return process

    def start_services(self) -> None:
        """PostgreSQL and the S3 server on srv's loopback."""
        services_py = ROOT / "deploy" / "local" / "services.py"
        command = [sys.executable, str(services_py), "serve", "--postgres", "--s3"]
        command += ["--root", str(self.root / "services")]
        p = self.start("srv", "services", command, clean_env(), stdout=True)
        lines = read_lines(
            p.proc,
            lambda lines: any(line.startswith("AWS_ENDPOINT_URL=") for line in lines),
            f"the services to start (see {p.log})",
        )
        values = dict(line.split("=", 1) for line in lines if "=" in line)
        self.postgres_url = values[services.ENV_POSTGRES]
        self.postgres_port = int(self.postgres_url.rsplit(":", 1)[1].split("/")[0])
        self.s3_endpoint = values[services.ENV_S3_ENDPOINT]
        self.s3_env = {k: v for k, v in values.items() if k.startswith("AWS_")}

    def start_replicas(self, count: int = 2) -> None:
        address = self.net["srv"].address
        for i in range(count):
            name = f"r{i}"
            command = [
                str(BIN / "dusk-coordinator"),
                "--data",
                str(self.root / name),
                "--listen",
                f"{address}:0",
                "--database",
                self.postgres_url,
                "--objects",
                OBJECTS,
                "--s3-endpoint",
                self.s3_endpoint,
                "--replica",
                name,
                "--client-token-file",
                str(self.client_token),
                "--worker-token-file",
                str(self.worker_token),
                "--lease-seconds",
                str(LEASE_SECONDS),
            ]
            env = clean_env(**self.s3_env, RUST_LOG=COORDINATOR_LOG)
            # One at a time: the first creates the shared token files.
            p = self.start("srv", name, command, env, stdout=True)
            line = read_lines(p.proc, bool, f"replica {name} (see {p.log})")[0]
            self.replica_urls.append(f"http://{line.strip()}")

    def start_proxy(self, host: str) -> list[str]:
        """The fault proxy on `host`, a route to each replica from its
        loopback; the URLs to give that host's workers."""
        routes = []
        for url in self.replica_urls:
            routes += ["--route", f"127.0.0.1:0={url.removeprefix('http://')}"]
        command = [sys.executable, str(FAULTPROXY), *routes]
        command += ["--delay", PROXY_DELAY, "--drop", PROXY_DROP, "--seed", "7"]
        command += ["--lose-answers", f"PUT:{PROXY_LOST_UPLOAD_ANSWERS}"]
        command += ["--events", str(self.proxy_events), "--max-seconds", "900"]
        self.proxy = self.start(host, "faultproxy", command, clean_env(), stdout=True)
        lines = read_lines(
            self.proxy.proc, lambda lines: "READY" in lines, "the fault proxy"
        )
        return [
            f"http://{line.split()[1]}" for line in lines if line.startswith("LISTEN")
        ]

    @property
    def proxy_events(self) -> Path:
        return self.root / "logs" / "faultproxy.events"

    def reachable(self, host: str, urls: Sequence[str]) -> None:
        """Waits until `host` connects to every URL (TCP)."""
        probe = (
            "import socket, sys\n"
            "for url in sys.argv[1:]:\n"
            "    h, p = url.removeprefix('http://').rsplit(':', 1)\n"
            "    socket.create_connection((h, int(p)), 2).close()\n"
        )

        def ok() -> bool:
            command = self.net[host].command(sys.executable, "-c", probe, *urls)
            return (
                subprocess.run(command, capture_output=True, timeout=30).returncode == 0
            )

        wait_until(f"{host} to reach {urls}", ok, timeout=30, poll=0.2)

    def start_workers(
        self, host: str, names: Sequence[str], urls: Sequence[str]
    ) -> None:
        self.reachable(host, urls)
        for name in names:
            command = [
                str(BIN / "dusk-worker"),
                "--coordinator",
                ",".join(urls),
                "--token-file",
                str(self.worker_token),
                "--threads",
                "1",
                "--name",
                name,
                "--cache",
                str(self.root / f"cache-{name}"),
            ]
            p = self.start(host, name, command, clean_env(RUST_LOG=WORKER_LOG))
            self.workers.setdefault(host, []).append(p)

    def stop(self) -> None:
        """Workers, the proxy, the replicas, then the services."""
        for p in reversed(self.processes):
            try:
                p.stop()
            except Exception:  # stop the others anyway; down() is the backstop
                pass

    # Asking the farm.
    def client_command(self, *args: str) -> list[str]:
        return self.net["srv"].command(
            str(DUSK),
            "--coordinator",
            ",".join(self.replica_urls),
            "--token-file",
            str(self.client_token),
            *args,
        )

    def client(self, *args: str) -> str:
        result = subprocess.run(
            self.client_command(*args),
            env=clean_env(DUSK_DATA=str(self.root)),
            capture_output=True,
            text=True,
            timeout=600,
            check=False,
        )
        assert (
            result.returncode == 0
        ), f"dusk {' '.join(args)}:\n{result.stdout}\n{result.stderr}"
        return result.stdout

    def psql(self, sql: str) -> str:
        psql = services.require_pg_bindir() / "psql"
        command = [str(psql), "-X", "-q", "-v", "ON_ERROR_STOP=1", "-tA"]
        command += ["-h", "127.0.0.1", "-p", str(self.postgres_port)]
        command += ["-U", services.PG_USER, "-d", services.DATABASE, "-c", sql]
        result = subprocess.run(
            self.net["srv"].command(*command),
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert result.returncode == 0, f"psql {sql}: {result.stderr}"
        return result.stdout.strip()

    def rows(self, sql: str) -> list[list[str]]:
        return [line.split("|") for line in self.psql(sql).splitlines() if line]

    def acceptances(self, job: int) -> list[tuple[int, int, str, str, float]]:
        """(task, epoch, worker, replica, accepted_at) of every acceptance."""
        return [
            (int(t), int(e), w, r, float(at))
            for t, e, w, r, at in self.rows(
                "SELECT task_id, epoch, worker, replica, accepted_at FROM acceptances "
                f"WHERE job_id = {job} ORDER BY task_id, epoch"
            )
        ]

    def held(self, job: int, workers: Sequence[str]) -> dict[int, tuple[int, str]]:
        """task: (epoch, worker) of the job's tasks leased to `workers`."""
        names = ", ".join(f"'{w}'" for w in workers)
        return {
            int(t): (int(e), w)
            for t, e, w in self.rows(
                "SELECT id, epoch, worker FROM tasks WHERE state = 'leased' "
                f"AND job_id = {job} AND worker IN ({names})"
            )
        }

    def worker_logs(self, host: str | None = None) -> str:
        hosts = [host] if host else list(self.workers)
        return "".join(p.text() for h in hosts for p in self.workers.get(h, []))

    def replica_logs(self) -> str:
        return "".join(p.text() for p in self.processes if re.fullmatch(r"r\d", p.name))


@pytest.fixture(scope="module")
def namespaces() -> None:
    """Skips the tests where network namespaces cannot be made (not root,
    no `ip`), or the services are missing (fails with
    DUSK_REQUIRE_SERVICES=1); removes namespaces of runs killed before
    their clean-up."""
    reason = netns.unavailable()
    if reason is not None:
        pytest.skip(f"the multi-host tests need network namespaces: {reason}")
    require(services.require_pg_bindir)
    require(services.require_s3s_fs)
    netns.remove_abandoned()


@pytest.fixture
def multihost(
    namespaces: None, tmp_path: Path
) -> Iterator[Callable[[bool], MultiHostFarm]]:
    """Builds the farm (with host b behind the fault proxy if asked) and
    takes all of it down when the test ends, however it ends."""
    made: list[MultiHostFarm] = []

    def build(proxy_on_b: bool) -> MultiHostFarm:
        root = tmp_path / "farm"
        root.mkdir()
        net = netns.Network(["srv", "b", "c"])
        farm = MultiHostFarm(root, net)
        made.append(farm)
        net.up()
        farm.start_services()
        farm.start_replicas()
        b_urls = farm.start_proxy("b") if proxy_on_b else farm.replica_urls
        farm.start_workers("b", ["b0", "b1"], b_urls)
        farm.start_workers("c", ["c0", "c1"], farm.replica_urls)
        return farm

    try:
        yield build
    finally:
        for farm in made:
            try:
                farm.stop()
            finally:
                farm.net.down()


@pytest.fixture(scope="module")
def reference(
    namespaces: None, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, bytes]:
    """`dusk-render animate` of the job: what the farm's frames must equal."""
    out = tmp_path_factory.mktemp("multihost-reference")
    animate_locally(KEYFRAMES, out, FRAMES, SIZE, "--aa", AA, "--threads", "2")
    frames = files(out)
    assert len(frames) == FRAME_COUNT
    return frames


@dataclass
class Cut:
    """What happened around a host's outage."""

    host: str
    workers: list[str]
    held: dict[int, tuple[int, str]]
    accepted_before: int
    cut_at: float
    restored_at: float


def submit(farm: MultiHostFarm, name: str) -> int:
    out = farm.client("submit", str(KEYFRAMES), *JOB, "--name", name)
    return int(out.strip().splitlines()[-1])


def cut_midway(farm: MultiHostFarm, job: int, host: str) -> Cut:
    """Waits until the job is under way and `host`'s workers hold leases
    (both, or one after a while), takes the host's link down for
    OUTAGE_SECONDS, and brings it back."""
    workers = [p.name for p in farm.workers[host]]
    under_way: list[float] = []

    def moment() -> bool:
        if len(farm.acceptances(job)) < 8:
            return False
        if not under_way:
            under_way.append(time.monotonic())
        held = farm.held(job, workers)
        return len(held) == len(workers) or (
            bool(held) and time.monotonic() - under_way[0] > 5.0
        )

    wait_until(f"{host}'s workers to hold leases mid-job", moment, timeout=120)
    farm.net.cut(host)
    cut_at = time.time()
    time.sleep(SETTLE_SECONDS)
    held = farm.held(job, workers)
    accepted = len(farm.acceptances(job))
    assert held, f"{host}'s workers held no lease at the cut"
    assert accepted < TASKS, "the job was done at the cut"
    time.sleep(max(0.0, cut_at + OUTAGE_SECONDS - time.time()))
    farm.net.restore(host)
    return Cut(host, workers, held, accepted, cut_at, time.time())


def background_wait(farm: MultiHostFarm, job: int) -> subprocess.Popen[str]:
    return subprocess.Popen(
        farm.client_command("wait", str(job), "--quiet"),
        env=clean_env(DUSK_DATA=str(farm.root)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def finish(job: int, waiter: subprocess.Popen[str]) -> None:
    try:
        out, err = waiter.communicate(timeout=240)
    except subprocess.TimeoutExpired:
        waiter.kill()
        out, err = waiter.communicate()
        raise AssertionError(f"dusk wait {job} did not return:\n{out}\n{err}")
    assert waiter.returncode == 0, f"dusk wait {job}:\n{out}\n{err}"
    assert f"job {job} done: {FRAME_COUNT}/{FRAME_COUNT} frames" in out, out


def dropped_tasks(log: str) -> set[int]:
    """Tasks a worker dropped on hearing that its lease is no longer live
    (409 stale_lease to its heartbeat or upload)."""
    return {
        int(task)
        for line in log.splitlines()
        if DROPPED in line
        for task in re.findall(r"\btask=(\d+)", line)
    }


def check_cut(farm: MultiHostFarm, job: int, cut: Cut) -> None:
    """The cut-off host's late calls were refused as stale, and what it
    held was rendered elsewhere, under a later lease."""
    # Its late calls get their answers once TCP's retransmits get through.
    wait_until(
        f"{cut.host}'s workers to hear that their leases went stale",
        lambda: set(cut.held) <= dropped_tasks(farm.worker_logs(cut.host)),
        timeout=90,
        poll=0.5,
    )
    refusals = [
        line
        for line in farm.replica_logs().splitlines()
        if 'code="stale_lease"' in line
    ]
    for task, (epoch, worker) in cut.held.items():
        refusal = f"task {task}: lease epoch {epoch} is not the current lease"
        assert any(refusal in line for line in refusals), (
            f"no replica refused {worker}'s late call for task {task} "
            f"(epoch {epoch}) as stale"
        )
    rows = {
        task: (epoch, worker) for task, epoch, worker, _, _ in farm.acceptances(job)
    }
    for task, (epoch, worker) in cut.held.items():
        assert task in rows, f"task {task} (held by {worker} at the cut) never accepted"
        accepted_epoch, by = rows[task]
        assert (
            by not in cut.workers
        ), f"task {task}, held by {worker} at the cut, was accepted from {by}"
        assert accepted_epoch > epoch, (task, epoch, accepted_epoch)
    # Nothing of the cut-off host got in while it was away.
    away = [
        row
        for row in farm.acceptances(job)
        if row[2] in cut.workers
        and cut.cut_at + SETTLE_SECONDS < row[4] < cut.restored_at
    ]
    assert not away, f"accepted from {cut.host} while its link was down: {away}"


def check_job(
    farm: MultiHostFarm, job: int, reference: dict[str, bytes], tmp_path: Path
) -> None:
    """Byte-identical frames through the client; each task accepted once."""
    out = tmp_path / "frames"
    farm.client("fetch", str(job), "--out", str(out), "--quiet")
    fetched = files(out)
    assert sorted(fetched) == sorted(reference)
    assert fetched == reference, "farm frames differ from dusk-render animate's"

    tasks = int(farm.psql(f"SELECT COUNT(*) FROM tasks WHERE job_id = {job}"))
    assert tasks == TASKS
    rows = farm.acceptances(job)
    assert len(rows) == TASKS, f"{len(rows)} acceptance rows for {TASKS} tasks"
    assert len({row[0] for row in rows}) == TASKS, "a task was accepted twice"
    matched = farm.psql(
        "SELECT COUNT(*) FROM tasks t JOIN acceptances a "
        "ON a.task_id = t.id AND a.epoch = t.epoch "
        f"WHERE t.job_id = {job} AND t.state = 'done'"
    )
    assert int(matched) == TASKS, "an acceptance is not its task's final lease"
    # (A task whose answer was lost is answered already_accepted=true.)
    new = re.findall(
        r"tile uploaded task=(\d+) .*already_accepted=false", farm.worker_logs()
    )
    assert len(new) == len(set(new)), "a task was accepted as new twice"
    faults = [
        line for line in farm.replica_logs().splitlines() if 'code="internal"' in line
    ]
    assert not faults, "a replica answered 500:\n" + "\n".join(faults)


def summary(farm: MultiHostFarm, job: int, cut: Cut) -> str:
    by_host: dict[str, int] = {}
    for _, _, worker, _, _ in farm.acceptances(job):
        by_host[worker[0]] = by_host.get(worker[0], 0) + 1
    after = sum(
        1
        for row in farm.acceptances(job)
        if row[2] in cut.workers and row[4] > cut.restored_at
    )
    return (
        f"cut {cut.host} after {cut.accepted_before}/{TASKS} tiles, holding "
        f"{sorted(cut.held)}; tiles by host {by_host}; {after} from {cut.host} "
        "after it came back"
    )


def test_a_host_cut_off_past_its_leases(
    multihost: Callable[[bool], MultiHostFarm],
    reference: dict[str, bytes],
    tmp_path: Path,
) -> None:
    farm = multihost(False)
    job = submit(farm, "multihost-cut")
    waiter = background_wait(farm, job)
    cut = cut_midway(farm, job, "b")
    finish(job, waiter)
    check_cut(farm, job, cut)
    check_job(farm, job, reference, tmp_path)
    print(summary(farm, job, cut))


def test_latency_dropped_connections_and_a_cut(
    multihost: Callable[[bool], MultiHostFarm],
    reference: dict[str, bytes],
    tmp_path: Path,
) -> None:
    farm = multihost(True)
    job = submit(farm, "multihost-faults")
    waiter = background_wait(farm, job)
    cut = cut_midway(farm, job, "c")
    finish(job, waiter)
    check_cut(farm, job, cut)
    check_job(farm, job, reference, tmp_path)

    # The proxy did delay and drop, and b's workers got through it: they
    # took the tasks c held, retried what the drops broke, and an upload
    # retried after its answer was lost was answered "already accepted"
    # (and counted once: check_job).
    assert farm.proxy is not None
    farm.proxy.stop()
    events = farm.proxy_events.read_text()
    stats = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", events.splitlines()[-1])}
    assert stats["drops"] >= 2, f"the proxy dropped {stats}:\n{events[-2000:]}"
    assert stats["chunks"] >= 100, stats
    assert stats["lost_answers"] == PROXY_LOST_UPLOAD_ANSWERS, stats
    b_logs = farm.worker_logs("b")
    retried = len(
        re.findall(r"trying again in|asking again in|failing over to", b_logs)
    )
    assert retried > 0, "no call of b's workers was retried"
    again = b_logs.count("already_accepted=true")
    assert again >= 1, "no upload was answered already_accepted after a lost answer"
    assert "answer was lost: already accepted" in farm.replica_logs()
    print(
        summary(farm, job, cut),
        f"; proxy: {stats}; b's retried calls: {retried}; b's uploads "
        f"answered already_accepted: {again}",
    )
