"""The coordinator against its own OpenAPI document (issue 18, "A
machine-checked contract"): schemathesis reads the document a live
coordinator serves at /v1/openapi.json, generates requests for every
operation from it (the schema's examples, its boundary values, then
random and deliberately invalid data) and checks each answer: never a
5xx, and always a documented status, content type, headers and body
shape. The client's routes run with the client token, the worker
protocol with the worker token (tests/openapi_hooks.py picks it by the
operation's tag), on the embedded store and on PostgreSQL, each a farm
seeded with a finished job, a running one with a failed attempt and two
workers, so that the answers are not all 404s.

Bounded for `make test`: a fixed seed, EXAMPLES cases an operation in
each phase, no stateful phase (see RELIABILITY.md, "API contract", for
what a run costs and what the runs found)."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter, defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import requests
from farm import ROOT, Coordinator, free_port, upload_tile, wait_until
from PIL import Image

SCHEMATHESIS = Path(sys.executable).parent / "schemathesis"
HOOKS = Path(__file__).resolve().parent / "openapi_hooks.py"
#: Cases an operation (per phase); DUSK_OPENAPI_EXAMPLES raises it for a
#: longer run by hand.
EXAMPLES = int(os.environ.get("DUSK_OPENAPI_EXAMPLES", "5"))
#: The most one run may take, seconds (a hang fails the test).
MAX_SECONDS = int(os.environ.get("DUSK_OPENAPI_SECONDS", "300"))
SEED = 18
#: Everything but the checks that judge refusals (whether an invalid
#: request is refused, which the schema cannot say for every route: a
#: lease asks for no task by id, an unknown id is a 404 on purpose).
CHECKS = ",".join(
    [
        "not_a_server_error",
        "status_code_conformance",
        "content_type_conformance",
        "response_headers_conformance",
        "response_schema_conformance",
    ]
)
#: The phases of a run: all but stateful (the document has no links) on
#: the embedded store; on PostgreSQL, whose answers differ only where the
#: store does, not in what a request's validation refuses, no coverage
#: phase (the boundary values of every parameter, most of a run's cases).
PHASES = {"sqlite": "examples,coverage,fuzzing", "postgres": "examples,fuzzing"}
#: Operations a run does not ask: the stream, and the document itself
#: (which schemathesis leaves out, having read it).
UNASKED = {"GET /v1/events", "GET /v1/openapi.json"}
#: Operations that must have answered at least once with a success.
SUCCEEDS = [
    "GET /v1/jobs",
    "POST /v1/jobs",
    "GET /v1/jobs/{id}",
    "PATCH /v1/jobs/{id}",
    "GET /v1/jobs/{id}/frames",
    "GET /v1/jobs/{id}/frames/{frame}",
    "GET /v1/jobs/{id}/frames/{frame}/attempts",
    "GET /v1/jobs/{id}/frames/{frame}/thumbnail",
    "GET /v1/jobs/{id}/notifications",
    "GET /v1/jobs/{id}/plan",
    "GET /v1/jobs/{id}/timeline",
    "GET /v1/jobs/{id}/scene",
    "GET /v1/farm",
    "GET /v1/workers",
    "POST /v1/workers/{name}/drain",
    "POST /v1/lease",
    "GET /metrics",
]


@pytest.fixture(params=["sqlite", "postgres"])
def coordinator(
    request: pytest.FixtureRequest, tmp_path: Path
) -> Iterator[Coordinator]:
    """A coordinator on the embedded store, and one on PostgreSQL (whose
    column types and errors differ from SQLite's); objects in the data
    folder on both."""
    args = []
    if request.param == "postgres":
        args = ["--database", request.getfixturevalue("postgres").url]
    c = Coordinator(tmp_path / "farm", args=args).start()
    yield c
    c.kill(signal.SIGTERM)


def submit_job(c: Coordinator, **extra: Any) -> int:
    """A job of scenes/minimal.json at 32×32 in tiles of 16: 4 tasks."""
    scene = json.loads((ROOT / "scenes" / "minimal.json").read_text())
    body = {"scene": scene, "overrides": {"width": 32, "height": 32}}
    r = requests.post(
        f"{c.url}/v1/jobs",
        json={**body, "split": {"tile": 16}, **extra},
        headers=c.auth("client"),
        timeout=30,
    )
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def lease(c: Coordinator, worker: str) -> dict[str, Any]:
    r = requests.post(
        f"{c.url}/v1/lease",
        json={"worker": worker, "build": "b", "features": ["drain", "formats"]},
        headers=c.auth("worker"),
        timeout=10,
    )
    assert r.status_code == 200, r.text
    return dict(r.json())


def tile(c: Coordinator, lease: dict[str, Any]) -> None:
    _, _, width, height = lease["rect"]
    png = io.BytesIO()
    Image.new("RGB", (width, height), (200, 120, 40)).save(png, format="PNG")
    r = upload_tile(c, lease, png.getvalue())
    assert r.status_code == 200, r.text


def seed(c: Coordinator) -> None:
    """Something for each route to show: job 1 done (its frame 0 written,
    the delivery of its end to a receiver that is not there pending), job
    2 running with a failed attempt and a live lease (worker `w2`
    rendering), worker `w1` idle."""
    done = submit_job(c, name="done", notify=f"http://127.0.0.1:{free_port()}/hook")
    for _ in range(4):
        tile(c, lease(c, "w1"))
    running = submit_job(c, name="running")
    failed = lease(c, "w2")
    r = requests.post(
        f"{c.url}/v1/tasks/{failed['task']}/fail",
        json={
            "epoch": failed["epoch"],
            "worker": "w2",
            "message": "a failure",
            "log": "w2: a log",
            "lease_secret": failed["lease_secret"],
        },
        headers=c.auth("worker"),
        timeout=10,
    )
    assert r.status_code == 200, r.text
    lease(c, "w2")
    wait_until("job 1's frame", lambda: c.job(done)["state"] == "done", timeout=60)
    assert c.job(running)["state"] == "running"


def schemathesis(
    c: Coordinator, phases: str, cwd: Path
) -> tuple[subprocess.CompletedProcess[str], float]:
    """One bounded schemathesis run of every operation but the event
    stream (tests/test_events.py's: it never ends), in `phases`; its
    process and seconds."""
    command = [
        str(SCHEMATHESIS),
        "run",
        f"{c.url}/v1/openapi.json",
        "--checks",
        CHECKS,
        "--phases",
        phases,
        "--max-examples",
        str(EXAMPLES),
        "--seed",
        str(SEED),
        "--request-timeout",
        "20",
        "--generation-database",
        "none",
        "--suppress-health-check",
        "all",
        # One at a time: hypothesis describing its strategies from two
        # threads at once hit CPython 3.11's "AST constructor recursion
        # depth mismatch" (a SystemError in ast.parse) here.
        "--workers",
        "1",
        "--no-color",
        "--report",
        "ndjson",
        "--report-dir",
        str(cwd / "report"),
        "--exclude-path",
        "/v1/events",
    ]
    env = dict(
        os.environ,
        SCHEMATHESIS_HOOKS=str(HOOKS),
        DUSK_OPENAPI_CLIENT_TOKEN=c.token("client"),
        DUSK_OPENAPI_WORKER_TOKEN=c.token("worker"),
        NO_COLOR="1",
    )
    started = time.monotonic()
    result = subprocess.run(
        command, cwd=cwd, env=env, capture_output=True, text=True, timeout=MAX_SECONDS
    )
    return result, time.monotonic() - started


def statuses(report: Path) -> dict[str, Counter[int]]:
    """The statuses each operation answered, from the run's NDJSON report."""
    answered: dict[str, Counter[int]] = defaultdict(Counter)
    for path in report.glob("*.ndjson"):
        for line in path.read_text().splitlines():
            event = json.loads(line).get("ScenarioFinished")
            if not event:
                continue
            recorder = event["recorder"]
            for interaction in (recorder.get("interactions") or {}).values():
                response = interaction.get("response") or {}
                if "status_code" in response:
                    answered[recorder["label"]][response["status_code"]] += 1
    return answered


def operations() -> set[str]:
    """Every operation of the committed document, as `METHOD /path`."""
    document = json.loads((ROOT / "coordinator" / "openapi.json").read_text())
    return {
        f"{method.upper()} {path}"
        for path, item in document["paths"].items()
        for method in item
        if method in ("get", "put", "post", "delete", "head", "patch")
    }


def summary(output: str) -> str:
    """The closing lines of a schemathesis run."""
    lines = output.strip().splitlines()
    start = next(
        (i for i, line in enumerate(lines) if "SUMMARY" in line),
        max(0, len(lines) - 40),
    )
    return "\n".join(lines[start:])


def test_every_answer_matches_the_document(
    coordinator: Coordinator, request: pytest.FixtureRequest, tmp_path: Path
) -> None:
    seed(coordinator)
    stack = request.node.callspec.params["coordinator"]
    result, seconds = schemathesis(coordinator, PHASES[stack], tmp_path)
    print(f"\nschemathesis ({stack}, {seconds:.1f} s):\n{summary(result.stdout)}")
    assert result.returncode == 0, result.stdout[-20000:] + result.stderr[-4000:]
    assert coordinator.running, coordinator.log.read_text()[-4000:]
    answered = statuses(tmp_path / "report")
    # Every operation was asked, and the seeded farm gave each of these a
    # real answer (not only refusals) to check against its schema.
    assert set(answered) == operations() - UNASKED, sorted(answered)
    for operation in SUCCEEDS:
        assert any(s < 300 for s in answered[operation]), (
            operation,
            answered[operation],
        )


def test_the_served_document_is_the_committed_one(tmp_path: Path) -> None:
    coordinator = Coordinator(tmp_path / "farm").start()
    try:
        r = requests.get(f"{coordinator.url}/v1/openapi.json", timeout=10)
    finally:
        coordinator.kill(signal.SIGTERM)
    assert r.status_code == 200
    assert r.headers["content-type"] == "application/json"
    committed = (ROOT / "coordinator" / "openapi.json").read_text()
    assert r.text == committed, "coordinator/openapi.json is stale: run make openapi"
    assert r.json()["openapi"].startswith("3.1")
