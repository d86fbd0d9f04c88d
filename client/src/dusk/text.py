"""Text for the terminal: coordinator-provided strings made safe to print,
and counts with their noun ("1 frame", "2 frames").

Job names, states, builds, warnings and error messages come from the
coordinator, and through it from whoever submitted a job. Printed raw, a
name holding ESC could move the cursor, recolour or retitle the terminal,
or hide text; :func:`printable` shows such characters as escapes instead.
Every place the CLI prints coordinator text goes through it.
"""

from __future__ import annotations

import unicodedata

#: Invisible characters that reorder or hide text (bidirectional controls,
#: line and paragraph separators), escaped like control characters.
_FORMAT_CONTROLS = frozenset(
    "\u061c\u200e\u200f\u2028\u2029"
    "\u202a\u202b\u202c\u202d\u202e"
    "\u2066\u2067\u2068\u2069"
)


def printable(text: object) -> str:
    """``text`` with control characters escaped: ``"a\\x1bb"`` for ESC.

    Escaped are the C0 controls (NUL to US, newlines and tabs too), DEL,
    the C1 controls (U+0080 to U+009F), as ``\\xHH``, and the bidirectional
    controls and line separators above, as ``\\uHHHH``. Everything else,
    letters of any script and emoji included, is kept. A backslash is kept
    as it is, so escapes are for reading, not for reversing.
    """
    value = str(text)
    if value.isprintable():
        return value
    out = []
    for char in value:
        code = ord(char)
        if char in _FORMAT_CONTROLS:
            out.append(f"\\u{code:04x}")
        elif unicodedata.category(char) == "Cc":
            out.append(f"\\x{code:02x}")
        else:
            out.append(char)
    return "".join(out)


def plural(count: int, word: str, words: str | None = None) -> str:
    """``1 frame``, ``0 frames``, ``2 frames`` (``words`` for irregular plurals)."""
    return f"{count} {noun(count, word, words)}"


def noun(count: int, word: str, words: str | None = None) -> str:
    """The noun alone, agreeing with ``count``: ``1/1 frame``, ``1/3 frames``."""
    return word if count == 1 else words or word + "s"
