"""Scene scripts: `dusk scene`, one-line errors, and submitting a .py."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import textwrap
from pathlib import Path
from typing import Any

import pytest
import responses

import dusk
from dusk import DuskError, cli
from dusk.scene import Scene, load_script

from .conftest import MESH_A, MESH_B, REPO, URL, job_json, posted, renderer_binary

SCRIPT = """
from dusk.scene import Scene, Camera, Light, group, cube, mesh, keyframe


def building(floors=3, width=50):
    tower = group(name="building")
    for floor in range(floors):
        tower.add(cube(mat="wall", tra=(0, 2 * floor + 1, 0), sca=(width / 2, 1, 5)))
    return tower


def scene() -> Scene:
    print("building a city")  # goes to stderr, not into the JSON
    s = Scene()
    s.material("wall", kd=(0.85, 0.8, 0.75))
    s.add(building(floors=2, width=10))
    s.add(mesh("assets/a.obj", mat="wall"))
    s.add(keyframe(12, 13, tra=(0, 0, -5), children=[mesh("assets/b.obj")]))
    s.lights.append(Light(pos=(5, 50, 5)))
    s.camera = Camera(pos=(0, 20, 100), look_at=(0, 5, 0))
    return s


if __name__ == "__main__":
    raise SystemExit("a scene script's main block must not run")
