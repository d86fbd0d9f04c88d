"""Reading a scene file or scene script into the dict the coordinator takes.

A scene is a JSON file (scenes/README.md) or a Python scene script
(:mod:`dusk.scene.script`: a file defining ``def scene() -> Scene``, which
may take keyword parameters). This is the one place that turns a path into
a scene, so submission, ``dusk scene`` and ``dusk submit`` take both alike.
Either way mesh paths are relative to the file's folder.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping
from pathlib import Path, PurePosixPath
from typing import Any

from .errors import DuskError
from .scene import SceneError, load_script


def load_scene(path: Path, params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Parse a scene file or run a scene script (``.py``); errors are DuskErrors.

    ``params`` are the script's ``scene()`` parameters; a JSON file takes
    none (a DuskError, ``bad_param``). For JSON only the syntax and the
    top-level shape are checked here; the coordinator runs the renderer's
    full validation and names the field.
    """
    if path.suffix == ".py":
        return load_script_scene(path, params)
    if params:
        raise DuskError(
            None,
            "bad_param",
            f"{path}: parameter {next(iter(params))!r} given, but parameters "
            "are for scene scripts (.py), not JSON scenes",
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


def load_script_scene(
    path: Path, params: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Run a scene script (its ``scene(**params)``) and return its scene as JSON.

    Mesh paths stay relative to the script's folder; an absolute one inside
    that folder (``Path(__file__).parent / "assets/x.obj"``) is made
    relative to it, as the renderer takes no absolute paths.
    """
    scene = load_script(path, params)
    try:
        data = scene.to_dict()
    except (SceneError, TypeError) as err:
        raise DuskError(None, "bad_scene", f"{path}: {err}") from err
    return rebase_meshes(data, path.parent, path.parent, what=str(path))


def rebase_meshes(
    scene: dict[str, Any],
    from_dir: str | os.PathLike[str],
    to_dir: str | os.PathLike[str],
    *,
    what: str = "scene",
) -> dict[str, Any]:
    """The scene with its mesh paths, relative to ``from_dir``, made relative to ``to_dir``.

    For writing a script's scene to a JSON file in another folder: a mesh
    must then lie inside ``to_dir`` (the renderer refuses ``..``), else a
    DuskError names the node. Absolute paths are made relative too. The
    scene is changed in place and returned.
    """
    source = Path(os.path.abspath(from_dir))
    target = Path(os.path.abspath(to_dir))
    for json_path, node in _mesh_nodes(scene):
        mesh = node["mesh"]
        written = PurePosixPath(mesh)
        if source == target and not written.is_absolute():
            continue
        file = Path(os.path.normpath(source / mesh))
        if not file.is_relative_to(target):
            raise DuskError(
                None,
                "bad_asset",
                f"{what}: {json_path}: mesh {mesh!r} is outside {target}, the "
                "folder the JSON's paths are relative to; write it into the "
                "script's folder or one above it",
            )
        node["mesh"] = file.relative_to(target).as_posix()
    return scene


def _mesh_nodes(scene: dict[str, Any]) -> Iterator[tuple[str, dict[str, Any]]]:
    stack: list[tuple[str, Any]] = [("root", scene.get("root"))]
    while stack:
        json_path, node = stack.pop()
        if not isinstance(node, dict):
            continue
        if isinstance(node.get("mesh"), str):
            yield f"{json_path}.mesh", node
        children = node.get("children")
        if isinstance(children, list):
            stack.extend(
                (f"{json_path}.children[{i}]", child)
                for i, child in reversed(list(enumerate(children)))
            )
