"""Finding a scene's meshes, hashing them, uploading only what is missing."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
import responses

from dusk import DuskError, find_assets, mesh_paths
from dusk.assets import upload_missing
from dusk.http import Transport

from .conftest import MESH_A, MESH_B, URL, scene_with_meshes

REPO = Path(__file__).resolve().parents[2]


def sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def test_mesh_paths_walks_every_child_and_keyframe() -> None:
    assert mesh_paths(scene_with_meshes()) == {
        "assets/a.obj": [
            "root.children[1].children[0].mesh",
            "root.children[2].children[0].mesh",
        ],
        "assets/b.obj": ["root.children[1].children[1].mesh"],
    }


def test_mesh_paths_of_a_scene_without_meshes() -> None:
    assert mesh_paths({"root": {"children": [{"type": "sphere"}]}}) == {}
    assert mesh_paths({}) == {}


def test_hashes_relative_to_the_scene_folder_not_the_cwd(
    scene_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assets = find_assets(scene_with_meshes(), scene_file.parent)
    assert [(a.path, a.sha256, a.size) for a in assets] == [
        ("assets/a.obj", sha(MESH_A), len(MESH_A)),
        ("assets/b.obj", sha(MESH_B), len(MESH_B)),
    ]
    assert assets[0].file == (scene_file.parent / "assets" / "a.obj").resolve()


def test_missing_mesh_names_the_node_and_the_file(scene_file: Path) -> None:
    (scene_file.parent / "assets" / "b.obj").unlink()
    with pytest.raises(DuskError) as caught:
        find_assets(scene_with_meshes(), scene_file.parent)
    message = str(caught.value)
    assert "root.children[1].children[1].mesh" in message
    assert "'assets/b.obj' not found" in message
    assert str(scene_file.parent.resolve() / "assets" / "b.obj") in message
    assert caught.value.code == "missing_asset"


@pytest.mark.parametrize(
    ("mesh", "why"),
    [
        ("/etc/passwd", "is absolute"),
        ("../secret.obj", "`..` is not allowed"),
        ("", "is empty"),
    ],
)
def test_paths_the_renderer_refuses_are_refused(
    tmp_path: Path, mesh: str, why: str
) -> None:
    scene = {"root": {"children": [{"type": "mesh", "mesh": mesh}]}}
    with pytest.raises(DuskError, match=why):
        find_assets(scene, tmp_path)


def test_symlink_leading_outside_is_refused(tmp_path: Path) -> None:
    outside = tmp_path / "outside.obj"
    outside.write_bytes(MESH_A)
    folder = tmp_path / "scene"
    folder.mkdir()
    (folder / "link.obj").symlink_to(outside)
    scene = {"root": {"children": [{"type": "mesh", "mesh": "link.obj"}]}}
    with pytest.raises(DuskError, match="resolves outside the scene's folder"):
        find_assets(scene, folder)


def test_scene_dict_with_meshes_needs_a_folder() -> None:
    with pytest.raises(DuskError, match="pass base_dir"):
        find_assets(scene_with_meshes(), None)


def test_the_sample_phong_scene() -> None:
    scene_path = REPO / "scenes" / "phong.json"
    if not scene_path.exists():
        pytest.skip("no scenes/phong.json in this checkout")
    import json

    assets = find_assets(json.loads(scene_path.read_text()), scene_path.parent)
    assert [a.path for a in assets] == ["assets/torus_lowpoly.obj", "assets/waves.obj"]
    torus = (REPO / "scenes" / "assets" / "torus_lowpoly.obj").read_bytes()
    assert assets[0].sha256 == sha(torus)
    assert len(assets[0].nodes) == 2


def test_upload_only_what_the_coordinator_lacks(
    scene_file: Path, mock: responses.RequestsMock
) -> None:
    mock.head(f"{URL}/v1/assets/{sha(MESH_A)}", status=200)
    mock.head(f"{URL}/v1/assets/{sha(MESH_B)}", status=404)
    received: list[bytes] = []

    def put(request):  # type: ignore[no-untyped-def]
        body = request.body
        received.append(body if isinstance(body, bytes) else body.read())
        return 201, {}, f'{{"sha256": "{sha(MESH_B)}", "bytes": {len(MESH_B)}}}'

    mock.add_callback(responses.PUT, f"{URL}/v1/assets/{sha(MESH_B)}", callback=put)
    transport = Transport(URL, "t", backoff=0)
    uploaded = upload_missing(
        transport, find_assets(scene_with_meshes(), scene_file.parent)
    )
    assert [a.path for a in uploaded] == ["assets/b.obj"]
    assert received == [MESH_B]
    assert [
        (c.request.method, str(c.request.url).rsplit("/", 1)[1]) for c in mock.calls
    ] == [
        ("HEAD", sha(MESH_A)),
        ("HEAD", sha(MESH_B)),
        ("PUT", sha(MESH_B)),
    ]
    assert mock.calls[2].request.headers["Content-Type"] == "application/octet-stream"


def test_an_upload_the_coordinator_refuses(
    scene_file: Path, mock: responses.RequestsMock
) -> None:
    for data in (MESH_A, MESH_B):
        mock.head(f"{URL}/v1/assets/{sha(data)}", status=404)
    mock.put(
        f"{URL}/v1/assets/{sha(MESH_A)}",
        status=400,
        json={
            "error": {
                "code": "bad_asset",
                "message": "body hashes to 00ff, not its name",
            }
        },
    )
    with pytest.raises(DuskError) as caught:
        upload_missing(
            Transport(URL, "t", backoff=0),
            find_assets(scene_with_meshes(), scene_file.parent),
        )
    assert (caught.value.status, caught.value.code) == (400, "bad_asset")