"""

EXPECTED = {
    "materials": {"wall": {"kd": [0.85, 0.8, 0.75]}},
    "root": {
        "children": [
            {
                "name": "building",
                "children": [
                    {
                        "type": "cube",
                        "mat": "wall",
                        "tra": [0, 1, 0],
                        "sca": [5.0, 1, 5],
                    },
                    {
                        "type": "cube",
                        "mat": "wall",
                        "tra": [0, 3, 0],
                        "sca": [5.0, 1, 5],
                    },
                ],
            },
            {"type": "mesh", "mesh": "assets/a.obj", "mat": "wall"},
            {
                "type": "keyframe",
                "t0": 12,
                "t1": 13,
                "tra": [0, 0, -5],
                "children": [{"type": "mesh", "mesh": "assets/b.obj"}],
            },
        ]
    },
    "lights": [{"pos": [5, 50, 5]}],
    "camera": {"pos": [0, 20, 100], "lookAt": [0, 5, 0]},
}


pytestmark = pytest.mark.usefixtures("fake_coordinator_env")


@pytest.fixture
def script(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """project/city.py with project/assets/{a,b}.obj; the cwd is elsewhere."""
    folder = tmp_path / "project"
    (folder / "assets").mkdir(parents=True)
    (folder / "assets" / "a.obj").write_bytes(MESH_A)
    (folder / "assets" / "b.obj").write_bytes(MESH_B)
    path = folder / "city.py"
    path.write_text(SCRIPT)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    return path


def write_script(folder: Path, name: str, body: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(body).lstrip())
    return path


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("dusk: error: ")
    assert "Traceback" not in err
    return lines[0].removeprefix("dusk: error: ")


def test_dusk_scene_prints_the_json(
    script: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["scene", str(script)]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out) == EXPECTED
    assert "building a city" in captured.err


def test_dusk_scene_writes_the_json_file(
    script: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = script.parent / "city.json"
    assert cli.main(["scene", str(script), "-o", str(out)]) == 0
    assert json.loads(out.read_text()) == EXPECTED
    assert capsys.readouterr().out.strip() == f"wrote {out.resolve()}"


def test_dusk_scene_needs_no_coordinator_settings(
    script: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A data folder with no client.token: an error only for commands that need one.
    monkeypatch.delenv("DUSK_TOKEN")
    monkeypatch.setenv("DUSK_DATA", str(tmp_path / "no-coordinator-yet"))
    assert cli.main(["scene", str(script), "-o", str(tmp_path / "x.json")]) == 0


def test_mesh_paths_follow_the_json_into_another_folder(
    script: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "city.json"  # one folder above the script
    assert cli.main(["scene", str(script), "-o", str(out)]) == 0
    children = json.loads(out.read_text())["root"]["children"]
    assert children[1]["mesh"] == "project/assets/a.obj"
    assert children[2]["children"][0]["mesh"] == "project/assets/b.obj"

    beside = script.parent / "out" / "city.json"  # the meshes are not in out/
    assert cli.main(["scene", str(script), "-o", str(beside)]) == 1
    message = one_error_line(capsys.readouterr().err.splitlines()[-1])
    assert message == (
        f"{script}: root.children[1].mesh: mesh 'assets/a.obj' is outside "
        f"{beside.parent}, the folder the JSON's paths are relative to; write it "
        "into the script's folder or one above it"
    )
    assert not beside.exists()


def test_a_module_level_scene_and_absolute_mesh_paths(tmp_path: Path) -> None:
    (tmp_path / "assets").mkdir()
    (tmp_path / "assets" / "a.obj").write_bytes(MESH_A)
    path = write_script(
        tmp_path,
        "ball.py",
        """
        from pathlib import Path
        from dusk.scene import Scene, mesh, sphere
        scene = Scene()
        scene.add(sphere())
        scene.add(mesh(Path(__file__).parent / "assets" / "a.obj"))
        """,
    )
    assert dusk.scenes.load_scene(path)["root"]["children"] == [
        {"type": "sphere"},
        {"type": "mesh", "mesh": "assets/a.obj"},
    ]


def test_a_script_imports_helpers_beside_it(tmp_path: Path) -> None:
    write_script(
        tmp_path,
        "towers.py",
        """
        from dusk.scene import cube
        def tower(height):
            return cube(sca=(1, height, 1), tra=(0, height, 0))
        """,
    )
    path = write_script(
        tmp_path,
        "skyline.py",
        """
        from dusk.scene import Scene
        from towers import tower
        def scene():
            s = Scene()
            s.add(tower(10))
            return s
        """,
    )
    scene = load_script(path)
    assert isinstance(scene, Scene)
    assert scene.to_dict()["root"]["children"][0]["sca"] == [1, 10, 1]


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        (
            """
            from dusk.scene import Scene, cube
            def scene():
                s = Scene()
                s.add(cub())
                return s
            """,
            "line 4: NameError: name 'cub' is not defined",
        ),
        (
            """
            from dusk.scene import Scene, Sky
            def scene():
                s = Scene()
                s.sky = Sky(timeofday=17)
                return s
            """,
            (
                "line 4: TypeError: Sky(): unknown field 'timeofday'; "
                "did you mean 'timeOfDay'?"
            ),
        ),
        (
            """
            from dusk.scene import Scene, cube
            def scene():
                return Scene(root=cube(tra=(1, 2)))
            """,
            r"line 3: Node.tra: expected [x, y, z], got (1, 2)",
        ),
        ("def scene(:\n    pass\n", "line 1: SyntaxError: invalid syntax"),
        (
            """
            from dusk.scene import Scene, cube
            scene = Scene()
            scene.add(cube(mat="glas"))
            """,
            "root.children[0].mat: unknown material 'glas'",
        ),
        ("x = 1\n", "defines no scene"),
        (
            "def scene():\n    return 42\n",
            "scene() returned int, not a dusk.scene.Scene",
        ),
        ("import sys\nsys.exit(3)\n", "line 2: the script called sys.exit(3)"),
    ],
    ids=[
        "name",
        "field",
        "shape",
        "syntax",
        "material",
        "none",
        "not a scene",
        "exit",
    ],
)
def test_a_script_error_is_one_line_naming_the_script(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str, expected: str
) -> None:
    path = write_script(tmp_path, "broken.py", body)
    assert cli.main(["scene", str(path)]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    message = one_error_line(captured.err)
    assert message.startswith(f"{path}: {expected}"), message


def test_a_missing_script(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "nope.py"
    assert cli.main(["scene", str(path)]) == 1
    assert one_error_line(capsys.readouterr().err) == f"{path}: no such scene script"


def test_a_script_error_in_the_api_keeps_its_cause(tmp_path: Path) -> None:
    path = write_script(tmp_path, "zero.py", "def scene():\n    return 1 / 0\n")
    with pytest.raises(DuskError) as caught:
        load_script(path)
    assert caught.value.code == "bad_scene"
    assert str(caught.value) == f"{path}: line 2: ZeroDivisionError: division by zero"
    assert isinstance(caught.value.__cause__, ZeroDivisionError)


def sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def test_submit_a_script_uploads_its_meshes_from_its_folder(
    script: Path, client: dusk.Client, mock: responses.RequestsMock
) -> None:
    mock.head(f"{URL}/v1/assets/{sha(MESH_A)}", status=404)
    mock.put(f"{URL}/v1/assets/{sha(MESH_A)}", status=201, json={})
    mock.head(f"{URL}/v1/assets/{sha(MESH_B)}", status=200)
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(9, state="queued"))

    job = client.submit(script, frames="0-2")

    assert job.id == 9
    put = [c for c in mock.calls if c.request.method == "PUT"]
    assert len(put) == 1 and str(put[0].request.url).endswith(sha(MESH_A))
    body = posted(mock.calls[-1])
    assert body["scene"] == EXPECTED
    assert body["assets"] == {"assets/a.obj": sha(MESH_A), "assets/b.obj": sha(MESH_B)}
    assert body["name"] == "city"


def test_submit_a_scene_object(
    client: dusk.Client, mock: responses.RequestsMock, script: Path
) -> None:
    mock.head(f"{URL}/v1/assets/{sha(MESH_A)}", status=200)
    mock.head(f"{URL}/v1/assets/{sha(MESH_B)}", status=200)
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(3, state="queued"))
    client.submit(load_script(script), base_dir=script.parent)
    assert posted(mock.calls[-1])["scene"] == EXPECTED


def test_dusk_submit_takes_a_script(
    script: Path, mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.head(f"{URL}/v1/assets/{sha(MESH_A)}", status=200)
    mock.head(f"{URL}/v1/assets/{sha(MESH_B)}", status=200)
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(12, state="queued"))
    assert cli.main(["submit", str(script), "--tile", "64"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "12"
    body = posted(mock.calls[-1])
    assert (body["name"], body["scene"]) == ("city", EXPECTED)


def test_dusk_submit_of_a_broken_script_sends_nothing(
    tmp_path: Path, mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_script(tmp_path, "bad.py", "def scene():\n    raise KeyError('x')\n")
    assert cli.main(["submit", str(path)]) == 1
    assert one_error_line(capsys.readouterr().err) == f"{path}: line 2: KeyError: 'x'"
    assert len(mock.calls) == 0


def test_the_readme_example_script_runs(tmp_path: Path) -> None:
    readme = Path(__file__).resolve().parents[1] / "README.md"
    blocks = re.findall(r"```python\n(# city\.py.*?)```", readme.read_text(), re.DOTALL)
    assert len(blocks) == 1
    (tmp_path / "assets").mkdir()
    (tmp_path / "assets" / "train.obj").write_bytes(MESH_A)
    path = tmp_path / "city.py"
    path.write_text(blocks[0])
    scene = dusk.scenes.load_scene(path)
    assert scene["animation"]["numFrames"] == 510
    out = tmp_path / "city.json"
    assert cli.main(["scene", str(path), "-o", str(out)]) == 0
    binary = renderer_binary()
    if binary is not None:
        result = subprocess.run(
            [str(binary), "explain", str(out)],
            capture_output=True,
            text=True,
            check=False,
        )
        assert result.returncode == 0, result.stderr


# ------------------------------------------------------------ parameters

LOOKS = """
from dusk.scene import Scene, sphere


