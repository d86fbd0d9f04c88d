"""Reading a scene file into the dict the coordinator takes.

Scenes are JSON files today (scenes/README.md). This is the one place that
turns a path into a scene, so that Python scene scripts (a planned
``dusk scene SCRIPT.py``) can be added here without touching submission.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .errors import DuskError


def load_scene(path: Path) -> dict[str, Any]:
    """Parse a scene file; an unreadable or malformed one is a DuskError.

    Only the JSON syntax and the top-level shape are checked here; the
    coordinator runs the renderer's full validation and names the field.
    """
    if path.suffix == ".py":
        raise DuskError(
            None,
            "bad_scene",
            f"{path}: Python scene scripts are not supported yet; give a JSON scene",
        )
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DuskError(None, "bad_scene", f"{path}: no such scene file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DuskError(
            None, "bad_scene", f"{path}: cannot read the scene: {err}"
        ) from err
    try:
        scene = json.loads(text)
    except json.JSONDecodeError as err:
        raise DuskError(
            None,
            "bad_scene",
            f"{path}: not valid JSON: {err.msg} at line {err.lineno} column {err.colno}",
        ) from err
    if not isinstance(scene, dict):
        raise DuskError(None, "bad_scene", f"{path}: a scene must be a JSON object")
    return scene
