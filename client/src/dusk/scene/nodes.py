"""The node hierarchy: groups, shapes, meshes and keyframes (README "Nodes").

```python
road = group(name="node_scene", rot=("y", -10), children=[
    cube(mat="road", tra=(-40, 0.25, -1000), sca=(20, 0.25, 1200)),
])
train = keyframe(16.8, 17.2, "easeOutQuad", tra=(0, 0, -200), children=[
    mesh("assets/train.obj", smooth=True, mat="trainBody", sca=5),
])
road.add(train)
```

A node's matrix is T·R·S (scale, then rotation, then translation) and a
child's is its parent's times its own. ``rot`` is ``("y", 20)`` or a list
of such pairs, applied in order; an axis is ``"x"``, ``"y"``, ``"z"`` or a
vector. ``sca`` is a number or a triple. A node without ``mat`` takes its
parent's. The same node object may be added in several places: it is
written out in each (the renderer instances a mesh file once however many
nodes use it).
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Collection, Iterable, Sequence
from pathlib import PurePath
from typing import Any, Literal

from .values import (
    SceneError,
    Vec3,
    boolean,
    choice,
    json_field,
    json_object,
    number,
    rotations,
    scale,
    string,
    to_json,
    vec3,
)

NodeType = Literal["group", "sphere", "cube", "cylinder", "plane", "mesh", "keyframe"]
Ease = Literal["linear", "easeInQuad", "easeOutQuad", "easeInOutQuad"]
#: ``("y", 20)``, ``((1, 0, 0), 45)`` or a list of such pairs.
Rotation = Sequence[Any]
#: A number (uniform) or (x, y, z).
Scale = float | Vec3

_TYPES = ("group", "sphere", "cube", "cylinder", "plane", "mesh", "keyframe")
_EASES = ("linear", "easeInQuad", "easeOutQuad", "easeInOutQuad")


def _mesh_path(value: Any, where: str) -> str:
    """A mesh file's path as the JSON writes it (``/`` separators)."""
    if isinstance(value, os.PathLike):
        return PurePath(value).as_posix()
    return string(value, where)


def _children(value: Any, where: str) -> list[Node]:
    """Checks that every child is a Node; converting them is Node.to_dict's job."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise SceneError(f"{where}: expected a list of nodes, got {value!r}")
    children = list(value)
    for i, child in enumerate(children):
        if not isinstance(child, Node):
            raise SceneError(
                f"{where}[{i}]: expected a node (group(), cube(), mesh(), ...), "
                f"got {type(child).__name__}"
            )
    return children


def _material_name(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise SceneError(
            f"{where}: expected a material name (what Scene.material returns), "
            f"got {type(value).__name__}"
        )
    return value


@json_object
class Node:
    """One node of the hierarchy; make them with :func:`group`, :func:`cube`, ...

    The fields are the JSON node's; ``type`` ``None`` is a group.
    """

    name: str | None = json_field(default=None, kind=string)
    """For your own reference (errors name nodes by path)."""
    type: NodeType | None = json_field(default=None, kind=choice(*_TYPES))
    """What the node is; ``None`` (not written) is a group."""
    mesh: str | None = json_field(default=None, kind=_mesh_path)
    """Mesh nodes: the OBJ file, relative to the scene's (or script's) folder."""
    smooth: bool | None = json_field(default=None, kind=boolean)
    """Mesh nodes: interpolate vertex normals, default false (flat faces)."""
    t0: float | None = json_field(default=None, kind=number)
    """Keyframe nodes: start of the motion (hours)."""
    t1: float | None = json_field(default=None, kind=number)
    """Keyframe nodes: end of the motion (hours), t0 ≤ t1."""
    ease: Ease | None = json_field(default=None, kind=choice(*_EASES))
    """Keyframe nodes: the easing curve, default "linear"."""
    mat: str | None = json_field(default=None, kind=_material_name)
    """Material name, also for children without one; inherited when unset."""
    tra: Vec3 | None = json_field(default=None, kind=vec3)
    """Translation, default (0, 0, 0)."""
    rot: Rotation | None = json_field(default=None, kind=rotations)
    """Rotations, in the order applied."""
    sca: Scale | None = json_field(default=None, kind=scale)
    """Scale, default 1 (negative mirrors)."""
    children: list[Node] = json_field(default_factory=list, kind=_children)
    """Nodes placed in this node's frame."""

    def add(self, child: Node) -> Node:
        """Append ``child`` to the children; return it (to keep building on it)."""
        _children([child], "child")
        self.children.append(child)
        return child

    def _check(self, where: str) -> None:
        kind = self.type or "group"
        if kind != "mesh":
            for field in ("mesh", "smooth"):
                if getattr(self, field) is not None:
                    raise SceneError(
                        f"{where}.{field}: only mesh nodes take this field"
                    )
        elif self.mesh is None:
            raise SceneError(f"{where}: a mesh node needs `mesh`, the OBJ file's path")
        if kind != "keyframe":
            for field in ("t0", "t1", "ease"):
                if getattr(self, field) is not None:
                    raise SceneError(
                        f"{where}.{field}: only keyframe nodes take this field"
                    )
        elif self.t0 is None or self.t1 is None:
            raise SceneError(
                f"{where}: a keyframe node needs t0 and t1, its start and end times"
            )

    def to_dict(
        self, where: str = "root", materials: Collection[str] | None = None
    ) -> dict[str, Any]:
        """The node and its subtree as JSON; ``where`` is its JSON path.

        With ``materials``, every ``mat`` must be one of those names (a
        :class:`SceneError` names the first that is not, by its path).
        """
        return _node_json(self, where, materials, set())

    def walk(self, where: str = "root") -> Iterable[tuple[str, Node]]:
        """Every node of the subtree with its JSON path, parents first."""
        yield where, self
        for i, child in enumerate(self.children):
            yield from child.walk(f"{where}.children[{i}]")


