"""Time ranges end to end: `dusk submit --times START-END --step` (and
`--fps/--speed`, and `--time T` for a still) on a real farm gives frames
byte-identical to `dusk-render animate` of the scene with the animation
block the range stands for; `dusk status` shows each frame's time of day;
bad ranges are refused before anything is submitted, a range over the
farm's frame limit by the coordinator, with what the range came to; and
`dusk status J | true` ends without a traceback.
"""

from __future__ import annotations

import json
import shlex
import signal
import subprocess
from pathlib import Path
from typing import Any

from farm import (
    BIN,
    ROOT,
    Coordinator,
    Worker,
    animate_locally,
    client_command,
    dusk,
    files,
    submit,
)

KEYFRAMES = ROOT / "scenes" / "keyframes.json"
SIZE = "48x36"  # the scene's 4:3, so no aspect note
# The coordinator's frame limit, lowered so that a range can exceed it.
MAX_FRAMES = 10


def scene_with(tmp_path: Path, name: str, animation: dict[str, Any]) -> Path:
    """keyframes.json with its animation block replaced: what the farm
    renders for a time range, written for `dusk-render animate`."""
    scene = json.loads(KEYFRAMES.read_text())
    scene["animation"] = animation
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(scene))
    return path


def job_count(coordinator: Coordinator) -> int:
    return len(json.loads(dusk(coordinator, "jobs", "--json").stdout)["jobs"])


def test_time_ranges_match_local_animations(tmp_path: Path) -> None:
    coordinator = Coordinator(
        tmp_path / "farm", args=["--max-frames", str(MAX_FRAMES)]
    ).start()
    workers = [Worker(coordinator, f"w{i}").start() for i in range(2)]
    try:
        # 12:15 to 12:45 every 6 minutes: 6 frames (12:15, 12:21, ... 12:45)
        # across both of the scene's keyframes; --frames picks 3 of them.
        ranged = submit(
            coordinator,
            str(KEYFRAMES),
            "--times",
            "12:15-12:45",
            "--step",
            "0:06",
            "--frames",
            "0-5x2",
            "--size",
            SIZE,
            "--tile",
            "24",
        )
        # 8 minutes at 20 fps and one hour a second (3 minutes a frame):
        # 2.67 steps round to 3, so 4 frames, the last at 12:09.
        rounded = submit(
            coordinator,
            str(KEYFRAMES),
            "--times",
            "12:00-12:08",
            "--fps",
            "20",
            "--speed",
            "1",
            "--frames",
            "3",
            "--size",
            SIZE,
        )
        still = submit(coordinator, str(KEYFRAMES), "--time", "12:40", "--size", SIZE)
        for job in (ranged, rounded, still):
            dusk(coordinator, "wait", str(job), "-q")

        # Refused by the client, before anything reaches the farm.
        before = job_count(coordinator)
        for flags, message in [
            (["--times", "13-12", "--step", "0.1"], "is before the start"),
            (["--times", "12-13", "--step", "0"], "step must be more than 0"),
            (["--times", "0-49", "--step", "1"], "at most 48 hours"),
        ]:
            refused = dusk(coordinator, "submit", str(KEYFRAMES), *flags, check=False)
            assert refused.returncode == 1, refused
            assert refused.stderr.startswith("dusk: error: times "), refused.stderr
            assert message in refused.stderr and len(refused.stderr.splitlines()) == 1
            assert refused.stdout == ""
        # Refused by the coordinator: over its frame limit.
        over = dusk(
            coordinator,
            "submit",
            str(KEYFRAMES),
            *("--times", "12-13", "--step", "0.05", "--size", SIZE),
            check=False,
        )
        assert over.returncode == 1
        assert over.stderr == (
            f"dusk: error: frames: 21 frames, the limit is {MAX_FRAMES} "
            "(times 12:00-13:00 every 0.05 h: 21 frames)\n"
        )
        # The rounded range has exactly 4 frames: frame 4 is past its end.
        past = dusk(
            coordinator,
            "submit",
            str(KEYFRAMES),
            *("--times", "12:00-12:08", "--fps", "20", "--speed", "1", "--frames", "4"),
            check=False,
        )
        assert past.returncode == 1
        assert past.stderr.startswith("dusk: error: frame list"), past.stderr
        assert past.stderr.endswith("(times 12:00-12:08 every 0.05 h: 4 frames)\n")
        assert job_count(coordinator) == before

        # Byte for byte against local renders with the same animation block.
        cases = [
            (
                ranged,
                {"startTimeOfDay": 12.25, "timeIncrement": 0.1, "numFrames": 6},
                "0-5x2",
                3,
            ),
            (
                rounded,
                {"startTimeOfDay": 12.0, "timeIncrement": 1 / 20, "numFrames": 4},
                "3",
                1,
            ),
            # A still keeps the scene's timeIncrement (0.05).
            (
                still,
                {"startTimeOfDay": 12 + 40 / 60, "timeIncrement": 0.05, "numFrames": 1},
                "0",
                1,
            ),
        ]
        for job, animation, frames, count in cases:
            farm_dir = tmp_path / f"farm-{job}"
            local_dir = tmp_path / f"local-{job}"
            dusk(coordinator, "fetch", str(job), "--out", str(farm_dir), "-q")
            scene = scene_with(tmp_path, f"job-{job}", animation)
            animate_locally(scene, local_dir, frames, SIZE)
            farm_frames = files(farm_dir)
            assert len(farm_frames) == count, f"job {job}"
            assert farm_frames == files(local_dir), f"job {job}"
        # The still is also `dusk-render --time T` of the scene as it is.
        subprocess.run(
            [
                str(BIN / "dusk-render"),
                str(KEYFRAMES),
                *("--time", repr(12 + 40 / 60), "--size", SIZE, "--quiet"),
                *("-o", str(tmp_path / "still.png")),
            ],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        still_png = (tmp_path / f"farm-{still}" / "0000.png").read_bytes()
        assert still_png == (tmp_path / "still.png").read_bytes()
        assert sorted(files(tmp_path / f"farm-{ranged}")) == [
            "0000.png",
            "0002.png",
            "0004.png",
        ]
        assert coordinator.job(rounded)["frames_total"] == 1
        assert [f["frame"] for f in coordinator.job(rounded)["frames"]] == [3]

        # dusk status: each frame's time of day beside its number.
        status = dusk(coordinator, "status", str(ranged)).stdout.splitlines()
        header = next(line for line in status if line.split()[:1] == ["frame"])
        assert "time of day" in header
        rows = [line.split()[:3] for line in status[status.index(header) + 1 :]]
        assert rows == [
            ["0", "12:15:00", "done"],
            ["2", "12:27:00", "done"],
            ["4", "12:39:00", "done"],
        ]
        rounded_rows = dusk(coordinator, "status", str(rounded)).stdout.splitlines()
        assert rounded_rows[-1].split()[:3] == ["3", "12:09:00", "done"]

        # A closed pipe ends quietly.
        command, env = client_command(coordinator, "status", str(ranged))
        err = tmp_path / "pipe.err"
        piped = subprocess.run(
            ["sh", "-c", f"{shlex.join(command)} 2>{shlex.quote(str(err))} | true"],
            env=env,
            timeout=60,
        )
        assert piped.returncode == 0
        assert err.read_text() == ""
    finally:
        for w in workers:
            w.kill(signal.SIGTERM)
        coordinator.kill(signal.SIGTERM)
