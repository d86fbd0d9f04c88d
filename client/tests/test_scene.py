"""dusk.scene: scenes built in Python are exactly the JSON the renderer takes."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
from pathlib import Path
from typing import Any

import pytest

from dusk.scene import (
    Animation,
    Camera,
    Gradient,
    Light,
    Material,
    Node,
    Render,
    Scene,
    SceneError,
    Sky,
    ToneMap,
    camel,
    cube,
    cylinder,
    dumps,
    group,
    keyframe,
    mesh,
    plane,
    sphere,
)

from .conftest import REPO, renderer_binary


def loose(function: Any) -> Any:
    """``function`` without its static types, to call it wrongly on purpose."""
    return function


FORMAT_RS = REPO / "renderer" / "src" / "scene" / "format.rs"


def city() -> Scene:
    """The brief's example: the seed's city, as a scene script would build it."""
    s = Scene()
    grass = s.material("grass", kd=(0.28, 0.56, 0.24), ks=(0, 0, 0), shininess=0)
    s.material("road", kd=(0.2, 0.2, 0.2))
    s.add(mesh("assets/plane.obj", mat=grass, sca=10000, name="mesh_ground"))
    road = group(
        name="node_scene",
        rot=("y", -10),
        children=[cube(mat="road", tra=(-40, 0.25, -1000), sca=(20, 0.25, 1200))],
    )
    s.add(road)
    train = road.add(keyframe(t0=16.8, t1=17.2, ease="easeOutQuad", tra=(0, 0, -200)))
    train.add(mesh("assets/train.obj", smooth=True, sca=5))
    s.lights.append(Light(pos=(-6, 10, 8), color=(0.9, 0.88, 0.85)))
    s.camera = Camera(pos=(-80, 50, 160), dir=(0.5, 0, -1), up=(0, 1, 0), fov=90)
    s.ambient_light = (0.3, 0.3, 0.3)
    s.sky = Sky(time_of_day=17.0, fog=True, fog_scale=20)
    s.animation = Animation(
        start_time_of_day=16.5, time_increment=0.1 / 30, num_frames=510
    )
    s.render = Render(width=1024, height=1024, aa=3)
    return s


CITY_JSON: dict[str, Any] = {
    "materials": {
        "grass": {"kd": [0.28, 0.56, 0.24], "ks": [0, 0, 0], "shininess": 0},
        "road": {"kd": [0.2, 0.2, 0.2]},
    },
    "root": {
        "children": [
            {
                "name": "mesh_ground",
                "type": "mesh",
                "mesh": "assets/plane.obj",
                "mat": "grass",
                "sca": 10000,
            },
            {
                "name": "node_scene",
                "rot": ["y", -10],
                "children": [
                    {
                        "type": "cube",
                        "mat": "road",
                        "tra": [-40, 0.25, -1000],
                        "sca": [20, 0.25, 1200],
                    },
                    {
                        "type": "keyframe",
                        "t0": 16.8,
                        "t1": 17.2,
                        "ease": "easeOutQuad",
                        "tra": [0, 0, -200],
                        "children": [
                            {
                                "type": "mesh",
                                "mesh": "assets/train.obj",
                                "smooth": True,
                                "sca": 5,
                            }
                        ],
                    },
                ],
            },
        ]
    },
    "lights": [{"pos": [-6, 10, 8], "color": [0.9, 0.88, 0.85]}],
    "ambientLight": [0.3, 0.3, 0.3],
    "camera": {"pos": [-80, 50, 160], "dir": [0.5, 0, -1], "up": [0, 1, 0], "fov": 90},
    "render": {"width": 1024, "height": 1024, "aa": 3},
    "sky": {"timeOfDay": 17.0, "fog": True, "fogScale": 20},
    "animation": {
        "startTimeOfDay": 16.5,
        "timeIncrement": 0.1 / 30,
        "numFrames": 510,
    },
}


def test_a_built_scene_equals_the_hand_written_json() -> None:
    scene = city()
    assert scene.to_dict() == CITY_JSON
    # Tuples became lists and the text parses back to the same scene.
    assert json.loads(scene.to_json()) == CITY_JSON
    assert list(scene.to_dict()) == list(CITY_JSON)  # the README's order


def test_only_set_fields_are_written() -> None:
    assert Scene().to_dict() == {"root": {}}
    assert Material().to_dict() == {}
    assert Camera(fov=40).to_dict() == {"fov": 40}
    assert group().to_dict() == {}
    assert cube().to_dict() == {"type": "cube"}


# Every field of every JSON object, in snake_case, with a value, and the
# JSON it must give: each name written by hand from scenes/README.md.
FULL: list[tuple[type, dict[str, Any], dict[str, Any]]] = [
    (
        Material,
        {
            "kd": (0.6, 0.9, 0.9),
            "ks": (0.5, 0.5, 0.5),
            "shininess": 100,
            "reflectivity": 0.2,
            "transparency": 0.9,
            "refractive_index": 1.33,
            "glossiness": 0.05,
        },
        {
            "kd": [0.6, 0.9, 0.9],
            "ks": [0.5, 0.5, 0.5],
            "shininess": 100,
            "reflectivity": 0.2,
            "transparency": 0.9,
            "refractiveIndex": 1.33,
            "glossiness": 0.05,
        },
    ),
    (
        Light,
        {"pos": (1, 2, 3), "color": (1, 0.9, 0.8), "falloff": (1, 0.01, 0)},
        {"pos": [1, 2, 3], "color": [1, 0.9, 0.8], "falloff": [1, 0.01, 0]},
    ),
    (
        Camera,
        {
            "pos": (0, 1, 10),
            "look_at": (0, 0, 0),
            "up": (0, 1, 0),
            "fov": 60,
            "focal_distance": 10,
            "blur_amount": 0.01,
        },
        {
            "pos": [0, 1, 10],
            "lookAt": [0, 0, 0],
            "up": [0, 1, 0],
            "fov": 60,
            "focalDistance": 10,
            "blurAmount": 0.01,
        },
    ),
    (
        Render,
        {
            "width": 32,
            "height": 16,
            "aa": 2,
            "max_depth": 4,
            "background": Gradient(top=(0.2, 0.4, 0.8), bottom=(0.8, 0.8, 0.9)),
            "seed": 7,
            "glossy_samples": 2,
            "passes": 2,
            "target_error": 0.02,
            "min_passes": 3,
            "max_passes": 12,
            "dof_samples": 2,
            "exposure": 1.5,
            "tone_map": ToneMap(
                toe_strength=0.4,
                toe_length=0.6,
                shoulder_strength=2.5,
                shoulder_length=0.5,
                shoulder_angle=0.1,
                gamma=1.1,
            ),
        },
        {
            "width": 32,
            "height": 16,
            "aa": 2,
            "maxDepth": 4,
            "background": {"top": [0.2, 0.4, 0.8], "bottom": [0.8, 0.8, 0.9]},
            "seed": 7,
            "glossySamples": 2,
            "passes": 2,
            "targetError": 0.02,
            "minPasses": 3,
            "maxPasses": 12,
            "dofSamples": 2,
            "exposure": 1.5,
            "toneMap": {
                "toeStrength": 0.4,
                "toeLength": 0.6,
                "shoulderStrength": 2.5,
                "shoulderLength": 0.5,
                "shoulderAngle": 0.1,
                "gamma": 1.1,
            },
        },
    ),
    (
        Sky,
        {
            "time_of_day": 17,
            "sun_intensity": 20,
            "method": "seed",
            "view_samples": 8,
            "fog_samples": 4,
            "light_samples": 16,
            "mie_g": 0.7,
            "turbidity": 2,
            "sun_disc": True,
            "sky_view": False,
            "sun_light": "skyColor",
            "fog": True,
            "fog_scale": 20,
            "fog_method": "march",
            "ground_albedo": (0.28, 0.56, 0.24),
        },
        {
            "timeOfDay": 17,
            "sunIntensity": 20,
            "method": "seed",
            "viewSamples": 8,
            "fogSamples": 4,
            "lightSamples": 16,
            "mieG": 0.7,
            "turbidity": 2,
            "sunDisc": True,
            "skyView": False,
            "sunLight": "skyColor",
            "fog": True,
            "fogScale": 20,
            "fogMethod": "march",
            "groundAlbedo": [0.28, 0.56, 0.24],
        },
    ),
    (
        Animation,
        {"start_time_of_day": 16.5, "time_increment": 0.01, "num_frames": 3},
        {"startTimeOfDay": 16.5, "timeIncrement": 0.01, "numFrames": 3},
    ),
]


@pytest.mark.parametrize(("cls", "snake", "expected"), FULL, ids=lambda v: "")
def test_every_field_maps_snake_case_to_the_json_name(
    cls: type, snake: dict[str, Any], expected: dict[str, Any]
) -> None:
    assert cls(**snake).to_dict() == expected
    # The JSON's own names are taken too, and mean the same.
    as_camel = {camel(k): v for k, v in snake.items()}
    assert cls(**as_camel).to_dict() == expected
    # Every field of the class is covered (Camera's dir excludes lookAt).
    names = {camel(f.name) for f in dataclasses.fields(cls)}
    assert names == set(expected) | ({"dir"} if cls is Camera else set())
    if cls is Camera:
        assert Camera(dir=(0.5, 0, -1)).to_dict() == {"dir": [0.5, 0, -1]}


def test_the_classes_have_exactly_the_renderers_fields() -> None:
    """Guard against drift: each class against the renderer's serde struct."""
    if not FORMAT_RS.is_file():
        pytest.skip("no renderer source in this checkout")
    source = FORMAT_RS.read_text()
    ours = {
        "Scene": Scene,
        "Material": Material,
        "Node": Node,
        "Light": Light,
        "Camera": Camera,
        "RenderSettings": Render,
        "Animation": Animation,
        "SkySettings": Sky,
        "ToneMapSettings": ToneMap,
    }
    for struct, cls in ours.items():
        body = re.search(rf"pub struct {struct} \{{(.*?)\n\}}", source, re.DOTALL)
        assert body, struct
        names = []
        skip = False
        for line in body.group(1).splitlines():
            line = line.strip()
            skip = skip or "#[serde(skip)]" in line
            field = re.match(r"pub (\w+):", line)
            if field:
                if not skip:
                    names.append("type" if field.group(1) == "kind" else field.group(1))
                skip = False
        expected = set(names)
        assert len(names) == len(set(names)), struct
        assert {f.name for f in dataclasses.fields(cls)} == expected, struct


