"""Build dusk scenes in Python: the JSON scene format as classes and functions.

```python
from dusk.scene import Scene, Camera, Light, Sky, Render, group, cube, mesh

def scene() -> Scene:
    s = Scene()
    grass = s.material("grass", kd=(0.28, 0.56, 0.24), ks=(0, 0, 0), shininess=0)
    s.add(mesh("assets/plane.obj", mat=grass, sca=10000, name="mesh_ground"))
    s.add(group(rot=("y", -10), children=[cube(mat=grass, sca=(20, 0.25, 1200))]))
    s.lights.append(Light(pos=(-6, 10, 8)))
    s.camera = Camera(pos=(-80, 50, 160), dir=(0.5, 0, -1), fov=90)
    s.sky = Sky(time_of_day=17.0, fog_scale=20)
    s.render = Render(width=1024, height=1024, aa=3)
    return s
```

The names and defaults are the JSON format's (scenes/README.md), in
snake_case: ``time_of_day`` is written ``timeOfDay``. Every class also takes
the camelCase names and refuses unknown ones with a TypeError that names
the field. Only the fields that are set are written, so every default stays
the renderer's. :meth:`Scene.to_dict` refuses what cannot be right, by its
JSON path (``root.children[3].mat: unknown material 'glas'``, a vector
without three numbers), and leaves range checks to the renderer (but for
``Sky.ground_albedo``, a reflectance in [0, 1]). ``Scene.ambient_light`` is
a colour or ``"sky"``, light from the frame's sky.

Modules: :mod:`.settings` (Material, Light, Camera, Render, ToneMap,
Gradient, Sky, Animation), :mod:`.nodes` (Node and its constructors),
:mod:`.document` (Scene), :mod:`.script` (running scene scripts),
:mod:`.values` (field kinds and the camelCase mapping), :mod:`.jsonfmt`.
"""

from .document import Scene
from .jsonfmt import dumps
from .nodes import (
    Ease,
    Node,
    NodeType,
    cube,
    cylinder,
    group,
    keyframe,
    mesh,
    plane,
    sphere,
)
from .script import load_script
from .settings import Animation, Camera, Gradient, Light, Material, Render, Sky, ToneMap
from .values import SceneError, camel

__all__ = [
    "Animation",
    "Camera",
    "Ease",
    "Gradient",
    "Light",
    "Material",
    "Node",
    "NodeType",
    "Render",
    "Scene",
    "SceneError",
    "Sky",
    "ToneMap",
    "camel",
    "cube",
    "cylinder",
    "dumps",
    "group",
    "keyframe",
    "load_script",
    "mesh",
    "plane",
    "sphere",
]
