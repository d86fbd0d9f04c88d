"""Several coordinators: failover on no answer or a 5xx, stickiness, lists."""

from __future__ import annotations

import io
import logging
from pathlib import Path
from typing import Any, cast

import pytest
import requests
import responses
import urllib3.exceptions

import dusk
from dusk import CoordinatorUnreachable, DuskError, cli
from dusk.config import coordinator_urls, resolve
from dusk.http import Transport

from .conftest import TOKEN, error_body, job_json

A = "http://coord-a.test"
B = "http://coord-b.test"
C = "http://coord-c.test"
PNG = b"\x89PNG\r\n\x1a\nframe"


def refused() -> requests.ConnectionError:
    """What requests raises when nothing listens: the request never left."""
    reason = urllib3.exceptions.NewConnectionError(
        cast(Any, None),
        "Failed to establish a new connection: [Errno 111] Connection refused",
    )
    return requests.ConnectionError(
        urllib3.exceptions.MaxRetryError(cast(Any, None), "/", reason)
    )


def two(**kwargs: Any) -> dusk.Client:
    return dusk.Client([A, B], TOKEN, backoff=0, **kwargs)


def hosts(mock: responses.RequestsMock) -> list[str]:
    """Which coordinator each request went to, in order."""
    return [str(c.request.url).split("/")[2].split(".")[0] for c in mock.calls]


def test_a_connection_error_fails_over_to_the_next(
    mock: responses.RequestsMock, caplog: pytest.LogCaptureFixture
) -> None:
    mock.get(f"{A}/v1/jobs", body=requests.ConnectionError("connection reset"))
    mock.get(f"{B}/v1/jobs", json={"jobs": []})
    with caplog.at_level(logging.INFO, logger="dusk"):
        assert two().jobs() == []
    assert hosts(mock) == ["coord-a", "coord-b"]
    assert [r.getMessage() for r in caplog.records] == [
        f"GET /v1/jobs: coordinator {A} failed (connection reset); "
        f"failing over to {B}"
    ]
    assert caplog.records[0].levelno == logging.INFO


def test_a_timeout_fails_over_to_the_next(mock: responses.RequestsMock) -> None:
    mock.get(f"{A}/v1/jobs/7", body=requests.ReadTimeout("read timed out"))
    mock.get(f"{B}/v1/jobs/7", json=job_json())
    assert two().job(7).id == 7
    assert hosts(mock) == ["coord-a", "coord-b"]


def test_a_503_fails_over_to_the_next(mock: responses.RequestsMock) -> None:
    mock.get(f"{A}/v1/jobs/7", status=503, json=error_body("internal", "shutting down"))
    mock.get(f"{B}/v1/jobs/7", json=job_json())
    assert two(retries=0).job(7).id == 7
    assert hosts(mock) == ["coord-a", "coord-b"]


@pytest.mark.parametrize(
    ("status", "code"), [(404, "not_found"), (409, "conflict"), (400, "bad_request")]
)
def test_a_4xx_is_final(mock: responses.RequestsMock, status: int, code: str) -> None:
    mock.get(f"{A}/v1/jobs/7", status=status, json=error_body(code, "no"))
    mock.get(f"{B}/v1/jobs/7", json=job_json())
    with pytest.raises(DuskError) as caught:
        two().job(7)
    assert (caught.value.status, caught.value.code) == (status, code)
    assert hosts(mock) == ["coord-a"]


def test_a_409_on_an_action_is_final(mock: responses.RequestsMock) -> None:
    mock.post(
        f"{A}/v1/jobs/7/cancel",
        status=409,
        json=error_body("conflict", "job 7 is already done"),
    )
    mock.post(f"{B}/v1/jobs/7/cancel", json=job_json(state="cancelled"))
    with pytest.raises(DuskError, match="already done"):
        dusk.Job(two(), 7).cancel()
    assert hosts(mock) == ["coord-a"]


def test_requests_stick_to_the_coordinator_that_answered(
    mock: responses.RequestsMock,
) -> None:
    client = dusk.Client([A, B, C], TOKEN, backoff=0)
    mock.get(f"{A}/v1/jobs", body=refused())
    mock.get(f"{A}/v1/jobs", json={"jobs": []})  # A is back: not asked
    mock.get(f"{B}/v1/jobs", status=502, body="bad gateway")
    mock.get(f"{C}/v1/jobs", json={"jobs": []})
    mock.get(f"{C}/v1/jobs/7", json=job_json())
    assert client.url == A
    client.jobs()
    assert client.url == C
    client.jobs()
    client.job(7)
    assert hosts(mock) == ["coord-a", "coord-b", "coord-c", "coord-c", "coord-c"]
    assert client.urls == (A, B, C)


