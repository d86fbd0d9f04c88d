"""Generated scene files: write them, or check that the committed ones match.

Both generators in this folder (`sample_scenes.py`, `cityscape_assets.py`)
share one contract: run plainly, they (re)write their outputs; with
`--check` they write nothing and fail, naming every committed file that
differs from what they would write.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path


def write_or_check(
    root: Path, files: Mapping[str, str], argv: list[str], script: str
) -> int:
    """Writes `files` (paths relative to `root`: contents) or, with `--check`
    in `argv`, compares them; returns the exit status."""
    check = "--check" in argv
    stale = []
    for name, content in files.items():
        path = root / name
        if check:
            if not path.exists() or path.read_text() != content:
                stale.append(name)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(content)
    if stale:
        print(
            f"out of date (run {Path(script).name}): {', '.join(stale)}",
            file=sys.stderr,
        )
        return 1
    return 0
