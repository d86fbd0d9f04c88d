"""dusk's triangle-mesh ray casting agrees with Embree's robust mode, ray
for ray, on a mesh and rays written by the renderer's raycast benchmark.

A smaller mesh than the benchmark's (about 100,000 triangles) so that the
test stays quick; `make bench-embree` runs the full 1M-triangle comparison.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "renderer" / "benches"))

import embree_compare  # noqa: E402


@pytest.fixture(scope="module")
def raycast_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("raycast")
    subprocess.run(
        [
            # The test profile and the whole workspace's features share the
            # unit tests' build: no second, LTO build, and no rebuild of the
            # dependencies for the renderer's features alone (90 s).
            "cargo",
            "bench",
            "--quiet",
            "--profile",
            "test",
            "--workspace",
            "--bench",
            "raycast",
            "--",
            "--triangles",
            "100000",
            "--side",
            "320",
            "--runs",
            "1",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return out


@pytest.mark.parametrize("ray_set", ["primary", "incoherent"])
def test_hits_agree_with_embree(raycast_data: Path, ray_set: str) -> None:
    positions, triangles = embree_compare.load_mesh(raycast_data)
    scene = embree_compare.embree_scene(positions, triangles)
    origins, dirs = embree_compare.load(raycast_data, ray_set)
    embree = embree_compare.embree_cast(scene, origins, dirs)
    import numpy as np

    dusk = np.fromfile(raycast_data / f"{ray_set}_dusk.f32", dtype="<f4").reshape(-1, 4)
    a = embree_compare.compare(dusk, embree, origins, dirs)
    assert a.rays == len(origins) and a.hits_embree > a.rays // 5, a
    assert a.distance_over_tolerance == 0, a
    assert a.disagreements_off_edge == 0, a
    assert a.leaks == 0, a
    # Disagreements at all are rare: a float step or two from a silhouette.
    assert a.disagreements <= a.rays // 10_000, a


def test_compare_detects_a_leak(raycast_data: Path) -> None:
    """The check itself can fail: a dusk answer that skips a surface is caught."""
    import numpy as np

    positions, triangles = embree_compare.load_mesh(raycast_data)
    scene = embree_compare.embree_scene(positions, triangles)
    origins, dirs = embree_compare.load(raycast_data, "primary")
    embree = embree_compare.embree_cast(scene, origins, dirs)
    dusk = (
        np.fromfile(raycast_data / "primary_dusk.f32", dtype="<f4")
        .reshape(-1, 4)
        .copy()
    )
    hit = np.where(dusk[:, 1].view(np.int32) >= 0)[0][:10]
    dusk[hit, 1] = np.array([-1] * len(hit), dtype=np.int32).view(np.float32)
    a = embree_compare.compare(dusk, embree, origins, dirs)
    assert a.leaks >= 1 and a.disagreements == len(hit)