def test_the_order_wraps_around_from_the_last_good_one(
    mock: responses.RequestsMock,
) -> None:
    client = two()
    mock.get(f"{A}/v1/jobs", body=refused())
    mock.get(f"{B}/v1/jobs", json={"jobs": []})
    client.jobs()
    mock.replace(responses.GET, f"{B}/v1/jobs", body=refused())
    mock.replace(responses.GET, f"{A}/v1/jobs", json={"jobs": []})
    client.jobs()
    assert hosts(mock) == ["coord-a", "coord-b", "coord-b", "coord-a"]
    assert client.url == A


def test_when_every_coordinator_fails_the_try_is_retried(
    mock: responses.RequestsMock,
) -> None:
    mock.get(f"{A}/v1/jobs", body=refused())
    mock.get(f"{B}/v1/jobs", body=requests.ReadTimeout("read timed out"))
    client = two(retries=1, timeout=2.5)
    with pytest.raises(CoordinatorUnreachable) as caught:
        client.jobs()
    assert hosts(mock) == ["coord-a", "coord-b", "coord-a", "coord-b"]
    assert str(caught.value) == (
        f"cannot reach any coordinator: {A}: Connection refused; "
        f"{B}: no answer within 2.5 s"
    )
    assert caught.value.url == B and caught.value.code == "unreachable"
    assert client.url == A, "no coordinator answered: the start is kept"


def test_the_last_failure_is_raised(mock: responses.RequestsMock) -> None:
    mock.get(f"{A}/v1/jobs", body=refused())
    mock.get(f"{B}/v1/jobs", status=503, json=error_body("internal", "disk full"))
    with pytest.raises(DuskError) as caught:
        two(retries=0).jobs()
    assert (caught.value.status, caught.value.message) == (503, "disk full")


def test_an_action_fails_over_only_when_it_never_reached_the_coordinator(
    mock: responses.RequestsMock,
) -> None:
    # Actions are not safe to send twice: a read timeout or a 503 may mean
    # the first coordinator carried the cancel out.
    route = "/v1/jobs/7/cancel"
    mock.post(f"{B}{route}", json=job_json(state="cancelled"))
    mock.post(f"{A}{route}", body=requests.ReadTimeout("read timed out"))
    with pytest.raises(CoordinatorUnreachable, match=f"at {A}: no answer"):
        dusk.Job(two(), 7).cancel()
    mock.replace(
        responses.POST, f"{A}{route}", status=503, json=error_body("internal", "x")
    )
    with pytest.raises(DuskError) as caught:
        dusk.Job(two(), 7).cancel()
    assert caught.value.status == 503
    assert hosts(mock) == ["coord-a", "coord-a"]

    mock.replace(responses.POST, f"{A}{route}", body=refused())
    assert dusk.Job(two(), 7).cancel().state == "cancelled"
    assert hosts(mock)[2:] == ["coord-a", "coord-b"]


def test_an_upload_is_sent_whole_to_the_next(
    mock: responses.RequestsMock, tmp_path: Path
) -> None:
    mesh = tmp_path / "mesh.obj"
    mesh.write_bytes(b"v 0 0 0\n" * 1000)
    route = "/v1/assets/abc"
    received: list[bytes] = []

    def put(request: requests.PreparedRequest) -> tuple[int, dict[str, str], str]:
        body = request.body
        received.append(body if isinstance(body, bytes) else cast(Any, body).read())
        return 201, {}, "{}"

    mock.put(f"{A}{route}", status=500, json=error_body("internal", "disk full"))
    mock.add_callback(responses.PUT, f"{B}{route}", callback=put)
    transport = Transport([A, B], TOKEN, backoff=0)
    transport.request(
        "PUT", route, body=lambda: mesh.open("rb"), expect=(201,), retry=True
    )
    assert received == [mesh.read_bytes()]
    assert hosts(mock) == ["coord-a", "coord-b"]


class _CutShort(io.RawIOBase):
    """A response body whose connection drops after a few bytes."""

    def __init__(self, head: bytes) -> None:
        self.head = head

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        if self.head:
            size = len(self.head)
            buffer[:size] = self.head
            self.head = b""
            return size
        raise ConnectionResetError(104, "Connection reset by peer")


def frames_job(mock: responses.RequestsMock, url: str) -> None:
    mock.get(f"{url}/v1/jobs/7", json=job_json())


def test_a_frame_download_fails_over(
    mock: responses.RequestsMock, tmp_path: Path
) -> None:
    frames_job(mock, A)
    mock.get(f"{A}/v1/jobs/7/frames/0", status=503, body="down")
    mock.get(f"{B}/v1/jobs/7/frames/0", body=PNG, content_type="image/png")
    paths = dusk.Job(two(retries=0), 7).fetch(tmp_path)
    assert [p.read_bytes() for p in paths] == [PNG]
    assert hosts(mock) == ["coord-a", "coord-a", "coord-b"]


