#!/usr/bin/env python3
"""Real PostgreSQL and S3 servers for dusk's tests and local farms.

As a library (the tests import it)::

    with Postgres(tmp / "pg") as pg, S3Server(tmp / "s3") as s3:
        pg.url        # postgres://postgres@127.0.0.1:PORT/dusk
        s3.endpoint   # http://127.0.0.1:PORT (path-style addressing only)
        s3.env()      # AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY, AWS_REGION, ...
        pg.restart()  # same port; also stop(), start(), kill() (SIGKILL)

As a command::

    services.py run [--postgres] [--s3] [--root DIR] -- CMD ARGS...
    services.py serve [--postgres] [--s3] --root DIR
    services.py pg-bindir

`run` starts the services (in a temporary folder unless --root), runs CMD
with DUSK_TEST_POSTGRES, DUSK_TEST_S3_ENDPOINT, DUSK_TEST_S3_BUCKET and the
AWS_* variables exported, stops the services (also on SIGINT / SIGTERM),
removes the temporary folder and exits with CMD's status. `serve` starts
them, prints one KEY=VALUE line per variable and serves until SIGINT or
SIGTERM. `pg-bindir` prints the PostgreSQL server binaries' folder (exit
status 1 if there are none; `make postgres` installs them).

PostgreSQL runs from the system's binaries (`pg_config --bindir`, else the
newest /usr/lib/postgresql/*/bin), as the `postgres` user when this runs as
root (PostgreSQL refuses root), on 127.0.0.1 only, with its socket in its
own folder, fsync on and max_connections 200. The S3 server is s3s-fs from
the project's .tools/bin (`make tools`). Each object stops only the
processes it started; logs are in its root folder. Standard library only.
"""

from __future__ import annotations

import argparse
import glob
import os
import pwd
import re
import shutil
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import FrameType, TracebackType
from typing import Sequence

REPO = Path(__file__).resolve().parent.parent.parent
S3S_FS = REPO / ".tools" / "bin" / "s3s-fs"

ACCESS_KEY = "dusk-test"
SECRET_KEY = "dusk-test-secret"
REGION = "us-east-1"
BUCKET = "dusk"
DATABASE = "dusk"
PG_USER = "postgres"

# Environment variables `run` and `serve` export.
ENV_POSTGRES = "DUSK_TEST_POSTGRES"
ENV_S3_ENDPOINT = "DUSK_TEST_S3_ENDPOINT"
ENV_S3_BUCKET = "DUSK_TEST_S3_BUCKET"

# A unix socket's path must fit in sockaddr_un.sun_path (108 bytes).
MAX_SOCKET_PATH = 100


class ServiceError(RuntimeError):
    """A service did not start or stop as asked."""


class MissingBinary(ServiceError):
    """The server's program is not installed (`make postgres` / `make tools`)."""


def free_port() -> int:
    """A loopback port nobody listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def port_open(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.5):
            return True
    except OSError:
        return False


def log_tail(path: Path, lines: int = 30) -> str:
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return f"(no log at {path})"
    return "\n".join(text.splitlines()[-lines:])


def pid_alive(pid: int) -> bool:
    """Whether `pid` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            # The state follows the command name, which is in parentheses.
            return f.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except (OSError, IndexError):
        return False


def pid_exists(pid: int) -> bool:
    """Whether `pid` exists at all, a zombie included."""
    return os.path.exists(f"/proc/{pid}")


def pg_bindir() -> Path | None:
    """The folder with PostgreSQL's server binaries (initdb, pg_ctl), if any."""
    pg_config = shutil.which("pg_config")
    if pg_config:
        # libpq-dev's pg_config alone may name a folder without the server.
        out = subprocess.run(
            [pg_config, "--bindir"], capture_output=True, text=True, check=False
        ).stdout.strip()
        if out and (Path(out) / "initdb").is_file():
            return Path(out)

    def version(path: str) -> tuple[int, ...]:
        name = Path(path).parent.name
        return tuple(int(p) for p in re.findall(r"\d+", name)) or (0,)

    for candidate in sorted(
        glob.glob("/usr/lib/postgresql/*/bin"), key=version, reverse=True
    ):
        if (Path(candidate) / "initdb").is_file():
            return Path(candidate)
    return None


