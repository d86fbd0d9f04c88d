"""The command at a terminal and in pipes: suggestions for typos, escaped
coordinator text, grammar, `dusk rename`, `dusk delete` asking first, and
a closed pipe ending quietly (a real subprocess against a real HTTP
server)."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import pytest
import responses

import dusk
from dusk import DuskError, cli
from dusk.text import plural, printable

from .conftest import TOKEN, URL, error_body, job_json, posted

pytestmark = pytest.mark.usefixtures("fake_coordinator_env")

# ---------------------------------------------------------- suggestions


def usage_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as caught:
        cli.main(argv)
    assert caught.value.code == 2
    return capsys.readouterr().err


def test_a_mistyped_command_gets_a_suggestion(
    capsys: pytest.CaptureFixture[str],
) -> None:
    err = usage_error(["sbumit", "scene.json"], capsys)
    assert err.splitlines()[-1] == (
        "dusk: error: unknown command 'sbumit'; did you mean submit?"
    )
    err = usage_error(["stauts", "3"], capsys)
    assert "did you mean status?" in err


def test_a_command_nothing_like_any_lists_them(
    capsys: pytest.CaptureFixture[str],
) -> None:
    err = usage_error(["xyzzy"], capsys)
    assert err.splitlines()[-1].startswith(
        "dusk: error: unknown command 'xyzzy'; commands: submit, scene, status,"
    )


def test_a_mistyped_flag_gets_a_suggestion_and_the_commands_usage(
    capsys: pytest.CaptureFixture[str],
) -> None:
    err = usage_error(["submit", "scene.json", "--frmes", "0-9"], capsys)
    lines = err.splitlines()
    assert lines[0].startswith("usage: dusk submit ")
    assert lines[-1] == (
        "dusk submit: error: unrecognized arguments: --frmes 0-9; "
        "--frmes: did you mean --frames?"
    )
    err = usage_error(["submit", "scene.json", "--frmes=0-9"], capsys)
    assert err.splitlines()[-1] == (
        "dusk submit: error: unrecognized argument --frmes=0-9; "
        "did you mean --frames?"
    )
    err = usage_error(["delete", "3", "--froce"], capsys)
    assert err.startswith("usage: dusk delete ")
    assert err.splitlines()[-1].endswith("did you mean --force?")


def test_a_mistyped_global_option_is_named_not_its_value(
    capsys: pytest.CaptureFixture[str],
) -> None:
    err = usage_error(["--coordinatr", "farm:8470", "jobs"], capsys)
    assert err.startswith("usage: dusk [-h]")
    assert err.splitlines()[-1] == (
        "dusk: error: unrecognized argument --coordinatr; "
        "did you mean --coordinator?"
    )


def test_abbreviated_options_still_work(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs", json={"jobs": []})
    assert cli.main(["--coord", URL, "jobs"]) == 0
    assert capsys.readouterr().out == "no jobs\n"


# ------------------------------------------------- coordinator text, escaped


EVIL = "red\x1b[31mtext\x00\x07\x7f\x9b\u202eend\nnext"


def test_printable_escapes_control_characters() -> None:
    assert printable(EVIL) == (
        "red\\x1b[31mtext\\x00\\x07\\x7f\\x9b\\u202eend\\x0anext"
    )
    assert printable("Straße à 17:30 🌇\ttab") == "Straße à 17:30 🌇\\x09tab"
    assert printable("plain") == "plain"


def raw_controls(text: str) -> list[str]:
    """The control characters in `text` besides newlines."""
    return [c for c in text if c != "\n" and printable(c) != c]


def test_status_and_jobs_escape_what_the_coordinator_sent(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    job = job_json(
        7,
        name=EVIL,
        state="running\x1b]0;title\x07",
        error="frame 1:\x1b[2J gone",
        warning="no worker\x00",
        build="dusk\x1b[0m",
        requires=["big\x1b"],
    )
    mock.get(f"{URL}/v1/jobs/7", json=job)
    mock.get(f"{URL}/v1/jobs", json={"jobs": [job]})
    assert cli.main(["status", "7"]) == 0
    assert cli.main(["jobs"]) == 0
    out = capsys.readouterr().out
    assert raw_controls(out) == []
    assert 'job 7 "red\\x1b[31mtext\\x00' in out
    assert "running\\x1b]0;title\\x07" in out
    assert "error    frame 1:\\x1b[2J gone" in out
    assert "warning  no worker\\x00" in out
    assert "build    dusk\\x1b[0m" in out
    assert "requires big\\x1b" in out
    assert out.splitlines()[-1].endswith(
        "red\\x1b[31mtext\\x00\\x07\\x7f\\x9b\\u202eend\\x0anext"
    )


def test_json_output_escapes_them_too(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs/7", json=job_json(7, name=EVIL))
    assert cli.main(["status", "7", "--json"]) == 0
    out = capsys.readouterr().out
    assert raw_controls(out) == []
    assert json.loads(out)["name"] == EVIL


def test_coordinator_error_messages_are_escaped(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(
        f"{URL}/v1/jobs/9",
        status=404,
        json=error_body("not_found", "no job\x1b[8m 9\x00"),
    )
    assert cli.main(["status", "9"]) == 1
    assert capsys.readouterr().err == "dusk: error: no job\\x1b[8m 9\\x00\n"


def test_a_failed_jobs_error_is_escaped(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs/5", json=job_json(5, state="failed", error="bad\x1bc"))
    assert cli.main(["wait", "5", "-q"]) == 1
    assert capsys.readouterr().err == "dusk: error: job 5 failed: bad\\x1bc\n"


# --------------------------------------------------------------- grammar


def test_plural() -> None:
    assert [plural(n, "frame") for n in (0, 1, 2)] == [
        "0 frames",
        "1 frame",
        "2 frames",
    ]
    assert plural(1, "thread") == "1 thread"


def test_one_frame_is_one_frame(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    one = dict(frames_total=1, frames_done=1, frames=job_json()["frames"][:1])
    mock.get(f"{URL}/v1/jobs/7", json=job_json(7, state="done", **one))
    mock.get(f"{URL}/v1/jobs", json={"jobs": [job_json(7, state="done", **one)]})
    mock.post(
        f"{URL}/v1/jobs/7/cancel",
        json=job_json(7, state="cancelled", frames_total=1, frames_done=1),
    )
    mock.post(
        f"{URL}/v1/jobs/7/retry",
        json=job_json(7, state="queued", frames_total=2, frames_done=1),
    )
    assert cli.main(["wait", "7", "-q"]) == 0
    assert cli.main(["jobs"]) == 0
    assert cli.main(["cancel", "7"]) == 0
    assert cli.main(["retry", "7"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "job 7 done: 1/1 frame"
    assert lines[1].split()[:4] == ["7", "done", "1/1", "frame"]
    assert lines[2] == "job 7 cancelled: 1/1 frame kept"
    assert lines[3] == "job 7 queued: 1 frame to render"


def test_no_jobs_says_so(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.get(f"{URL}/v1/jobs", json={"jobs": []})
    assert cli.main(["jobs"]) == 0
    assert capsys.readouterr().out == "no jobs\n"
    assert cli.main(["jobs", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"jobs": []}


# ------------------------------------------------- from_env, job.state


def test_from_env_reads_what_the_cli_reads(
    mock: responses.RequestsMock, tmp_path: Path
) -> None:
    client = dusk.Client.from_env({"DUSK_COORDINATOR": "a:1,b:2", "DUSK_TOKEN": "t"})
    assert client.urls == ("http://a:1", "http://b:2")
    assert client.http.session.headers["Authorization"] == "Bearer t"

    (tmp_path / "address").write_text("coord.test:80\n")
    (tmp_path / "client.token").write_text("from-data\n")
    client = dusk.Client.from_env({"DUSK_DATA": str(tmp_path)})
    assert client.urls == ("http://coord.test:80",)
    mock.get("http://coord.test:80/v1/jobs", json={"jobs": []})
    assert client.jobs() == []
    assert mock.calls[0].request.headers["Authorization"] == "Bearer from-data"


def test_from_env_uses_os_environ_by_default(
    mock: responses.RequestsMock,
) -> None:
    client = dusk.Client.from_env()  # the fixture's DUSK_COORDINATOR, DUSK_TOKEN
    assert (
        client.urls == (URL,)
        and client.http.session.headers["Authorization"] == f"Bearer {TOKEN}"
    )


def test_from_env_without_a_token_says_where_one_comes_from() -> None:
    with pytest.raises(DuskError) as caught:
        dusk.Client.from_env({"DUSK_COORDINATOR": "a:1"})
    assert caught.value.code == "no_token" and "DUSK_TOKEN" in str(caught.value)


def test_job_state_on_listed_jobs_needs_no_request(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.get(
        f"{URL}/v1/jobs",
        json={"jobs": [job_json(9, state="queued"), job_json(8, state="done")]},
    )
    jobs = client.jobs()
    assert [job.state for job in jobs] == ["queued", "done"]
    assert len(mock.calls) == 1


def test_job_state_asks_when_nothing_was_seen(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.get(f"{URL}/v1/jobs/4", json=job_json(4, state="failed"))
    job = dusk.Job(client, 4)
    assert job.state == "failed"
    assert job.state == "failed"
    assert len(mock.calls) == 1


# ------------------------------------------------------- rename, delete


def test_rename(
    mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.patch(f"{URL}/v1/jobs/7", json=job_json(7, name='sunset "final"'))
    assert cli.main(["rename", "7", 'sunset "final"']) == 0
    assert posted(mock.calls[0]) == {"name": 'sunset "final"'}
    assert capsys.readouterr().out == 'job 7 renamed "sunset \\"final\\""\n'


class FakeStdin(io.StringIO):
    def __init__(self, text: str, tty: bool) -> None:
        super().__init__(text)
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


def deletes(mock: responses.RequestsMock) -> int:
    return sum(1 for c in mock.calls if c.request.method == "DELETE")


def test_delete_of_a_running_job_needs_force_without_a_terminal(
    mock: responses.RequestsMock,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr(sys, "stdin", FakeStdin("y\n", tty=False))
    mock.get(f"{URL}/v1/jobs/7", json=job_json(7, state="running"))
    mock.delete(f"{URL}/v1/jobs/7", status=204)
    assert cli.main(["delete", "7"]) == 1
    assert capsys.readouterr().err == (
        'dusk: error: job 7 "scene" is running (1/3 frames); not a terminal to '
        "ask on, so pass --force to delete it\n"
    )
    assert deletes(mock) == 0
    assert cli.main(["delete", "7", "--force"]) == 0
    assert capsys.readouterr().out == "job 7 deleted\n"
    assert deletes(mock) == 1


@pytest.mark.parametrize(
    ("answer", "deleted"),
    [("y\n", True), ("yes\n", True), ("n\n", False), ("\n", False), ("", False)],
)
def test_delete_of_a_queued_job_asks_at_a_terminal(
    mock: responses.RequestsMock,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    answer: str,
    deleted: bool,
) -> None:
    monkeypatch.setattr(sys, "stdin", FakeStdin(answer, tty=True))
    mock.get(f"{URL}/v1/jobs/7", json=job_json(7, state="queued"))
    mock.delete(f"{URL}/v1/jobs/7", status=204)
    assert cli.main(["delete", "7"]) == (0 if deleted else 1)
    captured = capsys.readouterr()
    assert captured.err.startswith(
        'job 7 "scene" is queued (1/3 frames); delete it and its frames? [y/N] '
    )
    assert deletes(mock) == int(deleted)
    if deleted:
        assert captured.out == "job 7 deleted\n"
    else:
        assert captured.out == "" and captured.err.endswith("job 7 not deleted\n")


def test_delete_of_a_finished_job_does_not_ask(
    mock: responses.RequestsMock,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr(sys, "stdin", FakeStdin("", tty=False))
    mock.get(f"{URL}/v1/jobs/7", json=job_json(7, state="done"))
    mock.delete(f"{URL}/v1/jobs/7", status=204)
    assert cli.main(["delete", "7"]) == 0
    assert capsys.readouterr().out == "job 7 deleted\n"


# ------------------------------------------------------ a closed pipe


def many_frames(count: int) -> dict[str, Any]:
    frames = [
        {
            "frame": i,
            "time": 12 + i / 3600,
            "done": False,
            "url": f"/v1/jobs/7/frames/{i}",
        }
        for i in range(count)
    ]
    return job_json(7, frames=frames, frames_total=count, frames_done=0)


class Coordinator(BaseHTTPRequestHandler):
    """A job with 5000 frames (far more output than a pipe holds) and a
    list of 5000 jobs."""

    job = json.dumps(many_frames(5000)).encode()
    jobs = json.dumps(
        {"jobs": [job_json(i, frames=None) for i in range(5000)]}
    ).encode()

    def do_GET(self) -> None:  # noqa: N802 (http.server's name)
        body = {"/v1/jobs/7": self.job, "/v1/jobs": self.jobs}.get(self.path)
        if body is None:
            self.send_error(404)
            return
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args: object) -> None:
        pass


@pytest.fixture
def coordinator() -> Iterator[str]:
    server = ThreadingHTTPServer(("127.0.0.1", 0), Coordinator)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def dusk_env(url: str) -> dict[str, str]:
    env = dict(os.environ, DUSK_COORDINATOR=url, DUSK_TOKEN=TOKEN)
    env.pop("DUSK_DATA", None)
    return env


@pytest.mark.parametrize("command", [["status", "7"], ["jobs"]])
def test_a_closed_pipe_ends_quietly(coordinator: str, command: list[str]) -> None:
    """`dusk status 7 | head -n 1`: the reader leaves after one line."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "dusk", *command],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=dusk_env(coordinator),
    )
    assert proc.stdout is not None and proc.stderr is not None
    first = proc.stdout.readline()
    assert first
    proc.stdout.close()
    err = proc.stderr.read().decode()
    status = proc.wait(timeout=60)
    assert err == ""
    assert status == cli.EXIT_BROKEN_PIPE


def test_a_pipe_into_true_ends_quietly(coordinator: str, tmp_path: Path) -> None:
    """`dusk status 7 | true`: the reader never reads at all."""
    err = tmp_path / "err"
    shell = subprocess.run(
        ["sh", "-c", f'"{sys.executable}" -m dusk status 7 2>"{err}" | true; '],
        env=dusk_env(coordinator),
        timeout=60,
    )
    assert shell.returncode == 0
    assert err.read_text() == ""
