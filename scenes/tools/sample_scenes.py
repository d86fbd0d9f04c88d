#!/usr/bin/env python3
"""Writes the sample scenes that need repeated geometry (checkerboards).

Run from anywhere: `python3 scenes/tools/sample_scenes.py`. The outputs are
committed; `make test` runs it with `--check`, which fails if a committed
file differs from what the script makes.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from generated import write_or_check

SCENES = Path(__file__).resolve().parent.parent

Node = dict[str, Any]

SKY_GRADIENT = {"top": [0.22, 0.4, 0.85], "bottom": [0.85, 0.85, 0.92]}


def checker(n: int, tile: float, height: float = 0.05) -> Node:
    """An n×n board of tile×tile squares centred on the origin, top at y=0."""
    half = tile / 2
    children = []
    for i in range(n):
        for j in range(n):
            x = (i - (n - 1) / 2) * tile
            z = (j - (n - 1) / 2) * tile
            children.append(
                {
                    "type": "cube",
                    "mat": "checkerLight" if (i + j) % 2 == 0 else "checkerDark",
                    "tra": [x, -height, z],
                    "sca": [half, height, half],
                }
            )
    return {"name": "floor", "children": children}


CHECKER_MATERIALS = {
    "checkerLight": {"kd": [0.85, 0.85, 0.82], "ks": [0.1, 0.1, 0.1], "shininess": 20},
    "checkerDark": {"kd": [0.12, 0.12, 0.16], "ks": [0.1, 0.1, 0.1], "shininess": 20},
}


def reflections() -> dict[str, Any]:
    """Seed figure 1: five spheres, reflectivity 0 to 1 from left to right."""
    materials = dict(CHECKER_MATERIALS)
    spheres = []
    for k, r in enumerate([0.0, 0.25, 0.5, 0.75, 1.0]):
        name = f"mirror{int(r * 100):03d}"
        materials[name] = {
            "kd": [0.8, 0.25, 0.2],
            "ks": [0.6, 0.6, 0.6],
            "shininess": 80,
            "reflectivity": r,
        }
        spheres.append(
            {
                "name": f"sphere_{name}",
                "type": "sphere",
                "mat": name,
                "tra": [(k - 2) * 2.5, 1, 0],
            }
        )
    return {
        "materials": materials,
        "root": {
            "children": [checker(12, 2.0), {"name": "spheres", "children": spheres}]
        },
        "lights": [
            {"pos": [-6, 10, 8], "color": [0.9, 0.88, 0.85]},
            {"pos": [8, 6, 6], "color": [0.35, 0.35, 0.4]},
        ],
        "ambientLight": [0.15, 0.15, 0.15],
        "camera": {"pos": [0, 3.2, 11], "lookAt": [0, 0.9, 0], "fov": 38},
        "render": {"width": 640, "height": 320, "background": SKY_GRADIENT},
    }


def refractions() -> dict[str, Any]:
    """Seed figure 2: a mirror, a half-mirror half-glass, three glasses."""
    materials = dict(CHECKER_MATERIALS)
    materials.update(
        {
            "mirror": {
                "kd": [0.2, 0.2, 0.2],
                "ks": [0.5, 0.5, 0.5],
                "shininess": 100,
                "reflectivity": 1.0,
            },
            "halfGlass": {
                "kd": [0.2, 0.2, 0.2],
                "ks": [0.5, 0.5, 0.5],
                "shininess": 100,
                "reflectivity": 0.5,
                "transparency": 0.5,
                "refractiveIndex": 1.33,
            },
            "poleRed": {
                "kd": [0.85, 0.15, 0.1],
                "ks": [0.3, 0.3, 0.3],
                "shininess": 30,
            },
            "poleGreen": {
                "kd": [0.15, 0.7, 0.2],
                "ks": [0.3, 0.3, 0.3],
                "shininess": 30,
            },
            "poleBlue": {
                "kd": [0.15, 0.3, 0.85],
                "ks": [0.3, 0.3, 0.3],
                "shininess": 30,
            },
        }
    )
    spheres: list[Node] = [
        {"name": "sphere_mirror", "type": "sphere", "mat": "mirror", "tra": [-5, 1, 0]},
        {
            "name": "sphere_halfGlass",
            "type": "sphere",
            "mat": "halfGlass",
            "tra": [-2.5, 1, 0],
        },
    ]
    for k, ior in enumerate([1.33, 1.5, 1.7]):
        name = f"glass{int(round(ior * 100))}"
        materials[name] = {
            "kd": [0.2, 0.2, 0.2],
            "ks": [0.6, 0.6, 0.6],
            "shininess": 150,
            "transparency": 1.0,
            "refractiveIndex": ior,
        }
        spheres.append(
            {
                "name": f"sphere_{name}",
                "type": "sphere",
                "mat": name,
                "tra": [k * 2.5, 1, 0],
            }
        )
    poles = [
        {
            "name": f"pole{i}",
            "type": "cylinder",
            "mat": ["poleRed", "poleGreen", "poleBlue"][i % 3],
            "tra": [-6 + i * 1.5, 2, -4],
            "sca": [0.25, 2, 0.25],
        }
        for i in range(9)
    ]
    return {
        "materials": materials,
        "root": {
            "children": [
                checker(12, 2.0),
                {"name": "spheres", "children": spheres},
                {"name": "poles", "children": poles},
            ]
        },
        "lights": [
            {"pos": [-6, 10, 8], "color": [0.9, 0.88, 0.85]},
            {"pos": [8, 6, 6], "color": [0.35, 0.35, 0.4]},
        ],
        "ambientLight": [0.15, 0.15, 0.15],
        "camera": {"pos": [0, 3.2, 11], "lookAt": [0, 0.9, 0], "fov": 38},
        "render": {"width": 640, "height": 320, "background": SKY_GRADIENT},
    }


def glossy() -> dict[str, Any]:
    """Seed figure 3: the refraction scene with glossiness 0.05 on every
    material."""
    scene = refractions()
    for material in scene["materials"].values():
        material["glossiness"] = 0.05
    return scene


def dof() -> dict[str, Any]:
    """Seed figure 5: a row of boxes receding from the camera, focused on
    the second from the left (render with `--set camera.blurAmount=0` for
    the figure's sharp half)."""
    materials = dict(CHECKER_MATERIALS)
    colours = [
        [0.85, 0.2, 0.15],
        [0.2, 0.7, 0.25],
        [0.2, 0.35, 0.85],
        [0.9, 0.75, 0.2],
        [0.7, 0.3, 0.8],
    ]
    boxes = []
    eye = [0.0, 2.2, 9.0]
    positions = [[-3.0 + 2.2 * k, 0.8, 3.0 - 4.0 * k] for k in range(5)]
    for k, (colour, pos) in enumerate(zip(colours, positions)):
        materials[f"box{k}"] = {"kd": colour, "ks": [0.4, 0.4, 0.4], "shininess": 40}
        boxes.append(
            {
                "type": "cube",
                "mat": f"box{k}",
                "tra": pos,
                "rot": ["y", 20 * k],
                "sca": 0.8,
            }
        )
    target = positions[1]
    focus = math.dist(eye, target)
    return {
        "materials": materials,
        "root": {"children": [checker(16, 2.0), {"name": "boxes", "children": boxes}]},
        "lights": [
            {"pos": [-6, 10, 8], "color": [0.9, 0.88, 0.85]},
            {"pos": [8, 6, 6], "color": [0.35, 0.35, 0.4]},
        ],
        "ambientLight": [0.15, 0.15, 0.15],
        "camera": {
            "pos": eye,
            "lookAt": [0.5, 0.8, -3.0],
            "fov": 45,
            "focalDistance": round(focus, 4),
            "blurAmount": 0.04,
        },
        "render": {"width": 640, "height": 360, "background": SKY_GRADIENT},
    }


def keyframes() -> dict[str, Any]:
    """Seed figure 7: a cube that drops (easeOutQuad), then moves right,
    turns 90° and grows at once (easeInOutQuad): 20 frames."""
    materials = dict(CHECKER_MATERIALS)
    materials["cube"] = {
        "kd": [0.85, 0.35, 0.2],
        "ks": [0.5, 0.5, 0.5],
        "shininess": 50,
    }
    cube = {
        "name": "node_cube",
        "tra": [-2.5, 4.0, 0],
        "children": [
            {
                "name": "keyframe_drop",
                "type": "keyframe",
                "t0": 12.0,
                "t1": 12.4,
                "ease": "easeOutQuad",
                "tra": [0, -3.0, 0],
                "children": [
                    {
                        "name": "keyframe_slide",
                        "type": "keyframe",
                        "t0": 12.45,
                        "t1": 12.95,
                        "ease": "easeInOutQuad",
                        "tra": [4.5, 0.5, 0],
                        "rot": ["y", 90],
                        "sca": 1.5,
                        "children": [{"type": "cube", "mat": "cube"}],
                    }
                ],
            }
        ],
    }
    return {
        "materials": materials,
        "root": {"children": [checker(12, 2.0), cube]},
        "lights": [
            {"pos": [-6, 10, 8], "color": [0.9, 0.88, 0.85]},
            {"pos": [8, 6, 6], "color": [0.35, 0.35, 0.4]},
        ],
        "ambientLight": [0.15, 0.15, 0.15],
        "camera": {"pos": [0, 4, 12], "lookAt": [0, 1.5, 0], "fov": 45},
        "render": {"width": 320, "height": 240, "background": SKY_GRADIENT},
        "animation": {"startTimeOfDay": 12.0, "timeIncrement": 0.05, "numFrames": 20},
    }


def aa() -> dict[str, Any]:
    """Seed figure 4: a receding checkerboard and thin poles, where aliasing
    shows as jagged edges and moiré (render with --aa 1 and with the default)."""
    materials = dict(CHECKER_MATERIALS)
    materials["pole"] = {"kd": [0.9, 0.75, 0.2], "ks": [0.4, 0.4, 0.4], "shininess": 40}
    materials["block"] = {
        "kd": [0.3, 0.55, 0.85],
        "ks": [0.4, 0.4, 0.4],
        "shininess": 40,
    }
    poles = [
        {
            "type": "cylinder",
            "mat": "pole",
            "tra": [-6 + i * 1.2, 2.5, -6 - i * 2.0],
            "sca": [0.06, 2.5, 0.06],
        }
        for i in range(10)
    ]
    return {
        "materials": materials,
        "root": {
            "children": [
                checker(40, 1.5),
                {"name": "poles", "children": poles},
                {
                    "name": "block",
                    "type": "cube",
                    "mat": "block",
                    "tra": [2.5, 1, 2],
                    "rot": ["y", 25],
                    "sca": 1,
                },
            ]
        },
        "lights": [{"pos": [-10, 12, 10], "color": [1, 1, 1]}],
        "ambientLight": [0.2, 0.2, 0.2],
        "camera": {"pos": [0, 2.5, 9], "lookAt": [0, 1, -5], "fov": 55},
        "render": {"width": 400, "height": 240, "background": SKY_GRADIENT},
    }


def torus_obj(u: int, v: int, minor: float) -> str:
    """A low-poly torus (major radius 1) about the y axis, outward winding."""
    lines = ["# low-poly torus, written by scenes/tools/sample_scenes.py"]
    for i in range(u):
        a = 2 * math.pi * i / u
        for j in range(v):
            b = 2 * math.pi * j / v
            ring = 1 + minor * math.cos(b)
            lines.append(
                f"v {ring * math.cos(a):.6f} {minor * math.sin(b):.6f} {ring * math.sin(a):.6f}"
            )
    for i in range(u):
        for j in range(v):
            a, b = i * v + j, ((i + 1) % u) * v + j
            c, d = ((i + 1) % u) * v + (j + 1) % v, i * v + (j + 1) % v
            lines.append(f"f {a + 1} {c + 1} {b + 1}")
            lines.append(f"f {a + 1} {d + 1} {c + 1}")
    return "\n".join(lines) + "\n"


def waves_obj(n: int, waves: float, amplitude: float) -> str:
    """An n×n grid over [-1, 1]² in xz with sine waves in y, facing +y."""
    lines = ["# wave grid, written by scenes/tools/sample_scenes.py"]
    for i in range(n + 1):
        for j in range(n + 1):
            x, z = -1 + 2 * i / n, -1 + 2 * j / n
            y = amplitude * math.sin(waves * x) * math.cos(waves * z)
            lines.append(f"v {x:.6f} {y:.6f} {z:.6f}")
    for i in range(n):
        for j in range(n):
            a, b = i * (n + 1) + j, (i + 1) * (n + 1) + j
            c, d = (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1
            lines.append(f"f {a + 1} {d + 1} {c + 1}")
            lines.append(f"f {a + 1} {c + 1} {b + 1}")
    return "\n".join(lines) + "\n"


def phong() -> dict[str, Any]:
    """Seed figure 10: coarse meshes shaded flat (left) and with
    interpolated normals (right): a torus and a patch of water."""
    materials = dict(CHECKER_MATERIALS)
    materials["clay"] = {
        "kd": [0.85, 0.45, 0.25],
        "ks": [0.6, 0.6, 0.6],
        "shininess": 60,
    }
    materials["water"] = {
        "kd": [0.2, 0.2, 0.8],
        "ks": [0.8, 0.8, 0.8],
        "shininess": 200,
        "reflectivity": 0.8,
        "transparency": 0.8,
        "refractiveIndex": 1.33,
    }

    def pair(x: float, smooth: bool) -> Node:
        return {
            "name": "smooth" if smooth else "flat",
            "tra": [x, 0, 0],
            "children": [
                {
                    "type": "mesh",
                    "mesh": "assets/torus_lowpoly.obj",
                    "smooth": smooth,
                    "mat": "clay",
                    "tra": [0, 1.1, -0.5],
                    "rot": ["x", 60],
                    "sca": 1.1,
                },
                {
                    "type": "mesh",
                    "mesh": "assets/waves.obj",
                    "smooth": smooth,
                    "mat": "water",
                    "tra": [0, 0.15, 1.6],
                    "sca": [1.5, 1, 1.0],
                },
            ],
        }

    return {
        "materials": materials,
        "root": {"children": [checker(12, 2.0), pair(-2.2, False), pair(2.2, True)]},
        "lights": [
            {"pos": [-6, 10, 8], "color": [0.9, 0.88, 0.85]},
            {"pos": [8, 6, 6], "color": [0.35, 0.35, 0.4]},
        ],
        "ambientLight": [0.15, 0.15, 0.15],
        "camera": {"pos": [0, 4.5, 9], "lookAt": [0, 0.7, 0], "fov": 40},
        "render": {"width": 640, "height": 360, "background": SKY_GRADIENT},
    }


def fog() -> dict[str, Any]:
    """Seed figure 8: rows of blocks receding over a plain at 17:00, so the
    far ones fade into the sky's colour (render with `--set sky.fog=false`
    for the figure's left half)."""
    materials = {
        "grass": {"kd": [0.28, 0.56, 0.24]},
        "building": {"kd": [0.85, 0.8, 0.75], "ks": [0.5, 0.5, 0.5], "shininess": 25},
    }
    blocks = []
    for row in range(14):
        for side in (-1, 1):
            height = 12 + 9 * ((row * 7 + (side + 1) * 3) % 5)
            blocks.append(
                {
                    "type": "cube",
                    "mat": "building",
                    "tra": [side * (30 + 6 * (row % 3)), height, -40 - row * 70],
                    "sca": [12, height, 12],
                }
            )
    return {
        "materials": materials,
        "root": {
            "children": [
                {"name": "ground", "type": "plane", "mat": "grass", "sca": 10000},
                {"name": "blocks", "children": blocks},
            ]
        },
        "ambientLight": [0.3, 0.3, 0.3],
        "camera": {"pos": [0, 18, 60], "dir": [0, -0.05, -1], "fov": 60},
        "render": {"width": 480, "height": 270, "exposure": 0.6},
        "sky": {"timeOfDay": 17.0, "fogScale": 20},
    }


GALLERY_TIME = 17.0


def _shift_keyframes(node: Node, hours: float) -> None:
    if node.get("type") == "keyframe":
        node["t0"] = round(node["t0"] + hours, 9)
        node["t1"] = round(node["t1"] + hours, 9)
    for child in node.get("children", []):
        _shift_keyframes(child, hours)


def seed_lit(scene: dict[str, Any]) -> dict[str, Any]:
    """The scene lit as the seed lit its figures: by the sun at 17:00 with
    fog (no point lights, no gradient background), over grass to the
    horizon. An animation is moved to start at 17:00, its keyframes with it.
    """
    lit = json.loads(json.dumps(scene))
    lit.pop("lights", None)
    lit["render"].pop("background", None)
    lit["render"]["exposure"] = 0.6
    lit["sky"] = {"timeOfDay": GALLERY_TIME, "fogScale": 20}
    lit["materials"]["galleryGrass"] = {
        "kd": [0.28, 0.56, 0.24],
        "ks": [0, 0, 0],
        "shininess": 0,
    }
    lit["root"]["children"].insert(
        0,
        {
            "name": "ground",
            "type": "plane",
            "mat": "galleryGrass",
            "tra": [0, -0.1, 0],
            "sca": 10000,
        },
    )
    animation = lit.get("animation")
    if animation:
        shift = GALLERY_TIME - animation["startTimeOfDay"]
        animation["startTimeOfDay"] = GALLERY_TIME
        _shift_keyframes(lit["root"], shift)
    return lit


def text(scene: dict[str, Any]) -> str:
    return json.dumps(scene, indent=1) + "\n"


def main(argv: list[str]) -> int:
    files = {
        "reflections.json": text(reflections()),
        "refractions.json": text(refractions()),
        "glossy.json": text(glossy()),
        "dof.json": text(dof()),
        "keyframes.json": text(keyframes()),
        "aa.json": text(aa()),
        "phong.json": text(phong()),
        "fog.json": text(fog()),
        # The gallery's versions (make gallery), lit by the sun at 17:00.
        "gallery_reflections.json": text(seed_lit(reflections())),
        "gallery_refractions.json": text(seed_lit(refractions())),
        "gallery_glossy.json": text(seed_lit(glossy())),
        "gallery_dof.json": text(seed_lit(dof())),
        "gallery_aa.json": text(seed_lit(aa())),
        "gallery_keyframes.json": text(seed_lit(keyframes())),
        "gallery_phong.json": text(seed_lit(phong())),
        "assets/torus_lowpoly.obj": torus_obj(16, 8, 0.42),
        "assets/waves.obj": waves_obj(12, 5.0, 0.08),
    }
    return write_or_check(SCENES, files, argv, __file__)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