def require_pg_bindir() -> Path:
    found = pg_bindir()
    if found is None:
        raise MissingBinary(
            "PostgreSQL's server binaries (initdb, pg_ctl) are not installed: "
            "run `make postgres`"
        )
    return found


def require_s3s_fs() -> Path:
    if os.access(S3S_FS, os.X_OK):
        return S3S_FS
    raise MissingBinary(f"the S3 server {S3S_FS} is not built: run `make tools`")


def as_root() -> bool:
    return os.geteuid() == 0


def make_traversable(path: Path) -> None:
    """Lets every user pass through `path`'s parent folders (search only,
    not listing), so that the postgres user can reach a folder under, say,
    pytest's 0700 temporary folders when we run as root."""
    for parent in path.resolve().parents:
        mode = parent.stat().st_mode
        if not mode & stat.S_IXOTH:
            os.chmod(parent, stat.S_IMODE(mode) | stat.S_IXOTH)


class Postgres:
    """A PostgreSQL cluster of its own in `root` (data in `root/pgdata`,
    log in `root/postgres.log`, socket in `root`), on 127.0.0.1:`port`
    (a free port unless given; kept across restarts), with a `dusk`
    database the superuser `postgres` reaches without a password.

    `template`, if given, is the pgdata folder of a stopped cluster this
    one starts as a copy of, instead of running initdb (faster)."""

    def __init__(
        self,
        root: Path,
        port: int | None = None,
        template: Path | None = None,
        timeout: float = 60.0,
    ) -> None:
        self.root = Path(root).resolve()
        self.port = port
        self.template = template
        self.timeout = timeout
        self.bindir: Path | None = None

    # Paths.
    @property
    def pgdata(self) -> Path:
        return self.root / "pgdata"

    @property
    def log(self) -> Path:
        return self.root / "postgres.log"

    @property
    def socket_dir(self) -> Path:
        if len(str(self.root)) + len("/.s.PGSQL.65535") <= MAX_SOCKET_PATH:
            return self.root
        # Too long a path for a unix socket: a short folder of our own.
        short = Path(tempfile.gettempdir()) / f"dusk-pg-{os.getpid()}-{id(self):x}"
        return short

    @property
    def url(self) -> str:
        if self.port is None:
            raise ServiceError("PostgreSQL has not been started")
        return f"postgres://{PG_USER}@127.0.0.1:{self.port}/{DATABASE}"

    @property
    def pid(self) -> int | None:
        """The postmaster's pid, from postmaster.pid, if it runs."""
        try:
            first = (self.pgdata / "postmaster.pid").read_text().split("\n", 1)[0]
            pid = int(first)
        except (OSError, ValueError):
            return None
        return pid if pid_alive(pid) else None

    def major_version(self) -> int:
        """The cluster's PostgreSQL major version (pgdata/PG_VERSION)."""
        return int((self.pgdata / "PG_VERSION").read_text().split(".")[0])

    # Commands, as the postgres user when we are root.
    def _cmd(self, program: str, *args: str) -> list[str]:
        if self.bindir is None:
            self.bindir = require_pg_bindir()
        cmd = [str(self.bindir / program), *args]
        if as_root():
            if not shutil.which("runuser"):
                raise ServiceError("running as root needs runuser (util-linux)")
            cmd = ["runuser", "-u", PG_USER, "--", *cmd]
        return cmd

    def _run(
        self, program: str, *args: str, check: bool = True, timeout: float = 120.0
    ) -> subprocess.CompletedProcess[str]:
        result = subprocess.run(
            self._cmd(program, *args),
            cwd=self.root,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )
        if check and result.returncode != 0:
            raise ServiceError(
                f"{program} {' '.join(args)} failed ({result.returncode}):\n"
                f"{result.stdout}{result.stderr}"
            )
        return result

    def psql(self, sql: str, database: str = DATABASE) -> str:
        """Runs `sql` through psql over TCP; returns its unaligned output."""
        return self._run(
            "psql",
            "-X",
            "-q",
            "-v",
            "ON_ERROR_STOP=1",
            "-tA",
            "-h",
            "127.0.0.1",
            "-p",
            str(self.port),
            "-U",
            PG_USER,
            "-d",
            database,
            "-c",
            sql,
        ).stdout.strip()

    def _prepare_root(self) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        if as_root():
            user = pwd.getpwnam(PG_USER)
            make_traversable(self.root)
            os.chown(self.root, user.pw_uid, user.pw_gid)
            os.chmod(self.root, 0o755)
            sock = self.socket_dir
            if sock != self.root:
                sock.mkdir(mode=0o755, exist_ok=True)
                os.chown(sock, user.pw_uid, user.pw_gid)
        elif self.socket_dir != self.root:
            self.socket_dir.mkdir(mode=0o755, exist_ok=True)

    def _init(self) -> None:
        if self.template is not None:
            # cp -a keeps the owner (postgres) and pgdata's mode 0700.
            subprocess.run(
                ["cp", "-a", str(self.template), str(self.pgdata)], check=True
            )
            (self.pgdata / "postmaster.pid").unlink(missing_ok=True)
            return
        self._run(
            "initdb",
            "-D",
            str(self.pgdata),
            "-U",
            PG_USER,
            "--auth=trust",
            "--encoding=UTF8",
            "--no-locale",
        )
        with open(self.pgdata / "postgresql.conf", "a") as f:
            f.write("\n# dusk's test cluster: see dusk.conf\n")
            f.write("include_if_exists = 'dusk.conf'\n")

    def _write_conf(self) -> None:
        assert self.port is not None
        conf = self.pgdata / "dusk.conf"
        # Written by services.py on every start; the port may change only
        # before the first start.
        conf.write_text(
            "listen_addresses = '127.0.0.1'\n"
            f"port = {self.port}\n"
            f"unix_socket_directories = '{self.socket_dir}'\n"
            "max_connections = 200\n"
            "fsync = on\n"
            "synchronous_commit = on\n"
            "timezone = 'UTC'\n"
            + (
                # Crash recovery starts by fsyncing every file of pgdata (5 s
                # here); one syncfs() of the file system is as durable.
                "recovery_init_sync_method = syncfs\n"
                if self.major_version() >= 14
                else ""
            )
        )
        if as_root():
            user = pwd.getpwnam(PG_USER)
            os.chown(conf, user.pw_uid, user.pw_gid)

    def start(self) -> Postgres:
        """initdb (first time only), then starts the server and waits until
        it accepts connections. Returns self."""
        if self.pid is not None:
            raise ServiceError(f"PostgreSQL already runs in {self.pgdata}")
        self.bindir = require_pg_bindir()
        self._prepare_root()
        self._clear_stale_lock()
        if not (self.pgdata / "PG_VERSION").exists():
            self._init()
        if self.port is None:
            self.port = free_port()
        self._write_conf()
        result = self._run(
            "pg_ctl",
            "start",
            "-D",
            str(self.pgdata),
            "-l",
            str(self.log),
            "-w",
            "-t",
            str(int(self.timeout)),
            check=False,
            timeout=self.timeout + 30,
        )
        if result.returncode != 0:
            raise ServiceError(
                f"PostgreSQL did not start on port {self.port} "
                f"(pg_ctl: {(result.stdout + result.stderr).strip()}); "
                f"the end of {self.log}:\n{log_tail(self.log)}"
            )
        self._wait_ready()
        if not self.psql(
            f"select 1 from pg_database where datname = '{DATABASE}'", "postgres"
        ):
            self._run(
                "createdb",
                "-h",
                "127.0.0.1",
                "-p",
                str(self.port),
                "-U",
                PG_USER,
                DATABASE,
            )
        return self

    def _wait_ready(self) -> None:
        deadline = time.monotonic() + self.timeout
        while True:
            ready = self._run(
                "pg_isready",
                "-h",
                "127.0.0.1",
                "-p",
                str(self.port),
                "-U",
                PG_USER,
                "-d",
                "postgres",
                "-t",
                "2",
                check=False,
            )
            if ready.returncode == 0:
                return
            if time.monotonic() > deadline or self.pid is None:
                raise ServiceError(
                    f"PostgreSQL on port {self.port} does not accept connections "
                    f"({ready.stdout.strip()}); the end of {self.log}:\n"
                    f"{log_tail(self.log)}"
                )
            time.sleep(0.05)

    def stop(self) -> None:
        """A fast shutdown (pg_ctl stop -m fast), waiting until it is down.
        Does nothing if it is not running."""
        if self.pid is None:
            return
        result = self._run(
            "pg_ctl",
            "stop",
            "-D",
            str(self.pgdata),
            "-m",
            "fast",
            "-w",
            "-t",
            str(int(self.timeout)),
            check=False,
            timeout=self.timeout + 30,
        )
        if result.returncode != 0 and self.pid is not None:
            raise ServiceError(
                f"PostgreSQL did not stop: {(result.stdout + result.stderr).strip()}"
                f"\nthe end of {self.log}:\n{log_tail(self.log)}"
            )

    def restart(self) -> Postgres:
        """stop() then start() on the same port."""
        self.stop()
        return self.start()

    def kill(self) -> None:
        """SIGKILLs the postmaster (that pid only), as a crash would, then
        waits until its server processes, which exit on noticing the
        postmaster gone, have exited. start() recovers from the WAL."""
        pid = self.pid
        if pid is None:
            return
        os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 30.0
        while left := self._processes():
            if time.monotonic() > deadline:
                raise ServiceError(f"PostgreSQL's processes {left} outlived {pid}")
            time.sleep(0.01)
        self._clear_stale_lock()

    def _processes(self) -> list[int]:
        """The live processes of this cluster: every one of them runs in
        pgdata (found by /proc/PID/cwd)."""
        found = []
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                if Path(os.readlink(f"/proc/{entry}/cwd")) == self.pgdata:
                    if pid_alive(int(entry)):
                        found.append(int(entry))
            except OSError:
                continue
        return found

    def _clear_stale_lock(self) -> None:
        """A killed postmaster is not our child: until init reaps it, it is
        a zombie, which PostgreSQL takes for a running server. Once no
        process of the cluster is left, a zombie's lock files (of the data
        folder and of the socket) are stale."""
        locks = [self.pgdata / "postmaster.pid"]
        if self.port is not None:
            locks.append(self.socket_dir / f".s.PGSQL.{self.port}.lock")
        for lock in locks:
            try:
                pid = int(lock.read_text().split("\n", 1)[0])
            except (OSError, ValueError):
                continue
            if pid_exists(pid) and not pid_alive(pid) and not self._processes():
                lock.unlink(missing_ok=True)

    def __enter__(self) -> Postgres:
        return self.start()

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
        if self.socket_dir != self.root:
            shutil.rmtree(self.socket_dir, ignore_errors=True)


