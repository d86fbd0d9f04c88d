"""Time ranges and stills: parsing, the animation block they become, the
refusals before anything is sent, and `dusk submit --times/--time`."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
import responses

import dusk
from dusk import DuskError, TimeRange, cli
from dusk.times import MAX_FRAMES, format_time_of_day, parse_time, still_overrides

from .conftest import URL, error_body, job_json, posted


@pytest.mark.parametrize(
    ("text", "hours"),
    [
        ("17", 17.0),
        ("17.5", 17.5),
        (" 17.25 ", 17.25),
        ("17:30", 17.5),
        ("9:06", 9.1),
        ("17:30:36", 17.51),
        ("25:00", 25.0),
        (16.5, 16.5),
        (12, 12.0),
    ],
)
def test_times_are_decimal_hours_or_clock_times(
    text: str | float, hours: float
) -> None:
    assert parse_time(text) == pytest.approx(hours, abs=1e-12)


def test_half_past_is_exactly_half_an_hour() -> None:
    # The same float as the decimal, so the farm and a local render agree.
    assert parse_time("17:30") == 17.5
    assert parse_time("12:15") == 12.25


@pytest.mark.parametrize("bad", ["17:75", "17:5", "half past five", "", "nan", "inf"])
def test_a_bad_time_is_refused(bad: str) -> None:
    with pytest.raises(DuskError) as caught:
        parse_time(bad)
    assert caught.value.code == "bad_times"
    assert repr(bad) in str(caught.value)


@pytest.mark.parametrize(
    ("hours", "text", "with_seconds"),
    [
        (17.5, "17:30", "17:30:00"),
        (16.5 + 1 / 300, "16:30:12", "16:30:12"),
        (16.5 + 0.001, "16:30:03.6", "16:30:03.6"),
        (12.45, "12:27", "12:27:00"),
        (0.0, "0:00", "0:00:00"),
        (25.25, "25:15", "25:15:00"),
        (-1.5, "-1:30", "-1:30:00"),
    ],
)
def test_times_of_day_are_shown_as_clock_times(
    hours: float, text: str, with_seconds: str
) -> None:
    assert format_time_of_day(hours) == text
    assert format_time_of_day(hours, seconds=True) == with_seconds


def test_a_range_is_the_animation_block() -> None:
    times = TimeRange.parse("12:15-12:45", step=0.1)
    assert times == TimeRange(12.25, 12.75, 0.1)
    assert times.num_frames == 6
    assert times.overrides() == {
        "startTimeOfDay": 12.25,
        "timeIncrement": 0.1,
        "numFrames": 6,
    }
    assert times.frame_time(2) == 12.25 + 2 * 0.1


def test_a_range_not_a_whole_number_of_steps_ends_at_the_nearest_step() -> None:
    # 8 minutes at 3 minutes a frame: 2.67 steps, rounded to 3, so the last
    # frame is 12:09, one minute after the end.
    after = TimeRange.parse("12:00-12:08", step="0:03")
    assert after.num_frames == 4
    assert format_time_of_day(after.last) == "12:09"
    # 7 minutes: 2.33 steps, rounded to 2, the last frame 12:06, before it.
    before = TimeRange.parse("12:00-12:07", step="0:03")
    assert before.num_frames == 3
    assert format_time_of_day(before.last) == "12:06"
    # Half a step rounds up.
    assert TimeRange(17.0, 17.25, 0.1).num_frames == 4
    # Floating-point noise does not lose the end: 0.5 / 0.1 is 4.999...
    assert TimeRange(17.0, 17.5, 0.1).num_frames == 6


def test_one_time_is_one_frame() -> None:
    assert TimeRange.parse("17-17", step=1).num_frames == 1


def test_the_step_from_fps_and_speed() -> None:
    times = TimeRange.parse("16:30-18:00", fps=30, speed=0.1)
    assert times.step == 0.1 / 30
    assert times.num_frames == 451
    assert TimeRange.of(16.5, 18, fps=24, speed="0:06").step == 0.1 / 24


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (
            lambda: TimeRange.parse("18:00-17:00", step=0.1),
            "times 18:00-17:00: the end (17:00) is before the start (18:00)",
        ),
        (
            lambda: TimeRange.parse("17-18", step=0),
            "times 17:00-18:00: the step must be more than 0 hours, got 0",
        ),
        (
            lambda: TimeRange(17, 18, -0.5),
            "times 17:00-18:00: the step must be more than 0 hours, got -0.5",
        ),
        (
            lambda: TimeRange.parse("0-48.5", step=1),
            "times 0:00-48:30: 48.5 hours; a range may span at most 48 hours",
        ),
        (
            lambda: TimeRange.parse("0-48", step=0.0001),
            f"times 0:00-48:00 every 0.0001 h: 480001 frames; the farm takes at "
            f"most {MAX_FRAMES} frames a job (use a longer step)",
        ),
        (
            lambda: TimeRange.parse("17:00", step=0.1),
            "times '17:00': expected START-END, e.g. 17:00-17:30",
        ),
        (
            lambda: TimeRange.parse("17-18"),
            "times: a range needs a step (hours between frames), or fps and "
            "speed (hours of the day a second of video)",
        ),
        (
            lambda: TimeRange.parse("17-18", step=0.1, speed=1, fps=30),
            "times: give the step, or fps and speed, not both",
        ),
        (
            lambda: TimeRange.parse("17-18", fps=0, speed=1),
            "times: fps must be more than 0, got 0",
        ),
        (
            lambda: TimeRange(17, float("nan"), 0.1),
            "times: end nan is not a finite number of hours",
        ),
    ],
)
def test_bad_ranges_are_refused_in_one_line(
    build: Callable[[], object], message: str
) -> None:
    with pytest.raises(DuskError) as caught:
        build()
    assert caught.value.code == "bad_times"
    assert str(caught.value) == message


def test_the_limits_themselves_are_allowed() -> None:
    assert TimeRange(0, 48, 1).num_frames == 49
    step = 1 / 3600
    assert TimeRange(0, (MAX_FRAMES - 1) * step, step).num_frames == MAX_FRAMES
    with pytest.raises(DuskError):
        TimeRange(0, MAX_FRAMES * step, step)


def test_a_still_keeps_the_scenes_increment_else_one() -> None:
    scene = {"animation": {"startTimeOfDay": 12, "timeIncrement": 0.05, "numFrames": 9}}
    assert still_overrides("17:30", scene) == {
        "startTimeOfDay": 17.5,
        "timeIncrement": 0.05,
        "numFrames": 1,
    }
    assert still_overrides(9, {"root": {}}) == {
        "startTimeOfDay": 9.0,
        "timeIncrement": 1.0,
        "numFrames": 1,
    }


# ------------------------------------------------------------ Client.submit


BALL = {"root": {"children": [{"type": "sphere"}]}}


def test_submit_a_time_range(client: dusk.Client, mock: responses.RequestsMock) -> None:
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(3))
    client.submit(
        BALL,
        times=TimeRange.parse("17:00-17:30", step=0.05),
        frames="0-10x5",
        overrides={"numFrames": 99, "aa": 2},
        size="64x48",
    )
    body = posted(mock.calls[0])
    assert body["overrides"] == {
        "numFrames": 11,
        "startTimeOfDay": 17.0,
        "timeIncrement": 0.05,
        "aa": 2,
        "width": 64,
        "height": 48,
    }
    assert body["frames"] == "0-10x5"


def test_submit_a_still(client: dusk.Client, mock: responses.RequestsMock) -> None:
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(3))
    scene = dict(BALL, animation={"timeIncrement": 0.2, "numFrames": 5})
    client.submit(scene, time="6:45")
    assert posted(mock.calls[0])["overrides"] == {
        "startTimeOfDay": 6.75,
        "timeIncrement": 0.2,
        "numFrames": 1,
    }


def test_submit_refuses_a_range_and_a_still_together(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    with pytest.raises(DuskError) as caught:
        client.submit(BALL, times=TimeRange(17, 18, 0.5), time=17)
    assert caught.value.code == "bad_times"
    assert len(mock.calls) == 0


def test_the_farms_refusal_says_what_the_range_came_to(
    client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.post(
        f"{URL}/v1/jobs",
        status=413,
        json=error_body("too_large", "frames: 21 frames, the limit is 10"),
    )
    with pytest.raises(DuskError) as caught:
        client.submit(BALL, times=TimeRange(12, 13, 0.05))
    assert caught.value.status == 413 and caught.value.code == "too_large"
    assert str(caught.value) == (
        "frames: 21 frames, the limit is 10 (times 12:00-13:00 every 0.05 h: 21 frames)"
    )


# ---------------------------------------------------------------- the CLI


@pytest.fixture
def ball(tmp_path: Path) -> Path:
    path = tmp_path / "ball.json"
    path.write_text(json.dumps(BALL))
    return path


@pytest.mark.usefixtures("fake_coordinator_env")
@pytest.mark.parametrize(
    ("flags", "overrides"),
    [
        (
            ["--times", "17:00-17:30", "--step", "0:03"],
            {"startTimeOfDay": 17.0, "timeIncrement": 0.05, "numFrames": 11},
        ),
        (
            ["--times", "16.5-18", "--fps", "30", "--speed", "0.1"],
            {"startTimeOfDay": 16.5, "timeIncrement": 0.1 / 30, "numFrames": 451},
        ),
        (
            # --fps defaults to the video's 30.
            ["--times", "16.5-18", "--speed", "0.1"],
            {"startTimeOfDay": 16.5, "timeIncrement": 0.1 / 30, "numFrames": 451},
        ),
        (
            ["--time", "17:45"],
            {"startTimeOfDay": 17.75, "timeIncrement": 1.0, "numFrames": 1},
        ),
    ],
)
def test_cli_submit_times(
    mock: responses.RequestsMock,
    ball: Path,
    capsys: pytest.CaptureFixture[str],
    flags: list[str],
    overrides: dict[str, float],
) -> None:
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(4))
    assert cli.main(["submit", str(ball), *flags, "--frames", "0"]) == 0
    body = posted(mock.calls[0])
    assert body["overrides"] == overrides
    assert body["frames"] == "0"
    assert capsys.readouterr().out.splitlines()[-1] == "4"


@pytest.mark.usefixtures("fake_coordinator_env")
@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (
            ["--times", "18-17", "--step", "0.1"],
            "times 18:00-17:00: the end (17:00) is before the start (18:00)",
        ),
        (
            ["--times", "17-18", "--step", "-0.1"],
            "times 17:00-18:00: the step must be more than 0 hours, got -0.1",
        ),
        (
            ["--times", "0-49", "--step", "1"],
            "times 0:00-49:00: 49 hours; a range may span at most 48 hours",
        ),
        (
            ["--times", "0-40", "--step", "0.0001"],
            "times 0:00-40:00 every 0.0001 h: 400001 frames; the farm takes at "
            "most 100000 frames a job (use a longer step)",
        ),
        (
            ["--times", "17-18"],
            "--times 17-18 needs --step HOURS, or --speed HOURS_PER_SECOND "
            "with --fps N",
        ),
        (["--step", "0.1"], "--step needs --times START-END"),
        (["--time", "7:60"], "time '7:60': expected hours, e.g. 17.5 or 17:30"),
    ],
)
def test_cli_refuses_bad_ranges_before_sending_anything(
    mock: responses.RequestsMock,
    ball: Path,
    capsys: pytest.CaptureFixture[str],
    flags: list[str],
    message: str,
) -> None:
    assert cli.main(["submit", str(ball), *flags]) == 1
    captured = capsys.readouterr()
    assert captured.err == f"dusk: error: {message}\n"
    assert captured.out == ""
    assert len(mock.calls) == 0


def test_cli_a_range_and_a_still_are_a_usage_error(
    ball: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as caught:
        cli.main(["submit", str(ball), "--times", "1-2", "--time", "1"])
    assert caught.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


@pytest.mark.usefixtures("fake_coordinator_env")
def test_cli_shows_the_farms_refusal_with_the_range(
    mock: responses.RequestsMock, ball: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.post(
        f"{URL}/v1/jobs",
        status=400,
        json=error_body("bad_frames", "frames: frame 9 is past the animation's 3"),
    )
    argv = [
        "submit",
        str(ball),
        "--times",
        "12-12.1",
        "--step",
        "0.05",
        "--frames",
        "9",
    ]
    assert cli.main(argv) == 1
    assert capsys.readouterr().err == (
        "dusk: error: frames: frame 9 is past the animation's 3 "
        "(times 12:00-12:06 every 0.05 h: 3 frames)\n"
    )