def test_nodes_and_their_shapes() -> None:
    assert sphere(sca=2).to_dict() == {"type": "sphere", "sca": 2}
    assert cylinder(rot=[("y", 90), ("x", 10)]).to_dict() == {
        "type": "cylinder",
        "rot": [["y", 90], ["x", 10]],
    }
    assert plane(rot=((1, 0, 0), 45)).to_dict() == {
        "type": "plane",
        "rot": [[1, 0, 0], 45],
    }
    assert cube(rot=[((0, 1, 0), 30)]).to_dict() == {
        "type": "cube",
        "rot": [[[0, 1, 0], 30]],
    }
    assert mesh(Path("assets") / "a.obj").to_dict() == {
        "type": "mesh",
        "mesh": "assets/a.obj",
    }
    assert keyframe(1, 2).to_dict() == {"type": "keyframe", "t0": 1, "t1": 2}
    assert Render(background=(0.1, 0.2, 0.3)).to_dict() == {
        "background": [0.1, 0.2, 0.3]
    }
    assert Render(tone_map={"gamma": 2}).to_dict() == {"toneMap": {"gamma": 2}}


def test_a_shared_node_is_written_in_each_place() -> None:
    s = Scene()
    tree = group(name="tree", children=[cylinder(), sphere(tra=(0, 2, 0))])
    s.add(group(tra=(5, 0, 0), children=[tree]))
    s.add(group(tra=(-5, 0, 0), children=[tree]))
    out = s.to_dict()["root"]["children"]
    assert out[0]["children"] == out[1]["children"]