def make_template(root: Path) -> Path:
    """initdb's a cluster (with the dusk database) in `root` and stops it;
    returns its pgdata folder, for Postgres(template=...)."""
    pg = Postgres(root)
    pg.start()
    pg.stop()
    return pg.pgdata


class S3Server:
    """s3s-fs serving `root/s3` (a bucket is a folder there) on
    127.0.0.1:`port` (a free port unless given; kept across restarts),
    with one bucket and a fixed access key, secret key and region. Only
    path-style requests (http://127.0.0.1:PORT/BUCKET/KEY) are understood.
    Its log is `root/s3s-fs.log`."""

    def __init__(
        self,
        root: Path,
        port: int | None = None,
        bucket: str = BUCKET,
        access_key: str = ACCESS_KEY,
        secret_key: str = SECRET_KEY,
        region: str = REGION,
        timeout: float = 30.0,
    ) -> None:
        self.root = Path(root).resolve()
        self.port = port
        self.bucket = bucket
        self.access_key = access_key
        self.secret_key = secret_key
        self.region = region
        self.timeout = timeout
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def data(self) -> Path:
        return self.root / "s3"

    @property
    def log(self) -> Path:
        return self.root / "s3s-fs.log"

    @property
    def endpoint(self) -> str:
        if self.port is None:
            raise ServiceError("the S3 server has not been started")
        return f"http://127.0.0.1:{self.port}"

    def env(self) -> dict[str, str]:
        """The AWS SDK variables that point a client at this server."""
        return {
            "AWS_ACCESS_KEY_ID": self.access_key,
            "AWS_SECRET_ACCESS_KEY": self.secret_key,
            "AWS_REGION": self.region,
            "AWS_DEFAULT_REGION": self.region,
            "AWS_ENDPOINT_URL": self.endpoint,
        }

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def start(self) -> S3Server:
        """Creates the bucket (a folder) if missing, starts s3s-fs and waits
        until its port accepts connections. Returns self."""
        if self.running:
            raise ServiceError("the S3 server already runs")
        binary = require_s3s_fs()
        (self.data / self.bucket).mkdir(parents=True, exist_ok=True)
        fixed = self.port is not None
        for _ in range(1 if fixed else 3):
            port = self.port if self.port is not None else free_port()
            with open(self.log, "ab") as log:
                self.proc = subprocess.Popen(
                    [
                        str(binary),
                        "--host",
                        "127.0.0.1",
                        "--port",
                        str(port),
                        "--access-key",
                        self.access_key,
                        "--secret-key",
                        self.secret_key,
                        str(self.data),
                    ],
                    stdin=subprocess.DEVNULL,
                    stdout=log,
                    stderr=log,
                    # Not in our process group: a Ctrl-C is ours to handle.
                    start_new_session=True,
                    env=dict(os.environ, RUST_LOG=os.environ.get("RUST_LOG", "info")),
                )
            deadline = time.monotonic() + self.timeout
            while self.proc.poll() is None and time.monotonic() < deadline:
                if port_open(port):
                    self.port = port
                    return self
                time.sleep(0.02)
            if self.proc.poll() is None:
                self.kill()
                break
            # Exited: most likely someone took the free port meanwhile.
        raise ServiceError(
            f"the S3 server did not start on port {port}; the end of {self.log}:\n"
            f"{log_tail(self.log)}"
        )

    def stop(self) -> None:
        """SIGTERM (s3s-fs dies at once: it handles only SIGINT, which waits
        up to 10 s for open connections), then SIGKILL after 10 s."""
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None

    def kill(self) -> None:
        """SIGKILL."""
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self.proc = None

    def restart(self) -> S3Server:
        self.stop()
        return self.start()

    def __enter__(self) -> S3Server:
        return self.start()

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()


