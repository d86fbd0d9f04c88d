"""A whole scene: materials, the node tree, lights, camera, settings.

```python
s = Scene()
grass = s.material("grass", kd=(0.28, 0.56, 0.24))
s.add(plane(mat=grass, sca=10000))
s.lights.append(Light(pos=(5, 5, 5)))
s.camera = Camera(pos=(0, 2, 10), look_at=(0, 0, 0))
s.write("field.json")
```
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

from .jsonfmt import dumps
from .nodes import Node, group
from .settings import Animation, Camera, Light, Material, Render, Sky
from .values import (
    SceneError,
    Vec3,
    json_field,
    json_object,
    nested,
    short,
    to_json,
    vec3,
)

#: ``ambientLight`` as the string: light from the frame's sky.
AmbientSky = Literal["sky"]


def _materials(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise SceneError(f"{where}: expected a dict of name to Material, got {value!r}")
    for name, material in value.items():
        if not isinstance(name, str) or not name:
            raise SceneError(f"{where}: a material name must be a non-empty string")
        if not isinstance(material, (Material, Mapping)):
            raise SceneError(
                f"{where}.{name}: expected a Material, got {type(material).__name__}"
            )
    return value


def _ambient(value: Any, where: str) -> str | list[int | float]:
    """``ambientLight``: a colour [r, g, b], or ``"sky"`` (the frame's sky)."""
    if isinstance(value, str) and value == "sky":
        return "sky"
    items = None
    if not isinstance(value, (str, bytes, Mapping)) and hasattr(value, "__iter__"):
        items = list(value)
    if items is None or len(items) != 3:
        raise SceneError(f'{where}: expected [r, g, b] or "sky", got {short(value)}')
    return vec3(items, where)


def _root(value: Any, where: str) -> Node:
    if not isinstance(value, Node):
        raise SceneError(f"{where}: expected a node, got {type(value).__name__}")
    return value


def _lights(value: Any, where: str) -> list[Any]:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise SceneError(f"{where}: expected a list of Light, got {value!r}")
    lights = list(value)
    for i, light in enumerate(lights):
        if not isinstance(light, (Light, Mapping)):
            raise SceneError(
                f"{where}[{i}]: expected a Light, got {type(light).__name__}"
            )
    return lights


@json_object
class Scene:
    """A scene, built in Python, written as the renderer's JSON.

    Fields left ``None`` (or empty) are not written, so the renderer's
    defaults apply (scenes/README.md). Mesh paths are relative to the
    folder of the JSON file (of the script, for a scene script).
    """

    materials: dict[str, Material] = json_field(default_factory=dict, kind=_materials)
    """Named materials; :meth:`material` adds one."""
    root: Node = json_field(default_factory=group, kind=_root)
    """The root group; :meth:`add` appends to its children."""
    lights: list[Light] = json_field(default_factory=list, kind=_lights)
    """Point lights."""
    ambient_light: Vec3 | AmbientSky | None = json_field(default=None, kind=_ambient)
    """``ambientLight``: a colour times each surface's kd, default (0.1, 0.1,
    0.1); or ``"sky"``: each surface lit by the frame's sky (its irradiance,
    through spherical harmonics). Any other string is a SceneError."""
    camera: Camera | None = json_field(default=None, kind=nested(Camera))
    """The view; the renderer's default camera when ``None``."""
    render: Render | None = json_field(default=None, kind=nested(Render))
    """Image size and sampling."""
    sky: Sky | None = json_field(default=None, kind=nested(Sky))
    """The physical sky and fog; none (``render.background``) when ``None``."""
    animation: Animation | None = json_field(default=None, kind=nested(Animation))
    """A frame sequence for ``dusk-render animate`` and the farm."""

    def material(
        self, name: str, material: Material | None = None, /, **fields: Any
    ) -> str:
        """Define material ``name`` and return the name, for nodes' ``mat``.

        Give a :class:`Material` or its fields as keywords (snake_case or
        the JSON's camelCase: ``refractive_index`` or ``refractiveIndex``).
        Defining a name again with the same values is allowed; with other
        values it is a :class:`SceneError`.
        """
        if material is not None and fields:
            raise TypeError("material(): give a Material or its fields, not both")
        if not isinstance(name, str) or not name:
            raise SceneError(
                f"material(): a name must be a non-empty string, got {name!r}"
            )
        new = material if material is not None else Material(**fields)
        if not isinstance(new, Material):
            raise SceneError(
                f"materials.{name}: expected a Material, got {type(new).__name__}"
            )
        old = self.materials.get(name)
        if old is not None and _material_json(old, name) != new.to_dict():
            raise SceneError(
                f"materials.{name}: already defined with other values "
                f"({_material_json(old, name)})"
            )
        self.materials[name] = new
        return name

    def add(self, node: Node) -> Node:
        """Append ``node`` to the root's children; return it."""
        return self.root.add(node)

    def to_dict(self) -> dict[str, Any]:
        """The scene as the renderer's JSON, as a dict.

        Raises :class:`SceneError` (a ValueError) naming the JSON path of
        the first value that cannot be right: a material used but not
        defined (``root.children[3].mat: unknown material 'glas'``), a
        vector without three numbers, a node that contains itself.
        """
        out: dict[str, Any] = {}
        materials = _materials(self.materials, "materials")
        if materials:
            out["materials"] = {
                name: _material_json(m, name) for name, m in materials.items()
            }
        out["root"] = _root(self.root, "root").to_dict("root", materials=materials)
        lights = _lights(self.lights, "lights")
        if lights:
            out["lights"] = [
                nested(Light)(light, f"lights[{i}]") for i, light in enumerate(lights)
            ]
        out.update(to_json(self, "", skip=("materials", "root", "lights")))
        return out

    def to_json(self, *, width: int = 88, indent: int = 2) -> str:
        """The scene as JSON text: objects indented, short values on one line."""
        return dumps(self.to_dict(), width=width, indent=indent)

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the scene's JSON to ``path``; return the path.

        Mesh paths are written as given: relative to ``path``'s folder.
        """
        text = self.to_json() + "\n"
        target = Path(path)
        target.write_text(text, encoding="utf-8")
        return target


def _material_json(material: Any, name: str) -> dict[str, Any]:
    result: dict[str, Any] = nested(Material)(material, f"materials.{name}")
    return result