def test_material_takes_snake_or_camel_case_and_returns_its_name() -> None:
    s = Scene()
    assert s.material("glass", refractive_index=1.5, transparency=0.9) == "glass"
    assert s.material("water", refractiveIndex=1.33) == "water"
    assert s.material("glass", refractive_index=1.5, transparency=0.9) == "glass"
    assert s.to_dict()["materials"] == {
        "glass": {"transparency": 0.9, "refractiveIndex": 1.5},
        "water": {"refractiveIndex": 1.33},
    }
    with pytest.raises(SceneError, match="materials.glass: already defined"):
        s.material("glass", transparency=0.5)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: loose(Scene().material)("m", colour=(1, 0, 0)), "colour"),
        (lambda: loose(Light)(pos=(0, 0, 0), colour=(1, 0, 0)), "colour"),
        (lambda: loose(Camera)(look_at_point=(0, 0, 0)), "look_at_point"),
        (lambda: loose(Render)(widht=3), "widht"),
        (lambda: loose(Sky)(timeofday=3), "timeofday"),
        (lambda: loose(Animation)(time_increment=1, num_frames=2, frames=3), "frames"),
        (lambda: loose(ToneMap)(toe=1), "toe"),
        (lambda: loose(Scene)(ambient=(1, 1, 1)), "ambient"),
        (lambda: loose(Node)(kind="cube"), "kind"),
    ],
)
def test_an_unknown_keyword_is_a_type_error_naming_it(make: Any, field: str) -> None:
    with pytest.raises(TypeError, match=f"unknown field '{field}'"):
        make()


