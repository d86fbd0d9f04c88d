"""Meshes a scene names: finding them, hashing them, uploading the missing.

The coordinator never opens a path a user wrote. A job names each mesh
file by the SHA-256 of its bytes, so the client reads the files, hashes
them, and uploads the ones the coordinator does not have yet (``HEAD`` then
``PUT``); the job's ``assets`` map then ties each path as written in the
scene to its hash. Unchanged meshes are never sent twice, whichever scene
or job uses them.

Paths follow the renderer's rule (scenes/README.md, "Meshes"): relative to
the scene file's folder, no ``..``, not absolute, and not a symbolic link
that leads outside the folder. The client refuses the same paths the
renderer would, before reading anything.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import IO, Any

from .errors import DuskError
from .http import Transport

_CHUNK = 1 << 20


@dataclass(frozen=True)
class Asset:
    """One mesh file: the path as the scene writes it, and its content."""

    path: str
    """The path as written in the scene (the key of the job's ``assets``)."""
    file: Path
    """Where it was read from."""
    sha256: str
    size: int
    nodes: tuple[str, ...]
    """JSON paths of the nodes that use it, e.g. ``root.children[1].mesh``."""


def mesh_paths(scene: Mapping[str, Any]) -> dict[str, list[str]]:
    """Every mesh path in the scene's node tree, with the nodes that use it.

    Walks ``root`` and its ``children``; a node's ``mesh`` is taken when it
    is a string. Anything else malformed is left for the coordinator's
    validation, which names the JSON path better than a guess here could.
    """
    found: dict[str, list[str]] = {}
    root = scene.get("root")
    if isinstance(root, Mapping):
        for json_path, mesh in _walk(root, "root"):
            found.setdefault(mesh, []).append(json_path)
    return found


def _walk(node: Mapping[str, Any], json_path: str) -> Iterator[tuple[str, str]]:
    mesh = node.get("mesh")
    if isinstance(mesh, str):
        yield f"{json_path}.mesh", mesh
    children = node.get("children")
    if isinstance(children, list):
        for i, child in enumerate(children):
            if isinstance(child, Mapping):
                yield from _walk(child, f"{json_path}.children[{i}]")


def find_assets(scene: Mapping[str, Any], base_dir: Path | None) -> list[Asset]:
    """Resolve and hash every mesh of a scene, in the order first used.

    ``base_dir`` is the folder mesh paths are relative to (the scene file's
    folder); ``None`` means the scene has no folder, which is an error only
    if it has meshes. A path the renderer would refuse, or a file that is
    missing or unreadable, is a DuskError naming the node and the path.
    """
    meshes = mesh_paths(scene)
    if not meshes:
        return []
    if base_dir is None:
        mesh, nodes = next(iter(meshes.items()))
        raise DuskError(
            None,
            "missing_asset",
            f"{nodes[0]}: mesh {mesh!r} cannot be found: the scene was not read "
            "from a file; pass base_dir, the folder its mesh paths are relative to",
        )
    base = base_dir.resolve()
    return [_hash_asset(mesh, tuple(nodes), base) for mesh, nodes in meshes.items()]


def _hash_asset(mesh: str, nodes: tuple[str, ...], base: Path) -> Asset:
    where = nodes[0]
    file = base / _checked_relative(mesh, where)
    try:
        resolved = file.resolve(strict=True)
    except FileNotFoundError:
        raise DuskError(
            None, "missing_asset", f"{where}: mesh {mesh!r} not found: no file {file}"
        ) from None
    except OSError as err:
        raise DuskError(
            None,
            "missing_asset",
            f"{where}: cannot read mesh {file}: {err.strerror or err}",
        ) from err
    if not resolved.is_relative_to(base):
        raise DuskError(
            None,
            "bad_asset",
            f"{where}: mesh {mesh!r} resolves outside the scene's folder",
        )
    try:
        digest, size = sha256_file(resolved)
    except OSError as err:
        raise DuskError(
            None,
            "missing_asset",
            f"{where}: cannot read mesh {file}: {err.strerror or err}",
        ) from err
    return Asset(path=mesh, file=resolved, sha256=digest, size=size, nodes=nodes)


def _checked_relative(mesh: str, where: str) -> PurePosixPath:
    """The renderer's check_relative_path: relative, non-empty, no ``..``."""
    if not mesh:
        raise DuskError(None, "bad_asset", f"{where}: is empty")
    path = PurePosixPath(mesh)
    if path.is_absolute():
        raise DuskError(
            None,
            "bad_asset",
            f"{where}: {mesh!r} is absolute; give a path relative to the scene's folder",
        )
    if ".." in path.parts:
        raise DuskError(
            None,
            "bad_asset",
            f"{where}: {mesh!r} leaves the scene's folder (`..` is not allowed)",
        )
    return path


def sha256_file(path: Path) -> tuple[str, int]:
    """The file's SHA-256 (lowercase hex, as the coordinator names assets) and size."""
    digest = hashlib.sha256()
    size = 0
    with path.open("rb") as f:
        while chunk := f.read(_CHUNK):
            digest.update(chunk)
            size += len(chunk)
    return digest.hexdigest(), size


def upload_missing(transport: Transport, assets: list[Asset]) -> list[Asset]:
    """Upload the assets the coordinator lacks; return the ones uploaded.

    Each distinct hash is checked once with ``HEAD /v1/assets/{sha256}``
    and sent with ``PUT`` only on a 404. Both are safe to repeat (the name
    is the content), so both retry on connection failures and 5xx.
    """
    uploaded: list[Asset] = []
    seen: set[str] = set()
    for asset in assets:
        if asset.sha256 in seen:
            continue
        seen.add(asset.sha256)
        route = f"/v1/assets/{asset.sha256}"
        head = transport.request("HEAD", route, expect=(200, 404), retry=True)
        if head.status_code == 200:
            continue

        def body(file: Path = asset.file) -> IO[bytes]:
            # A fresh handle per attempt; requests streams it and the
            # response's release closes it with the connection.
            return file.open("rb")

        try:
            transport.request(
                "PUT",
                route,
                body=body,
                headers={"Content-Type": "application/octet-stream"},
                expect=(200, 201),
                retry=True,
            )
        except DuskError as err:
            if err.code != "bad_asset":
                raise
            # The coordinator loaded it with the renderer's loader and
            # refused it: say which of the user's files, where it is used.
            raise DuskError(
                err.status,
                "bad_asset",
                f"scene: {asset.nodes[0]}: {asset.path!r}: {err.message}",
            ) from None
        uploaded.append(asset)
    return uploaded