def environment(
    postgres: Postgres | None = None, s3: S3Server | None = None
) -> dict[str, str]:
    """The variables `run` exports for these services."""
    env: dict[str, str] = {}
    if postgres is not None:
        env[ENV_POSTGRES] = postgres.url
    if s3 is not None:
        env[ENV_S3_ENDPOINT] = s3.endpoint
        env[ENV_S3_BUCKET] = s3.bucket
        env.update(s3.env())
    return env


class Interrupted(Exception):
    def __init__(self, signum: int) -> None:
        super().__init__(f"signal {signum}")
        self.signum = signum


def _start(
    args: argparse.Namespace, root: Path
) -> tuple[Postgres | None, S3Server | None]:
    pg = s3 = None
    try:
        if args.postgres:
            pg = Postgres(root, port=args.postgres_port).start()
        if args.s3:
            s3 = S3Server(root, port=args.s3_port).start()
    except BaseException:
        _stop(pg, s3)
        raise
    return pg, s3


def _stop(pg: Postgres | None, s3: S3Server | None) -> None:
    errors = []
    for service in (s3, pg):
        if service is None:
            continue
        try:
            service.stop()
        except Exception as e:  # stop the others anyway
            errors.append(e)
    if errors:
        raise errors[0]


def cmd_run(args: argparse.Namespace) -> int:
    command = list(args.command)
    if command and command[0] == "--":
        command = command[1:]
    if not command:
        print(
            "services.py run: no command given (run ... -- CMD ARGS)", file=sys.stderr
        )
        return 2
    child: subprocess.Popen[bytes] | None = None
    signalled: list[int] = []

    def on_signal(signum: int, frame: FrameType | None) -> None:
        signalled.append(signum)
        if child is None:
            raise Interrupted(signum)
        # The child sees a terminal's Ctrl-C itself; a signal sent to us
        # alone is passed on. We clean up once it has exited.
        if child.poll() is None:
            child.send_signal(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    temporary = args.root is None
    root = Path(tempfile.mkdtemp(prefix="dusk-services-")) if temporary else args.root
    pg = s3 = None
    try:
        pg, s3 = _start(args, root)
        env = dict(os.environ, **environment(pg, s3))
        child = subprocess.Popen(command, env=env)
        status = child.wait()
        return 128 - status if status < 0 else status
    except Interrupted as e:
        return 128 + e.signum
    except ServiceError as e:
        print(f"services.py: {e}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            _stop(pg, s3)
        finally:
            if temporary:
                shutil.rmtree(root, ignore_errors=True)


def cmd_serve(args: argparse.Namespace) -> int:
    def on_signal(signum: int, frame: FrameType | None) -> None:
        raise Interrupted(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    pg = s3 = None
    try:
        args.root.mkdir(parents=True, exist_ok=True)
        pg, s3 = _start(args, args.root)
        for key, value in environment(pg, s3).items():
            print(f"{key}={value}")
        sys.stdout.flush()
        while True:
            time.sleep(1)
            if s3 is not None and not s3.running:
                print(
                    f"services.py: the S3 server exited; see {s3.log}", file=sys.stderr
                )
                return 1
            if pg is not None and pg.pid is None:
                print(f"services.py: PostgreSQL exited; see {pg.log}", file=sys.stderr)
                return 1
    except Interrupted:
        return 0
    except ServiceError as e:
        print(f"services.py: {e}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        _stop(pg, s3)


def cmd_pg_bindir(args: argparse.Namespace) -> int:
    found = pg_bindir()
    if found is None:
        print("no PostgreSQL server binaries (initdb) found", file=sys.stderr)
        return 1
    print(found)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="services.py", description="Real PostgreSQL and S3 servers for dusk."
    )
    sub = parser.add_subparsers(dest="action", required=True)

    def services(p: argparse.ArgumentParser) -> None:
        p.add_argument("--postgres", action="store_true", help="start PostgreSQL")
        p.add_argument("--s3", action="store_true", help="start the S3 server")
        p.add_argument("--postgres-port", type=int, help="default: a free port")
        p.add_argument("--s3-port", type=int, help="default: a free port")

    run = sub.add_parser("run", help="run a command with the services up")
    services(run)
    run.add_argument(
        "--root", type=Path, help="data and logs (default: a temporary folder)"
    )
    run.add_argument("command", nargs=argparse.REMAINDER, help="-- CMD ARGS...")
    run.set_defaults(func=cmd_run)

    serve = sub.add_parser("serve", help="serve until SIGINT or SIGTERM")
    services(serve)
    serve.add_argument("--root", type=Path, required=True, help="data and logs")
    serve.set_defaults(func=cmd_serve)

    bindir = sub.add_parser("pg-bindir", help="print PostgreSQL's binaries folder")
    bindir.set_defaults(func=cmd_pg_bindir)

    args = parser.parse_args(argv)
    if args.action in ("run", "serve") and not (args.postgres or args.s3):
        parser.error(f"{args.action}: name at least one of --postgres, --s3")
    if getattr(args, "root", None) is not None:
        args.root = args.root.resolve()
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