def _node_json(
    node: Node, where: str, materials: Collection[str] | None, active: set[int]
) -> dict[str, Any]:
    if id(node) in active:
        raise SceneError(f"{where}: the node contains itself")
    out = to_json(node, where, skip=("children",))
    if materials is not None and node.mat is not None and node.mat not in materials:
        raise SceneError(f"{where}.mat: {_unknown_material(node.mat, materials)}")
    children = _children(node.children, f"{where}.children")
    if children:
        active.add(id(node))
        out["children"] = [
            _node_json(child, f"{where}.children[{i}]", materials, active)
            for i, child in enumerate(children)
        ]
        active.discard(id(node))
    return out


def _unknown_material(name: str, materials: Collection[str]) -> str:
    close = difflib.get_close_matches(name, list(materials), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    defined = ", ".join(map(repr, sorted(materials))) or "none"
    return (
        f"unknown material {name!r}{hint} (defined: {defined}; "
        "define it with Scene.material)"
    )


# ---------------------------------------------------------- constructors


def group(
    *,
    name: str | None = None,
    tra: Vec3 | None = None,
    rot: Rotation | None = None,
    sca: Scale | None = None,
    mat: str | None = None,
    children: Iterable[Node] | None = None,
) -> Node:
    """A group: a transform (and a material its children inherit) over children."""
    return Node(
        name=name, tra=tra, rot=rot, sca=sca, mat=mat, children=list(children or ())
    )


def _shape(
    kind: NodeType,
    name: str | None,
    tra: Vec3 | None,
    rot: Rotation | None,
    sca: Scale | None,
    mat: str | None,
    children: Iterable[Node] | None,
) -> Node:
    return Node(
        type=kind,
        name=name,
        tra=tra,
        rot=rot,
        sca=sca,
        mat=mat,
        children=list(children or ()),
    )


def sphere(
    *,
    name: str | None = None,
    tra: Vec3 | None = None,
    rot: Rotation | None = None,
    sca: Scale | None = None,
    mat: str | None = None,
    children: Iterable[Node] | None = None,
) -> Node:
    """The unit sphere at the origin (``sca`` is its radius)."""
    return _shape("sphere", name, tra, rot, sca, mat, children)


def cube(
    *,
    name: str | None = None,
    tra: Vec3 | None = None,
    rot: Rotation | None = None,
    sca: Scale | None = None,
    mat: str | None = None,
    children: Iterable[Node] | None = None,
) -> Node:
    """The box [−1, 1]³ (``sca`` is its half-extent)."""
    return _shape("cube", name, tra, rot, sca, mat, children)


def cylinder(
    *,
    name: str | None = None,
    tra: Vec3 | None = None,
    rot: Rotation | None = None,
    sca: Scale | None = None,
    mat: str | None = None,
    children: Iterable[Node] | None = None,
) -> Node:
    """The capped cylinder of radius 1 about the y axis, y in [−1, 1]."""
    return _shape("cylinder", name, tra, rot, sca, mat, children)


def plane(
    *,
    name: str | None = None,
    tra: Vec3 | None = None,
    rot: Rotation | None = None,
    sca: Scale | None = None,
    mat: str | None = None,
    children: Iterable[Node] | None = None,
) -> Node:
    """The square [−1, 1]² in y = 0, facing +y (a finite ground: ``sca=10000``)."""
    return _shape("plane", name, tra, rot, sca, mat, children)


def mesh(
    path: str | os.PathLike[str],
    *,
    smooth: bool | None = None,
    name: str | None = None,
    tra: Vec3 | None = None,
    rot: Rotation | None = None,
    sca: Scale | None = None,
    mat: str | None = None,
    children: Iterable[Node] | None = None,
) -> Node:
    """An OBJ file's triangles; ``path`` is relative to the script's folder."""
    return Node(
        type="mesh",
        mesh=_mesh_path(path, "mesh"),
        smooth=smooth,
        name=name,
        tra=tra,
        rot=rot,
        sca=sca,
        mat=mat,
        children=list(children or ()),
    )


def keyframe(
    t0: float,
    t1: float,
    ease: Ease | None = None,
    *,
    name: str | None = None,
    tra: Vec3 | None = None,
    rot: Rotation | None = None,
    sca: Scale | None = None,
    mat: str | None = None,
    children: Iterable[Node] | None = None,
) -> Node:
    """A group that moves: identity before ``t0``, ``tra``/``rot``/``sca`` after ``t1``.

    In between each part is interpolated by the eased fraction; keyframes
    nest into multi-step motions (README "Keyframes").
    """
    return Node(
        type="keyframe",
        t0=t0,
        t1=t1,
        ease=ease,
        name=name,
        tra=tra,
        rot=rot,
        sca=sca,
        mat=mat,
        children=list(children or ()),
    )