def test_an_unknown_keyword_suggests_the_right_name() -> None:
    with pytest.raises(TypeError, match="did you mean 'timeOfDay'"):
        loose(Sky)(timeofday=3)
    with pytest.raises(TypeError, match="did you mean 'refractiveIndex'"):
        loose(Material)(refractive_idx=1.5)


def test_a_field_given_twice_is_refused() -> None:
    with pytest.raises(TypeError, match="given twice"):
        loose(Sky)(time_of_day=3, timeOfDay=4)


def test_an_undefined_material_is_refused_with_its_path() -> None:
    s = Scene()
    s.material("glass")
    s.add(sphere(mat="glass"))
    s.add(group(children=[cube(), group(children=[cube(mat="glas")])]))
    with pytest.raises(SceneError) as caught:
        s.to_dict()
    assert str(caught.value).startswith(
        "root.children[1].children[1].children[0].mat: unknown material 'glas'; "
        "did you mean 'glass'?"
    )
    with pytest.raises(ValueError, match=r"^root.children\[0\].mat"):
        Scene(root=group(children=[sphere(mat="none")])).to_dict()


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: cube(tra=(1, 2)), r"Node.tra: expected \[x, y, z\], got \(1, 2\)"),
        (lambda: loose(cube)(tra=(1, "2", 3)), r"Node.tra\[1\]: expected a number"),
        (lambda: loose(cube)(sca="big"), "Node.sca: expected a number or"),
        (lambda: cube(rot=("w", 5)), "Node.rot: unknown axis 'w'"),
        (lambda: cube(rot=[("y", 5), ("x",)]), r"Node.rot\[1\]: expected"),
        (lambda: cube(tra=(0, float("nan"), 0)), "not a finite number"),
        (lambda: loose(Render)(width=512.0), "Render.width: expected an integer"),
        (lambda: loose(Sky)(fog=1), "Sky.fog: expected true or false"),
        (lambda: loose(Sky)(method="tabel"), "did you mean 'table'"),
        (
            lambda: loose(keyframe)(1, 2, "easeOut"),
            "Node.ease: unknown value 'easeOut'",
        ),
        (lambda: Camera(dir=(0, 0, -1), look_at=(0, 0, 0)), "not both"),
        (lambda: Node(type="mesh"), "a mesh node needs `mesh`"),
        (lambda: Node(type="keyframe", t0=1), "needs t0 and t1"),
        (lambda: Node(type="cube", smooth=True), "only mesh nodes"),
        (
            lambda: loose(group)(children=[{"type": "cube"}]),
            r"children\[0\]: expected a node",
        ),
        (lambda: loose(cube)(mat=Material()), "expected a material name"),
    ],
)
def test_obviously_wrong_values_are_refused_where_written(
    make: Any, message: str
) -> None:
    with pytest.raises(SceneError, match=message):
        make()


