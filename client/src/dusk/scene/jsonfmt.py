"""Scene JSON as people write it: nested objects indented, short values on one line.

``json.dumps(indent=2)`` puts every number of every vector on its own line;
here an object or list stays on one line when it fits in ``width``
columns, so a node reads ``{"type": "cube", "mat": "road", "tra": [-40,
0.25, -1000], "sca": [20, 0.25, 1200]}``. The text parses to the same
value as ``json.dumps`` would give.
"""

from __future__ import annotations

import json
import math
from typing import Any


def dumps(value: Any, *, width: int = 88, indent: int = 2) -> str:
    """``value`` as JSON text (no NaN or infinity: JSON has none)."""
    return _Formatter(width, indent).format(value, 0, 0)


class _Formatter:
    def __init__(self, width: int, indent: int) -> None:
        self.width = width
        self.indent = indent

    def format(self, value: Any, level: int, used: int) -> str:
        """``value`` at nesting ``level``, after ``used`` columns of its line.

        Children are formatted first; a container whose children all came
        out on one line is itself put on one line if that fits.
        """
        if isinstance(value, dict):
            heads = [_scalar(str(key)) + ": " for key in value]
            items = [
                head + self.format(item, level + 1, len(head))
                for head, item in zip(heads, value.values(), strict=True)
            ]
            return self._join(items, "{", "}", level, used)
        if isinstance(value, (list, tuple)):
            items = [self.format(item, level + 1, 0) for item in value]
            return self._join(items, "[", "]", level, used)
        return _scalar(value)

    def _join(
        self, items: list[str], open_: str, close: str, level: int, used: int
    ) -> str:
        if not items:
            return open_ + close
        if not any("\n" in item for item in items):
            line = open_ + ", ".join(items) + close
            # + 1 for the comma that may follow
            if level * self.indent + used + len(line) + 1 <= self.width:
                return line
        inner = " " * ((level + 1) * self.indent)
        body = ",\n".join(inner + item for item in items)
        return f"{open_}\n{body}\n{' ' * (level * self.indent)}{close}"


def _scalar(value: Any) -> str:
    if value is True:
        return "true"
    if value is False:
        return "false"
    if value is None:
        return "null"
    if isinstance(value, int):
        return int.__repr__(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{value} is not a JSON number")
        return float.__repr__(value)
    return json.dumps(value, ensure_ascii=False)