def test_a_download_cut_short_is_asked_of_the_next(
    mock: responses.RequestsMock, tmp_path: Path
) -> None:
    frames_job(mock, A)
    mock.get(
        f"{A}/v1/jobs/7/frames/0",
        body=io.BufferedReader(_CutShort(PNG[:4])),
        content_type="image/png",
    )
    mock.get(f"{B}/v1/jobs/7/frames/0", body=PNG, content_type="image/png")
    client = two()
    paths = dusk.Job(client, 7).fetch(tmp_path)
    assert [p.read_bytes() for p in paths] == [PNG]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["0000.png"]
    assert hosts(mock) == ["coord-a", "coord-a", "coord-b"]
    assert client.url == B


def test_a_download_cut_short_everywhere_fails(
    mock: responses.RequestsMock, tmp_path: Path
) -> None:
    frames_job(mock, A)
    for url in (A, B):
        mock.get(
            f"{url}/v1/jobs/7/frames/0",
            body=io.BufferedReader(_CutShort(PNG[:4])),
            content_type="image/png",
        )
    with pytest.raises(CoordinatorUnreachable, match="cannot reach any coordinator"):
        dusk.Job(two(), 7).fetch(tmp_path)
    assert list(tmp_path.iterdir()) == []
    assert hosts(mock) == ["coord-a", "coord-a", "coord-b"]


def test_one_coordinator_behaves_as_before(mock: responses.RequestsMock) -> None:
    client = dusk.Client(A, TOKEN, retries=0)
    mock.get(f"{A}/v1/jobs", body=refused())
    with pytest.raises(
        CoordinatorUnreachable,
        match=f"^cannot reach the coordinator at {A}: Connection refused$",
    ):
        client.jobs()
    assert repr(client) == f"Client({A!r})"
    assert repr(two()) == f"Client({[A, B]!r})"


# ---------------------------------------------------------------- lists


@pytest.mark.parametrize(
    "given",
    [
        "coord-a.test, http://coord-b.test/",
        ["coord-a.test", "http://coord-b.test/"],
        ("http://coord-a.test", "coord-b.test"),
    ],
)
def test_lists_and_comma_separated_strings(given: str | list[str]) -> None:
    assert coordinator_urls(given) == (A, B)
    assert dusk.Client(given, TOKEN).urls == (A, B)


def test_one_address_is_a_list_of_one() -> None:
    assert coordinator_urls("127.0.0.1:8470") == ("http://127.0.0.1:8470",)


def test_the_environment_and_the_flag_take_lists(tmp_path: Path) -> None:
    (tmp_path / "address").write_text("127.0.0.1:43121")
    (tmp_path / "client.token").write_text("t")
    env = {"DUSK_COORDINATOR": "coord-a.test,coord-b.test:8470"}
    settings = resolve(data=tmp_path, env=env)
    assert settings.urls == (A, "http://coord-b.test:8470")
    assert settings.url_source == "DUSK_COORDINATOR"
    flag = resolve(f"{B},{A}", data=tmp_path, env=env)
    assert (flag.urls, flag.url_source) == ((B, A), "--coordinator")


@pytest.mark.parametrize(
    ("given", "message"),
    [
        ("coord-a.test,,coord-b.test", "address 2 of 3 is empty"),
        ("coord-a.test,", "address 2 of 2 is empty"),
        (" , ", "address 1 of 2 is empty"),
        ("", "address 1 of 1 is empty"),
        (["coord-a.test", " "], "address 2 of 2 is empty"),
        ([], "the list of coordinators is empty"),
        ("coord-a.test,ftp://coord-b.test", "coordinator address 'ftp://coord-b.test'"),
        (["coord-a.test,coord-b.test"], "one address per list item"),
        (["coord-a.test", 8470], "8470 is not a string"),
    ],
)
def test_bad_list_elements_are_refused(given: Any, message: str) -> None:
    with pytest.raises(DuskError, match=message) as caught:
        coordinator_urls(given)
    assert caught.value.code == "bad_config"
    with pytest.raises(DuskError, match=message):
        dusk.Client(given, TOKEN)


def test_the_command_fails_over_and_refuses_bad_lists(
    mock: responses.RequestsMock,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.delenv("DUSK_DATA", raising=False)
    monkeypatch.setenv("DUSK_TOKEN", TOKEN)
    monkeypatch.setenv("DUSK_COORDINATOR", f"{A},{B}")
    mock.get(f"{A}/v1/jobs", body=refused())
    mock.get(f"{B}/v1/jobs", json={"jobs": []})
    assert cli.main(["jobs"]) == 0
    assert hosts(mock) == ["coord-a", "coord-b"]

    assert cli.main(["--coordinator", f"{A},,{B}", "jobs"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == (
        f"dusk: error: coordinator addresses '{A},,{B}': address 2 of 3 is empty"
    )
