"""The data folder is the coordinator's alone: after a job is submitted,
rendered and assembled, the folder and every folder the coordinator made
in it are 0700, and its database (with WAL and shared memory), tokens,
assets, tiles and frames are 0600, under the usual umask of 022."""

from __future__ import annotations

import os
import signal
import stat
from pathlib import Path

from farm import ROOT, Coordinator, Worker, dusk


def test_the_data_folder_and_its_files_are_private(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        data = tmp_path / "farm"
        coordinator = Coordinator(data).start()
        # The worker keeps its log and cache elsewhere: only the
        # coordinator's own files are in the data folder.
        worker = Worker(coordinator, "w", folder=tmp_path / "worker").start()
        try:
            dusk(
                coordinator,
                "submit",
                str(ROOT / "scenes" / "cityscape.json"),
                "--frames",
                "0",
                "--size",
                "32x32",
                "--tile",
                "16",
                "--wait",
                "-q",
            )
        finally:
            worker.kill(signal.SIGTERM)
            coordinator.kill(signal.SIGTERM)
    finally:
        os.umask(old)
    modes = {
        p.relative_to(data): stat.S_IMODE(p.stat().st_mode)
        for p in [data, *data.rglob("*")]
        if p.name != "coordinator.log"  # the test harness's, not the coordinator's
    }
    assert modes[Path(".")] == 0o700
    assert {Path("dusk.sqlite"), Path("client.token"), Path("address")} <= modes.keys()
    assert any(p.suffix == ".png" for p in modes), sorted(modes)
    wrong = {
        str(p): oct(m)
        for p, m in modes.items()
        if m != (0o700 if (data / p).is_dir() else 0o600)
    }
    assert not wrong, wrong
