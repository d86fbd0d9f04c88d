"""Hosts on a network for the tests, on one Linux machine: each host a
network namespace of its own, every host joined by a veth pair to a
bridge in one more namespace (the switch), like machines on one Ethernet
segment. Processes run on a host through `ip netns exec`; a host's link
goes down and comes back up at its switch port, as when its cable is
pulled: its packets are lost, its connections stall, nothing is refused.

Everything is made fresh for each `Network` and removed by `down()`:
names carry the test process's pid and a counter, so parallel runs do not
collide, and the addresses (`10.231.0.0/24`) exist only inside these
namespaces, so no traffic leaves them and nothing on the machine sees
them. Creating namespaces needs root (CAP_SYS_ADMIN) and iproute2's `ip`;
`unavailable()` says why they cannot be made here.
"""

from __future__ import annotations

import itertools
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

SUBNET = "10.231.0"
PREFIX = "dusk-mh"
_counter = itertools.count()


class NetworkError(RuntimeError):
    """An `ip` command failed."""


def ip_binary() -> str | None:
    return shutil.which("ip") or next(
        (p for p in ("/usr/sbin/ip", "/sbin/ip") if os.access(p, os.X_OK)), None
    )


def ip(*args: str, netns: str | None = None, check: bool = True) -> str:
    """Runs `ip [-n NETNS] ARGS`; its output."""
    binary = ip_binary()
    if binary is None:
        raise NetworkError("no `ip` command (iproute2)")
    command = [binary, *(["-n", netns] if netns else []), *args]
    result = subprocess.run(
        command, capture_output=True, text=True, timeout=30, check=False
    )
    if check and result.returncode != 0:
        raise NetworkError(
            f"{' '.join(command)} failed ({result.returncode}): "
            f"{(result.stderr or result.stdout).strip()}"
        )
    return result.stdout


def unavailable() -> str | None:
    """Why network namespaces cannot be made here, or None if they can
    (found by making one and deleting it)."""
    if not sys.platform.startswith("linux"):
        return "network namespaces are a Linux feature"
    if os.geteuid() != 0:
        return "making network namespaces needs root (the test runs as root in CI)"
    if ip_binary() is None:
        return "no `ip` command (iproute2) to make network namespaces with"
    probe = f"{PREFIX}-probe-{os.getpid()}"
    try:
        ip("netns", "add", probe)
    except (NetworkError, OSError, subprocess.TimeoutExpired) as e:
        return f"cannot make a network namespace: {e}"
    try:
        ip(
            "link",
            "add",
            "probe0",
            "type",
            "veth",
            "peer",
            "name",
            "probe1",
            netns=probe,
        )
    except NetworkError as e:
        return f"cannot make a veth pair: {e}"
    finally:
        ip("netns", "delete", probe, check=False)
    return None


def namespace_pids(netns: str) -> list[int]:
    """The processes in `netns` (`ip netns pids`)."""
    out = ip("netns", "pids", netns, check=False)
    return [int(p) for p in out.split() if p.isdigit()]


def remove_abandoned() -> list[str]:
    """Deletes namespaces of this module's naming left by a test process
    that no longer runs (one killed before its clean-up ran) and that no
    process uses any more; the names deleted."""
    removed = []
    for line in ip("netns", "list", check=False).splitlines():
        name = line.split()[0] if line.split() else ""
        parts = name.split("-")
        if not name.startswith(PREFIX + "-") or len(parts) < 4:
            continue
        pid = parts[2]
        if not pid.isdigit() or os.path.exists(f"/proc/{pid}"):
            continue
        if namespace_pids(name):
            continue
        ip("netns", "delete", name, check=False)
        removed.append(name)
    return removed


@dataclass
class Host:
    """A host: its namespace, its address on the switch and the name of
    its port there."""

    name: str
    netns: str
    address: str
    port: str

    def command(self, *args: str) -> list[str]:
        """`args` as a command run on this host."""
        binary = ip_binary()
        assert binary is not None
        return [binary, "netns", "exec", self.netns, *args]


class Network:
    """Hosts `names` on one switch: host i has address 10.231.0.(i+1)/24 on
    its `eth0`, its loopback up. `up()` makes it all, `down()` removes it
    all (after stopping any process still in the namespaces: only the
    test's own can be there), `cut(host)` and `restore(host)` take a
    host's link down and up at its switch port."""

    def __init__(self, names: Sequence[str]) -> None:
        tag = f"{PREFIX}-{os.getpid()}-{next(_counter)}"
        self.switch = f"{tag}-switch"
        self.hosts = {
            name: Host(name, f"{tag}-{name}", f"{SUBNET}.{i + 1}", f"p-{name}"[:15])
            for i, name in enumerate(names)
        }
        self.made: list[str] = []

    def __getitem__(self, name: str) -> Host:
        return self.hosts[name]

    def up(self) -> Network:
        try:
            self._make()
        except BaseException:
            self.down()
            raise
        return self

    def _make(self) -> None:
        ip("netns", "add", self.switch)
        self.made.append(self.switch)
        ip("link", "add", "br0", "type", "bridge", netns=self.switch)
        ip("link", "set", "br0", "up", netns=self.switch)
        for host in self.hosts.values():
            ip("netns", "add", host.netns)
            self.made.append(host.netns)
            ip("link", "set", "lo", "up", netns=host.netns)
            # Both ends are made in their namespaces: no name is ever taken
            # in the machine's own.
            ip(
                "link",
                "add",
                "eth0",
                "netns",
                host.netns,
                "type",
                "veth",
                "peer",
                "name",
                host.port,
                "netns",
                self.switch,
            )
            ip("link", "set", host.port, "master", "br0", "up", netns=self.switch)
            ip("addr", "add", f"{host.address}/24", "dev", "eth0", netns=host.netns)
            ip("link", "set", "eth0", "up", netns=host.netns)

    def cut(self, host: str) -> None:
        """Takes the host's link down at the switch: the host's packets
        are dropped both ways (its eth0 loses carrier; its routes stay, so
        nothing fails at once: connections stall)."""
        ip("link", "set", self.hosts[host].port, "down", netns=self.switch)

    def restore(self, host: str) -> None:
        ip("link", "set", self.hosts[host].port, "up", netns=self.switch)

    def down(self) -> None:
        """Stops what still runs in the namespaces (SIGTERM, then SIGKILL
        after 10 s) and deletes them, with their links and the bridge."""
        namespaces = list(reversed(self.made))
        for sig, grace in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 10.0)):
            left = [p for ns in namespaces for p in namespace_pids(ns)]
            if not left:
                break
            for pid in left:
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + grace
            while time.monotonic() < deadline and any(
                namespace_pids(ns) for ns in namespaces
            ):
                time.sleep(0.1)
        for ns in namespaces:
            ip("netns", "delete", ns, check=False)
        self.made.clear()