def test_wrong_values_set_later_are_refused_by_path() -> None:
    s = Scene()
    s.camera = Camera()
    s.camera.pos = (0, 1)
    with pytest.raises(SceneError, match=r"^camera.pos: expected \[x, y, z\]"):
        s.to_dict()
    s.camera = (0, 0, 1)  # type: ignore[assignment]
    with pytest.raises(SceneError, match="^camera: expected a Camera"):
        s.to_dict()
    s.camera = None
    s.lights.append(Light(pos=(0, 0, 0)))
    s.lights[0].color = (1, 1)
    with pytest.raises(SceneError, match=r"^lights\[0\].color"):
        s.to_dict()


def test_a_node_that_contains_itself_is_refused() -> None:
    s = Scene()
    loop = s.add(group())
    loop.add(group(children=[loop]))
    with pytest.raises(
        SceneError, match=r"root.children\[0\].children\[0\].children\[0\]"
    ):
        s.to_dict()


def test_ambient_light_is_a_colour_or_the_sky() -> None:
    assert Scene(ambient_light=(0.3, 0.3, 0.3)).to_dict()["ambientLight"] == [
        0.3,
        0.3,
        0.3,
    ]
    assert Scene(ambient_light="sky").to_dict()["ambientLight"] == "sky"
    assert loose(Scene)(ambientLight="sky").to_dict()["ambientLight"] == "sky"
    s = Scene()
    s.ambient_light = "sky"
    assert s.to_dict() == {"root": {}, "ambientLight": "sky"}


@pytest.mark.parametrize(
    "value", ["Sky", "sky ", "", "constant", b"sky", (1, 1), {"r": 1}, 0.3, None]
)
def test_ambient_light_refuses_anything_else(value: Any) -> None:
    if value is None:  # unset is fine: the renderer's default
        assert "ambientLight" not in Scene(ambient_light=value).to_dict()
        return
    expected = r'^Scene.ambientLight: expected \[r, g, b\] or "sky", got '
    with pytest.raises(SceneError, match=expected):
        Scene(ambient_light=value)
    # Set later, it is refused by its JSON path.
    s = Scene()
    s.ambient_light = value
    with pytest.raises(
        SceneError, match=r'^ambientLight: expected \[r, g, b\] or "sky"'
    ):
        s.to_dict()


def test_ambient_light_components_are_numbers() -> None:
    with pytest.raises(
        SceneError, match=r"^Scene.ambientLight\[1\]: expected a number"
    ):
        Scene(ambient_light=loose((1, "2", 3)))


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (0.3, 0.3),
        (0, 0),
        (1, 1),
        ((0.28, 0.56, 0.24), [0.28, 0.56, 0.24]),
        ([0, 1, 0.5], [0, 1, 0.5]),
    ],
)
def test_ground_albedo_is_a_number_or_a_colour(value: Any, expected: Any) -> None:
    assert Sky(ground_albedo=value).to_dict() == {"groundAlbedo": expected}
    assert loose(Sky)(groundAlbedo=value).to_dict() == {"groundAlbedo": expected}


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (1.5, r"^Sky.groundAlbedo: must be in \[0, 1\], got 1.5"),
        (-0.1, r"^Sky.groundAlbedo: must be in \[0, 1\], got -0.1"),
        ((0.2, 1.2, 0.2), r"^Sky.groundAlbedo\[1\]: must be in \[0, 1\], got 1.2"),
        ((0.2, 0.2), r"^Sky.groundAlbedo: expected a number or \[r, g, b\]"),
        ("grass", r"^Sky.groundAlbedo: expected a number or \[r, g, b\]"),
        (True, r"^Sky.groundAlbedo: expected a number or \[r, g, b\]"),
        ((0.2, "0.5", 0.2), r"^Sky.groundAlbedo\[1\]: expected a number"),
        (float("nan"), "not a finite number"),
    ],
)
def test_ground_albedo_is_a_reflectance(value: Any, message: str) -> None:
    with pytest.raises(SceneError, match=message):
        loose(Sky)(ground_albedo=value)