def scene(look: str = "day", size: str = "1", *, shiny: str = "no") -> Scene:
    if look not in ("day", "dusk"):
        raise ValueError(f"look must be 'day' or 'dusk', got {look!r}")
    s = Scene()
    s.material("m", kd=(0.5, 0.5, 0.5) if look == "day" else (0.1, 0.1, 0.1))
    s.add(sphere(mat="m", sca=float(size), name=f"{look}-{shiny}"))
    return s
"""


@pytest.fixture
def looks(tmp_path: Path) -> Path:
    return write_script(tmp_path, "looks.py", LOOKS)


def test_params_reach_scene_as_keyword_arguments(looks: Path) -> None:
    default = dusk.scenes.load_scene(looks)
    assert default["root"]["children"] == [
        {"name": "day-no", "type": "sphere", "mat": "m", "sca": 1.0}
    ]
    dusk_look = dusk.scenes.load_scene(
        looks, {"look": "dusk", "size": "2.5", "shiny": "yes"}
    )
    assert dusk_look["materials"]["m"]["kd"] == [0.1, 0.1, 0.1]
    assert dusk_look["root"]["children"][0]["name"] == "dusk-yes"
    assert dusk_look["root"]["children"][0]["sca"] == 2.5
    # The API takes values of any type.
    assert load_script(looks, {"size": 3}).to_dict()["root"]["children"][0]["sca"] == 3


def test_dusk_scene_takes_repeated_params(
    looks: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["scene", str(looks), "--param", "look=dusk", "--param", "shiny=a=b"]
    assert cli.main(argv) == 0
    node = json.loads(capsys.readouterr().out)["root"]["children"][0]
    assert node["name"] == "dusk-a=b"  # the value is all after the first =
    out = looks.parent / "out.json"
    assert cli.main(["scene", str(looks), "--param=look=dusk", "-o", str(out)]) == 0
    assert json.loads(out.read_text())["root"]["children"][0]["name"] == "dusk-no"
    capsys.readouterr()
    assert cli.main(["scene", str(looks), "--param", "shiny="]) == 0  # empty is a value
    node = json.loads(capsys.readouterr().out)["root"]["children"][0]
    assert node["name"] == "day-"


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (
            ["--param", "lok=dusk"],
            "{script}: unknown parameter 'lok' for scene(); did you mean 'look'? "
            "(it takes 'look', 'size', 'shiny')",
        ),
        (
            ["--param", "colour=red"],
            "{script}: unknown parameter 'colour' for scene() "
            "(it takes 'look', 'size', 'shiny')",
        ),
        (
            ["--param", "look"],
            "--param 'look': expected NAME=VALUE, e.g. --param look=seed",
        ),
        (
            ["--param", "=dusk"],
            "--param '=dusk': NAME must be a Python identifier (a parameter of "
            "the script's scene()), got ''",
        ),
        (
            ["--param", "two words=x"],
            "--param 'two words=x': NAME must be a Python identifier (a "
            "parameter of the script's scene()), got 'two words'",
        ),
        (
            ["--param", "look=day", "--param", "look=dusk"],
            "--param look given twice ('day' and 'dusk')",
        ),
        (
            ["--param", "look=night"],
            "{script}: line 6: ValueError: look must be 'day' or 'dusk', got 'night'",
        ),
    ],
    ids=[
        "unknown",
        "unknown-no-hint",
        "no-equals",
        "no-name",
        "bad-name",
        "twice",
        "refused",
    ],
)
def test_bad_params_are_one_line_naming_them(
    looks: Path,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    expected: str,
) -> None:
    assert cli.main(["scene", str(looks), *argv]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert one_error_line(captured.err) == expected.format(script=looks)


def test_a_param_for_a_scene_that_takes_none(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_script(
        tmp_path,
        "plain.py",
        "from dusk.scene import Scene\ndef scene():\n    return Scene()\n",
    )
    assert cli.main(["scene", str(path), "--param", "look=seed"]) == 1
    assert one_error_line(capsys.readouterr().err) == (
        f"{path}: unknown parameter 'look' for scene() (it takes none)"
    )


def test_a_param_for_a_module_level_scene(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_script(
        tmp_path, "fixed.py", "from dusk.scene import Scene\nscene = Scene()\n"
    )
    assert cli.main(["scene", str(path), "--param", "look=seed"]) == 1
    assert one_error_line(capsys.readouterr().err) == (
        f"{path}: parameter 'look' given, but its `scene` is a Scene, not a "
        "function, so it takes no parameters; to take some, define "
        "`def scene(name: str = ...) -> Scene`"
    )
    # Without parameters it still loads.
    assert cli.main(["scene", str(path)]) == 0


def test_a_required_param_left_out(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_script(
        tmp_path,
        "needs.py",
        "from dusk.scene import Scene\ndef scene(look):\n    return Scene()\n",
    )
    assert cli.main(["scene", str(path)]) == 1
    assert one_error_line(capsys.readouterr().err) == (
        f"{path}: scene() needs parameter 'look': give it with --param look=VALUE"
    )
    assert cli.main(["scene", str(path), "--param", "look=x"]) == 0


def test_kwargs_take_any_param(tmp_path: Path) -> None:
    path = write_script(
        tmp_path,
        "any.py",
        """
        from dusk.scene import Scene, sphere
        def scene(**params):
            s = Scene()
            for name in sorted(params):
                s.add(sphere(name=f"{name}={params[name]}"))
            return s
        """,
    )
    children = dusk.scenes.load_scene(path, {"b": "2", "a": "1"})["root"]["children"]
    assert [c["name"] for c in children] == ["a=1", "b=2"]


def test_params_for_a_json_scene_are_refused(
    scene_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["scene", str(scene_file), "--param", "look=seed"]) == 1
    assert one_error_line(capsys.readouterr().err) == (
        f"{scene_file}: parameter 'look' given, but parameters are for scene "
        "scripts (.py), not JSON scenes"
    )


def test_dusk_submit_passes_params_to_the_script(
    looks: Path, mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    mock.post(f"{URL}/v1/jobs", status=201, json=job_json(21, state="queued"))
    argv = ["submit", str(looks), "--param", "look=dusk", "--param", "size=4"]
    assert cli.main(argv) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "21"
    body = posted(mock.calls[-1])
    assert body["name"] == "looks"
    assert body["scene"]["root"]["children"][0] == {
        "name": "dusk-no",
        "type": "sphere",
        "mat": "m",
        "sca": 4.0,
    }


def test_dusk_submit_with_a_bad_param_sends_nothing(
    looks: Path, mock: responses.RequestsMock, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["submit", str(looks), "--param", "lok=dusk"]) == 1
    assert one_error_line(capsys.readouterr().err).startswith(
        f"{looks}: unknown parameter 'lok' for scene()"
    )
    assert cli.main(["submit", str(looks), "--param", "look"]) == 1
    assert one_error_line(capsys.readouterr().err).startswith("--param 'look'")
    assert len(mock.calls) == 0


def test_submit_params_only_for_scripts(
    client: dusk.Client, mock: responses.RequestsMock, scene_file: Path
) -> None:
    scenes: list[Path | dict[str, Any] | Scene] = [scene_file, {"root": {}}, Scene()]
    for scene in scenes:
        with pytest.raises(DuskError) as caught:
            client.submit(scene, params={"look": "seed"})
        assert caught.value.code == "bad_param"
    assert len(mock.calls) == 0


def test_the_cityscapes_looks() -> None:
    """scenes/cityscape.py: the seed look is the scene from before the looks
    (make scenes-check compares the bytes); the physical look differs from
    it only where issue 19 says."""
    path = REPO / "scenes" / "cityscape.py"
    if not path.is_file():
        pytest.skip("no scenes/cityscape.py in this checkout")
    seed = dusk.scenes.load_scene(path, {"look": "seed"})
    physical = dusk.scenes.load_scene(path)  # the default look
    assert physical == dusk.scenes.load_scene(path, {"look": "physical"})
    assert seed["ambientLight"] == [0.3, 0.3, 0.3]
    assert physical["ambientLight"] == "sky"
    assert physical["sky"] == {
        **seed["sky"],
        "sunDisc": True,
        "groundAlbedo": seed["materials"]["grass"]["kd"],
    }
    changed = {"road", "water", "canalBed"}
    assert set(physical["materials"]) == set(seed["materials"]) | {"canalBed"}
    for name in set(seed["materials"]) - changed:
        assert physical["materials"][name] == seed["materials"][name], name
    assert physical["materials"]["water"]["transparency"] == 1.0
    assert physical["materials"]["water"]["reflectivity"] == 0
    # One node more, the canal bed, under the water's footprint, its top
    # above the ground (y = 0) and below the wave troughs (y >= 0.07).
    seed_nodes = seed["root"]["children"]
    nodes = physical["root"]["children"]
    assert nodes[: len(seed_nodes)] == seed_nodes and len(nodes) == len(seed_nodes) + 1
    bed = nodes[-1]
    water = next(n for n in nodes if n.get("name") == "mesh_water")
    assert (bed["type"], bed["mat"]) == ("cube", "canalBed")
    assert [bed["tra"][0], bed["tra"][2]] == [water["tra"][0], water["tra"][2]]
    assert [bed["sca"][0], bed["sca"][2]] == [water["sca"][0], water["sca"][2]]
    bottom, top = bed["tra"][1] - bed["sca"][1], bed["tra"][1] + bed["sca"][1]
    assert bottom < 0 < top <= 0.05  # no face of it in the ground's plane
    assert top < water["tra"][1] - 0.021 * water["sca"][1]  # the troughs
    for key in set(seed) - {"materials", "root", "ambientLight", "sky"}:
        assert physical[key] == seed[key], key
    with pytest.raises(DuskError, match="unknown look 'Seed'"):
        load_script(path, {"look": "Seed"})
