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

Parameters: ``scene()`` may take keyword parameters, ``def scene(look: str
= "physical") -> Scene``, given as ``params`` (on the command line
``--param look=seed``, repeatable, so the values are strings: the script
converts them). A parameter ``scene()`` does not take, one it needs that is
not given, and any parameter for a module-level ``scene = Scene(...)`` are
a DuskError (code ``bad_param``) naming the parameter and the script.
"""

from __future__ import annotations

import contextlib
import difflib
import inspect
import os
import runpy
import sys
import traceback
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from ..errors import DuskError
from .document import Scene
from .values import SceneError

#: The ``__name__`` a scene script runs under.
RUN_NAME = "__dusk_scene__"


def load_script(
    path: str | os.PathLike[str], params: Mapping[str, Any] | None = None
) -> Scene:
    """Run the scene script at ``path`` and return its Scene.

    ``params`` are keyword arguments for the script's ``scene()``.
    """
    params = dict(params or {})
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
            if isinstance(value, Scene) or not callable(value):
                if params:
                    raise DuskError(
                        None,
                        "bad_param",
                        f"{script}: parameter {next(iter(params))!r} given, but "
                        f"its `scene` is a {type(value).__name__}, not a "
                        "function, so it takes no parameters; to take some, "
                        "define `def scene(name: str = ...) -> Scene`",
                    )
            else:
                check_params(value, params, script)
                value = value(**params)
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


def check_params(
    function: Callable[..., Any], params: Mapping[str, Any], script: Path
) -> None:
    """A DuskError (``bad_param``) unless ``function`` takes exactly these.

    Every name must be a parameter that can be given by keyword (or the
    function takes ``**kwargs``), and every parameter without a default
    must be given.
    """
    try:
        signature = inspect.signature(function)
    except (TypeError, ValueError):
        return  # no signature to check (a builtin): calling it will tell
    by_keyword = [
        p
        for p in signature.parameters.values()
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    ]
    names = [p.name for p in by_keyword]
    takes_any = any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values())
    for name in params:
        if name not in names and not takes_any:
            close = difflib.get_close_matches(name, names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            takes = (
                f"it takes {', '.join(map(repr, names))}" if names else "it takes none"
            )
            raise DuskError(
                None,
                "bad_param",
                f"{script}: unknown parameter {name!r} for scene(){hint} ({takes})",
            )
    for p in signature.parameters.values():
        if p.default is p.empty and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            if p.name not in params:
                raise DuskError(
                    None,
                    "bad_param",
                    f"{script}: scene() needs parameter {p.name!r}: give it "
                    f"with --param {p.name}=VALUE",
                )


def parse_params(texts: Iterable[str]) -> dict[str, str]:
    """``["look=seed", "n=3"]`` (``--param NAME=VALUE`` each) as a dict.

    The value is everything after the first ``=`` (it may be empty or hold
    more ``=``). A text without ``=``, a NAME that is not a Python
    identifier, and a NAME given twice are a DuskError (``bad_param``).
    """
    params: dict[str, str] = {}
    for text in texts:
        name, equals, value = text.partition("=")
        if not equals:
            raise DuskError(
                None,
                "bad_param",
                f"--param {text!r}: expected NAME=VALUE, e.g. --param look=seed",
            )
        if not name.isidentifier():
            raise DuskError(
                None,
                "bad_param",
                f"--param {text!r}: NAME must be a Python identifier (a "
                f"parameter of the script's scene()), got {name!r}",
            )
        if name in params:
            raise DuskError(
                None,
                "bad_param",
                f"--param {name} given twice ({params[name]!r} and {value!r})",
            )
        params[name] = value
    return params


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