def test_ground_albedo_set_later_is_refused_by_path() -> None:
    s = Scene(sky=Sky())
    assert s.sky is not None
    s.sky.ground_albedo = 2
    with pytest.raises(SceneError, match=r"^sky.groundAlbedo: must be in \[0, 1\]"):
        s.to_dict()


def test_the_renderer_takes_the_sky_ambient_and_ground(tmp_path: Path) -> None:
    """Issue 19's fields: the renderer takes what the builder writes."""
    binary = renderer_binary()
    if binary is None:
        pytest.skip("no dusk-render binary (cargo build first)")
    s = Scene(ambient_light="sky")
    s.material("grass", kd=(0.28, 0.56, 0.24))
    s.add(plane(mat="grass", sca=100))
    s.sky = Sky(time_of_day=17.5, sun_disc=True, ground_albedo=(0.28, 0.56, 0.24))
    s.render = Render(width=16, height=16)
    path = s.write(tmp_path / "sky_lit.json")
    result = subprocess.run(
        [str(binary), "explain", str(path)], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr


def test_ranges_are_left_to_the_renderer() -> None:
    # Out of range, but well formed: written as given for the renderer to judge.
    assert Material(reflectivity=1.5).to_dict() == {"reflectivity": 1.5}
    assert Render(aa=99).to_dict() == {"aa": 99}


def test_json_text_keeps_short_values_on_one_line() -> None:
    text = dumps({"root": {"children": [{"type": "cube", "tra": [1, 2, 3]}]}})
    assert text == ('{"root": {"children": [{"type": "cube", "tra": [1, 2, 3]}]}}')
    long = {"children": [{"type": "cube", "tra": [i, i, i]} for i in range(10)]}
    lines = dumps(long).splitlines()
    assert lines[0] == "{" and lines[2] == '    {"type": "cube", "tra": [0, 0, 0]},'
    assert all(len(line) <= 88 for line in lines)
    assert json.loads(dumps(long)) == long


def test_write(tmp_path: Path) -> None:
    path = city().write(tmp_path / "city.json")
    assert json.loads(path.read_text()) == CITY_JSON


def test_the_renderer_accepts_a_built_scene(tmp_path: Path) -> None:
    """A real round trip: every field set, then `dusk-render explain`."""
    binary = renderer_binary()
    if binary is None:
        pytest.skip("no dusk-render binary (cargo build first)")
    (tmp_path / "assets").mkdir()
    for name in ("plane.obj", "train.obj"):
        (tmp_path / "assets" / name).write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scenes = {"city": city()}
    full = Scene(ambient_light=(0.2, 0.2, 0.2))
    full.material("glass", **FULL[0][1])
    full.add(
        group(
            mat="glass",
            tra=(0, 1, 0),
            rot=[("y", 90), ((1, 0, 0), 10)],
            sca=2,
            children=[
                sphere(),
                cube(sca=(1, 2, 3)),
                cylinder(rot=("x", 5)),
                plane(sca=100),
                mesh("assets/plane.obj", smooth=False, name="m"),
                keyframe(12, 13, "easeInOutQuad", rot=("z", 30), sca=(2, 2, 2)),
            ],
        )
    )
    fields = {cls: snake for cls, snake, _ in FULL}
    full.lights.append(Light(**fields[Light]))
    full.camera = Camera(**fields[Camera])
    full.render = Render(**fields[Render])
    full.sky = Sky(**fields[Sky])
    full.animation = Animation(**fields[Animation])
    scenes["full"] = full
    for name, scene in scenes.items():
        path = scene.write(tmp_path / f"{name}.json")
        result = subprocess.run(
            [str(binary), "explain", str(path)],
            capture_output=True,
            text=True,
            check=False,
        )
        assert result.returncode == 0, (name, result.stderr)
