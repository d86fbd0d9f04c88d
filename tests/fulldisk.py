"""A small tmpfs to give a coordinator a disk that fills: mounted on a
folder (root only), filled to the last page with a ballast file, freed,
and unmounted by whoever mounted it (`with Tmpfs(...)`).

tmpfs counts whole pages, so once a write of the ballast has been refused
the filesystem has no free page left: the next file anyone writes (a tile,
a frame, a spooled asset, a page of SQLite's WAL) meets ENOSPC.
"""

from __future__ import annotations

import errno
import os
import subprocess
from pathlib import Path
from types import TracebackType

#: What a test says when it cannot mount.
NOT_ROOT = "mounting a tmpfs needs root (CI runs the tests as root)"


def can_mount() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0


class Tmpfs:
    """A tmpfs of `size` bytes mounted on `folder` (created)."""

    def __init__(self, folder: Path, size: int) -> None:
        self.folder = folder
        self.size = size
        self.mounted = False

    @property
    def ballast(self) -> Path:
        return self.folder / "ballast"

    def mount(self) -> Tmpfs:
        self.folder.mkdir(parents=True, exist_ok=True)
        subprocess.run(
            [
                "mount",
                "-t",
                "tmpfs",
                "-o",
                f"size={self.size},mode=0700",
                "tmpfs",
                str(self.folder),
            ],
            check=True,
            capture_output=True,
            text=True,
        )
        self.mounted = True
        return self

    def fill(self, leave: int = 0) -> int:
        """Writes the ballast until the filesystem refuses a byte more,
        then gives `leave` bytes of it back (room for a small write, not
        a large one); the bytes the ballast holds."""
        written = 0
        with open(self.ballast, "ab", buffering=0) as f:
            for chunk in (1 << 20, 64 << 10, 4096, 512, 1):
                block = b"\0" * chunk
                while True:
                    try:
                        written += f.write(block) or 0
                    except OSError as e:
                        if e.errno != errno.ENOSPC:
                            raise
                        break
            if leave:
                written = max(0, written - leave)
                f.truncate(written)
        return written

    def give_back(self, size: int) -> None:
        """Shortens the ballast by `size` bytes (a page is 4096)."""
        with open(self.ballast, "r+b") as f:
            f.truncate(max(0, f.seek(0, 2) - size))

    def free(self) -> None:
        """Removes the ballast."""
        self.ballast.unlink(missing_ok=True)

    def unmount(self) -> None:
        if self.mounted:
            # Lazy: a process still holding a file in it (one that did not
            # stop in time) must not keep the mount alive.
            subprocess.run(["umount", "-l", str(self.folder)], check=False)
            self.mounted = False

    def __enter__(self) -> Tmpfs:
        return self.mount()

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.unmount()
