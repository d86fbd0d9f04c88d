"""What the coordinator refuses, through real HTTP: requests without the
right token, an oversized body, a tile of the wrong size; and the client's
one-line errors."""

from __future__ import annotations

import io
import signal
from collections.abc import Iterator
from pathlib import Path

import pytest
import requests
from farm import ROOT, Coordinator, dusk, lease_as, upload_tile
from PIL import Image


@pytest.fixture
def coordinator(tmp_path: Path) -> Iterator[Coordinator]:
    c = Coordinator(tmp_path / "farm", args=["--max-job-bytes", "100000"]).start()
    yield c
    c.kill(signal.SIGTERM)


def test_tokens_are_required_and_roles_kept_apart(coordinator: Coordinator) -> None:
    url = coordinator.url
    assert requests.get(f"{url}/v1/health", timeout=10).status_code == 200
    assert requests.get(f"{url}/v1/jobs", timeout=10).status_code == 401
    wrong = {"Authorization": "Bearer 0123"}
    assert requests.get(f"{url}/v1/jobs", headers=wrong, timeout=10).status_code == 401
    worker = coordinator.auth("worker")
    for method, path in [
        ("get", "/v1/jobs"),
        ("post", "/v1/jobs"),
        ("get", "/v1/jobs/1"),
        ("post", "/v1/jobs/1/cancel"),
        ("get", "/v1/jobs/1/frames/0"),
    ]:
        r = requests.request(method, url + path, headers=worker, json={}, timeout=10)
        assert r.status_code == 403, (method, path, r.text)
        assert r.json()["error"]["code"] == "forbidden"


def test_oversized_bodies_and_wrong_tiles_are_refused(coordinator: Coordinator) -> None:
    url = coordinator.url
    scene = (ROOT / "scenes" / "keyframes.json").read_text()
    body = '{"scene": ' + scene[:-2] + ', "pad": "' + "x" * 200_000 + '"}}'
    r = requests.post(
        f"{url}/v1/jobs",
        data=body,
        timeout=10,
        headers={**coordinator.auth("client"), "Content-Type": "application/json"},
    )
    assert r.status_code == 413 and r.json()["error"]["code"] == "too_large"

    job = int(
        dusk(
            coordinator,
            "submit",
            str(ROOT / "scenes" / "keyframes.json"),
            "--frames",
            "0",
            "--size",
            "32x32",
        ).stdout.split()[-1]
    )
    lease = lease_as(coordinator, "t")
    assert lease["job"] == job
    buffer = io.BytesIO()
    Image.new("RGB", (16, 16)).save(buffer, format="PNG")
    r = upload_tile(coordinator, lease, buffer.getvalue())
    assert r.status_code == 400 and r.json()["error"]["code"] == "bad_tile"
    assert "16×16" in r.json()["error"]["message"]


def test_client_errors_are_one_line(coordinator: Coordinator, tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(
        (ROOT / "scenes" / "keyframes.json").read_text().replace('"fov"', '"fvo"', 1)
    )
    result = dusk(coordinator, "submit", str(bad), check=False)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "fvo" in lines[0], result.stderr
    missing = dusk(coordinator, "status", "999", check=False)
    assert missing.returncode == 1 and "999" in missing.stderr
