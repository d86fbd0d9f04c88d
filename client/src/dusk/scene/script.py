"""Scene scripts: Python files that build a :class:`~dusk.scene.Scene`.

A scene script defines ``def scene() -> Scene`` (or a module-level
``scene`` holding one). It is run in this process with :mod:`runpy`, under
the module name ``__dusk_scene__`` (so an ``if __name__ == "__main__":``
block does not run), with its own folder first on ``sys.path`` (so it can
import helper modules beside it) and with its ``print`` output sent to
standard error (so ``dusk scene s.py > s.json`` stays JSON).

Any exception in the script becomes one :class:`~dusk.DuskError` (code
``bad_scene``) whose message names the script and the line where it failed,
``city.py: line 12: NameError: name 'cub' is not defined``; the original
exception is its ``__cause__``.
"""

from __future__ import annotations

import contextlib
import os
import runpy
import sys
import traceback
from pathlib import Path

from ..errors import DuskError
from .document import Scene
from .values import SceneError

#: The ``__name__`` a scene script runs under.
RUN_NAME = "__dusk_scene__"


def load_script(path: str | os.PathLike[str]) -> Scene:
    """Run the scene script at ``path`` and return its Scene."""
    script = Path(path)
    if not script.is_file():
        raise DuskError(None, "bad_scene", f"{script}: no such scene script")
    folder = str(script.resolve().parent)
    sys.path.insert(0, folder)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            namespace = runpy.run_path(str(script), run_name=RUN_NAME)
            value = namespace.get("scene")
            if value is None:
                raise DuskError(
                    None,
                    "bad_scene",
                    f"{script}: defines no scene: give it a `def scene() -> Scene` "
                    "or a module-level `scene = Scene(...)`",
                )
            if callable(value) and not isinstance(value, Scene):
                value = value()
    except DuskError:
        raise
    except (Exception, SystemExit) as err:
        raise DuskError(None, "bad_scene", describe_error(err, script)) from err
    finally:
        with contextlib.suppress(ValueError):
            sys.path.remove(folder)
    if not isinstance(value, Scene):
        raise DuskError(
            None,
            "bad_scene",
            f"{script}: scene() returned {type(value).__name__}, "
            "not a dusk.scene.Scene",
        )
    return value


def describe_error(err: BaseException, script: Path) -> str:
    """``SCRIPT: line N: Type: message``: one line, at the script's own line.

    The line is the last one of the script in the traceback (so an error
    raised inside :mod:`dusk.scene` or a helper module points at the
    script's call); a syntax error gives its own line.
    """
    line = _script_line(err, script)
    where = f"{script}: line {line}" if line is not None else str(script)
    if isinstance(err, SystemExit):
        return f"{where}: the script called sys.exit({err.code!r})"
    if isinstance(err, SyntaxError):
        text = f"SyntaxError: {err.msg}"
    else:
        message = " ".join(str(err).split())
        name = type(err).__name__
        if isinstance(err, SceneError):
            text = message  # already names the field; the type is noise
        else:
            text = f"{name}: {message}" if message else name
    return f"{where}: {text}"


def _script_line(err: BaseException, script: Path) -> int | None:
    target = os.path.realpath(script)
    if (
        isinstance(err, SyntaxError)
        and err.filename is not None
        and os.path.realpath(err.filename) == target
    ):
        return err.lineno
    line = None
    for frame in traceback.extract_tb(err.__traceback__):
        if os.path.realpath(frame.filename) == target:
            line = frame.lineno
    return line
