#!/usr/bin/env python3
"""Latency of health and worker routes during a flood of half-open
connections larger than the coordinator's descriptor limit.

A coordinator started with `--nofile` open files (soft and hard, so it
cannot raise them) faces `--connections` connections that each send half a
request head and nothing more, reopened as fast as it closes them (on a
thread of this process). Every `--every` seconds, three requests on fresh
connections: `GET /v1/health`, a lease that does not wait (204) and a
heartbeat to a task that does not exist (404). Each must answer within
`--timeout` seconds. Reports, for the first 20 s of the flood and for the
rest, each route's median, p99 and worst latency and its failures, and at
the end the coordinator's connection counters.

    coordinator/benches/flood.py [--seconds 60] [--connections 6000] [--nofile 4096]
"""

from __future__ import annotations

import argparse
import resource
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

import requests

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from farm import Coordinator  # noqa: E402
from flood import Flood  # noqa: E402

#: The flood's first seconds, reported apart (the issue's target holds
#: from 20 s in).
WARMUP = 20.0


def probe(url: str, worker: dict[str, str], timeout: float) -> dict[str, float | None]:
    """Each route's latency in seconds, or None if it failed or timed out."""
    calls = {
        "health": ("GET", "/v1/health", {}, 200),
        "lease": ("POST", "/v1/lease", {"json": {"worker": "w", "build": "b"}}, 204),
        "heartbeat": ("POST", "/v1/tasks/1/heartbeat", {"json": {"epoch": 1}}, 404),
    }
    out: dict[str, float | None] = {}
    for name, (method, path, kwargs, status) in calls.items():
        start = time.monotonic()
        try:
            r = requests.request(
                method,
                url + path,
                headers=worker,
                timeout=timeout,
                **kwargs,  # type: ignore[arg-type]
            )
            out[name] = time.monotonic() - start if r.status_code == status else None
        except requests.RequestException:
            out[name] = None
    return out


def summary(samples: list[float | None]) -> str:
    ok = sorted(s for s in samples if s is not None)
    failed = len(samples) - len(ok)
    if not ok:
        return f"{len(samples)} probes, all failed"
    p99 = ok[min(len(ok) - 1, int(0.99 * len(ok)))]
    return (
        f"{len(samples)} probes: median {statistics.median(ok) * 1000:.1f} ms, "
        f"p99 {p99 * 1000:.1f} ms, worst {ok[-1] * 1000:.1f} ms, failed {failed}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--connections", type=int, default=6000)
    ap.add_argument("--nofile", type=int, default=4096)
    ap.add_argument("--every", type=float, default=0.5)
    ap.add_argument("--timeout", type=float, default=3.0)
    args = ap.parse_args()
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, 65536), hard))
    with tempfile.TemporaryDirectory() as tmp:
        c = Coordinator(Path(tmp) / "farm", nofile=args.nofile).start()
        try:
            worker = c.auth("worker")
            windows: dict[str, dict[str, list[float | None]]] = {
                "first 20 s": {},
                "from 20 s": {},
            }
            with Flood(c.port, args.connections) as flood:
                start = time.monotonic()
                while (t := time.monotonic() - start) < args.seconds:
                    window = windows["first 20 s" if t < WARMUP else "from 20 s"]
                    for route, latency in probe(c.url, worker, args.timeout).items():
                        window.setdefault(route, []).append(latency)
                    time.sleep(args.every)
                closed = flood.closed_by_server
                peak = flood.peak
            alive = c.running
            metrics = c.get("/metrics", role="worker").text
        finally:
            c.kill(signal.SIGTERM)
    print(
        f"flood of {args.connections} half-open connections against a coordinator "
        f"allowed {args.nofile} descriptors, {args.seconds:.0f} s; "
        f"the flood held at most {peak} open, the coordinator closed {closed}"
    )
    for name, routes in windows.items():
        for route, samples in routes.items():
            print(f"  {name:>10} {route:>9}: {summary(samples)}")
    for line in metrics.splitlines():
        if line.startswith("dusk_connections_"):
            print(f"  {line}")
    print(f"  coordinator alive at the end: {alive}")


if __name__ == "__main__":
    main()
