"""The cityscape meshes written by scenes/tools/cityscape_assets.py: the
committed files are what the script writes, and each is a well-formed mesh of
the shape and size the scene expects (a small OBJ parser of our own, so that
the test does not trust the generator's code)."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ASSETS = ROOT / "scenes" / "assets"
SCRIPT = ROOT / "scenes" / "tools" / "cityscape_assets.py"
FILES = ["plane.obj", "train.obj", "train_glass.obj", "water.obj"]

Vec = tuple[float, float, float]


@dataclass
class Obj:
    positions: list[Vec] = field(default_factory=list)
    normals: list[Vec] = field(default_factory=list)
    # Per object: triangles as ((v, vn), (v, vn), (v, vn)), 0-based indices.
    objects: dict[str, list[tuple[tuple[int, int], ...]]] = field(default_factory=dict)

    def triangles(self, prefix: str = "") -> list[tuple[tuple[int, int], ...]]:
        return [
            t
            for name, ts in self.objects.items()
            if name.startswith(prefix)
            for t in ts
        ]

    def points(self, prefix: str = "") -> list[Vec]:
        return [self.positions[v] for t in self.triangles(prefix) for v, _ in t]


def vec(words: list[str]) -> Vec:
    x, y, z = (float(w) for w in words)
    return (x, y, z)


def parse(path: Path) -> Obj:
    """v, vn, o and f lines (polygons split into fans, as tobj does); every
    face corner must be `v//vn`."""
    obj = Obj()
    current = obj.objects.setdefault("", [])
    for number, line in enumerate(path.read_text().splitlines(), 1):
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        if words[0] == "v":
            obj.positions.append(vec(words[1:]))
        elif words[0] == "vn":
            obj.normals.append(vec(words[1:]))
        elif words[0] == "o":
            current = obj.objects.setdefault(words[1], [])
        elif words[0] == "f":
            corners = []
            for w in words[1:]:
                v, vt, vn = w.split("/")
                assert vt == "" and vn, f"{path.name}:{number}: corner {w} is not v//vn"
                corners.append((int(v) - 1, int(vn) - 1))
            assert len(corners) >= 3, f"{path.name}:{number}: face with < 3 corners"
            for k in range(1, len(corners) - 1):
                current.append((corners[0], corners[k], corners[k + 1]))
        else:
            raise AssertionError(f"{path.name}:{number}: unexpected line {line!r}")
    return obj


@pytest.fixture(scope="module")
def meshes() -> dict[str, Obj]:
    return {name: parse(ASSETS / name) for name in FILES}


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def length(a: Vec) -> float:
    return math.sqrt(dot(a, a))


def degrees_between(a: Vec, b: Vec) -> float:
    return math.degrees(math.atan2(length(cross(a, b)), dot(a, b)))


def face_normal(obj: Obj, t: tuple[tuple[int, int], ...]) -> Vec:
    a, b, c = (obj.positions[v] for v, _ in t)
    return cross(sub(b, a), sub(c, a))


def bounds(points: list[Vec]) -> tuple[Vec, Vec]:
    xs, ys, zs = zip(*points)
    return (min(xs), min(ys), min(zs)), (max(xs), max(ys), max(zs))


def test_committed_files_are_what_the_script_writes() -> None:
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr


def test_check_names_a_stale_file(tmp_path: Path) -> None:
    """--check fails, naming the file, when a committed file differs."""
    tools = tmp_path / "tools"
    tools.mkdir()
    for source in (SCRIPT, SCRIPT.with_name("generated.py")):
        (tools / source.name).write_text(source.read_text())
    script = tools / SCRIPT.name
    subprocess.run([sys.executable, str(script)], check=True)
    (tmp_path / "assets" / "train_glass.obj").write_text("# edited by hand\n")
    run = subprocess.run(
        [sys.executable, str(script), "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 1
    assert run.stderr.strip().endswith(": assets/train_glass.obj"), run.stderr


@pytest.mark.parametrize("name", FILES)
def test_well_formed(meshes: dict[str, Obj], name: str) -> None:
    obj = meshes[name]
    triangles = obj.triangles()
    assert triangles
    assert (ASSETS / name).stat().st_size < 2_000_000
    for t in triangles:
        for v, vn in t:
            assert 0 <= v < len(obj.positions) and 0 <= vn < len(obj.normals), t
        # Zero-area triangles would be dropped by the renderer with a warning.
        assert length(face_normal(obj, t)) > 1e-9, t
    for n in obj.normals:
        assert abs(length(n) - 1) < 1e-5, n
    # Each vertex normal leans to the side its triangle faces (winding and
    # normals agree), and smoothing never crosses a hard edge: a normal
    # averaged over a right-angled edge would lean 45 degrees off its face.
    worst = max(
        degrees_between(face_normal(obj, t), obj.normals[vn])
        for t in triangles
        for _, vn in t
    )
    assert worst < 41, f"a vertex normal is {worst:.1f} degrees off its face"


def test_plane(meshes: dict[str, Obj]) -> None:
    obj = meshes["plane.obj"]
    assert sorted(obj.positions) == [(-1, 0, -1), (-1, 0, 1), (1, 0, -1), (1, 0, 1)]
    assert len(obj.triangles()) == 2
    for t in obj.triangles():
        n = face_normal(obj, t)
        assert n[1] > 0 and n[0] == n[2] == 0  # counter-clockwise seen from above
        assert all(obj.normals[vn] == (0, 1, 0) for _, vn in t)


def key(p: Vec) -> Vec:
    return (round(p[0], 6), round(p[1], 6), round(p[2], 6))


@pytest.mark.parametrize("name", ["train.obj", "train_glass.obj"])
def test_closed_and_outward(meshes: dict[str, Obj], name: str) -> None:
    """Every edge is met by as many triangles one way as the other (closed,
    consistently wound), and each connected part has positive volume
    (wound outward), so refraction knows inside from outside."""
    obj = meshes[name]
    triangles = [tuple(key(obj.positions[v]) for v, _ in t) for t in obj.triangles()]
    edges: dict[tuple[Vec, Vec], int] = {}
    for t in triangles:
        for k in range(3):
            edge = (t[k], t[(k + 1) % 3])
            edges[edge] = edges.get(edge, 0) + 1
    unmatched = [e for e, n in edges.items() if edges.get((e[1], e[0]), 0) != n]
    assert (
        not unmatched
    ), f"{len(unmatched)} open or inconsistently wound edges, e.g. {unmatched[0]}"

    parent: dict[Vec, Vec] = {}

    def find(p: Vec) -> Vec:
        while parent.setdefault(p, p) != p:
            parent[p] = parent[parent[p]]
            p = parent[p]
        return p

    for a, b, c in triangles:
        parent[find(b)] = find(a)
        parent[find(c)] = find(a)
    volume: dict[Vec, float] = {}
    for a, b, c in triangles:
        root = find(a)
        volume[root] = volume.get(root, 0.0) + dot(a, cross(b, c)) / 6
    assert min(volume.values()) > 0, "a part is wound inside out"


def test_train_dimensions(meshes: dict[str, Obj]) -> None:
    obj = meshes["train.obj"]
    carriages = sorted(name for name in obj.objects if name.startswith("carriage"))
    assert len(carriages) == 3
    fronts = []
    for name in carriages:
        lo, hi = bounds(obj.points(name))
        # At the scene's sca 5: 20 to 25 long, ~3.5 wide, ~4 tall.
        assert 4.0 <= hi[2] - lo[2] <= 5.0, (name, lo, hi)
        assert abs(hi[0] - lo[0] - 0.7) < 0.05 and abs(lo[0] + hi[0]) < 1e-6, (
            name,
            lo,
            hi,
        )
        assert 0.75 <= hi[1] <= 0.85, (name, hi)
        fronts.append((lo[2], hi[2]))
    # In a row along z, with gaps between them.
    fronts.sort()
    for (_, back), (front, _) in itertools.pairwise(fronts):
        assert 0.05 <= front - back <= 0.3
    lo, hi = bounds(obj.points())
    assert lo[1] == 0.0, "the wheels rest on y = 0"
    assert abs(hi[0] - lo[0] - 0.7) < 0.05 and 0.75 <= hi[1] <= 0.85
    assert 12.5 <= hi[2] - lo[2] <= 15.5 and abs(lo[2] + hi[2]) < 1e-6
    # The nose is at -z: the leading carriage narrows toward its front.
    near_front = [p for p in obj.points("carriage") if p[2] < lo[2] + 0.3]
    assert max(abs(p[0]) for p in near_front) < 0.3
    assert max(p[1] for p in near_front) < 0.6


def closest_on_triangle(p: Vec, a: Vec, b: Vec, c: Vec) -> Vec:
    """Ericson, Real-Time Collision Detection, 5.1.5."""
    ab, ac, ap = sub(b, a), sub(c, a), sub(p, a)
    d1, d2 = dot(ab, ap), dot(ac, ap)
    if d1 <= 0 and d2 <= 0:
        return a
    bp = sub(p, b)
    d3, d4 = dot(ab, bp), dot(ac, bp)
    if d3 >= 0 and d4 <= d3:
        return b
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        v = d1 / (d1 - d3)
        return (a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2])
    cp = sub(p, c)
    d5, d6 = dot(ab, cp), dot(ac, cp)
    if d6 >= 0 and d5 <= d6:
        return c
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        w = d2 / (d2 - d6)
        return (a[0] + w * ac[0], a[1] + w * ac[1], a[2] + w * ac[2])
    va = d3 * d6 - d5 * d4
    if va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (
            b[0] + w * (c[0] - b[0]),
            b[1] + w * (c[1] - b[1]),
            b[2] + w * (c[2] - b[2]),
        )
    denom = 1 / (va + vb + vc)
    v, w = vb * denom, vc * denom
    return (
        a[0] + ab[0] * v + ac[0] * w,
        a[1] + ab[1] * v + ac[1] * w,
        a[2] + ab[2] * v + ac[2] * w,
    )


def test_glass_sits_just_outside_the_body(meshes: dict[str, Obj]) -> None:
    """Every glass vertex is outside the carriage bodies, within 0.05 of
    their surface, so the panels follow the body wherever it is placed."""
    body, glass = meshes["train.obj"], meshes["train_glass.obj"]
    lo, hi = bounds(body.points("carriage"))
    glo, ghi = bounds(glass.points())
    for i in range(3):
        assert lo[i] - 0.05 <= glo[i] and ghi[i] <= hi[i] + 0.05, (glo, ghi, lo, hi)

    # A grid of cells, each listing the triangles that come within `reach` of it.
    cell, reach = 0.1, 0.05
    grid: dict[tuple[int, int, int], list[tuple[Vec, Vec, Vec]]] = {}
    for t in body.triangles("carriage"):
        a, b, c = (body.positions[v] for v, _ in t)
        tlo, thi = bounds([a, b, c])
        lo_cell = [math.floor((tlo[i] - reach) / cell) for i in range(3)]
        hi_cell = [math.floor((thi[i] + reach) / cell) for i in range(3)]
        for x in range(lo_cell[0], hi_cell[0] + 1):
            for y in range(lo_cell[1], hi_cell[1] + 1):
                for z in range(lo_cell[2], hi_cell[2] + 1):
                    grid.setdefault((x, y, z), []).append((a, b, c))
    for p in set(glass.points()):
        best, side = math.inf, 0.0
        here = (
            math.floor(p[0] / cell),
            math.floor(p[1] / cell),
            math.floor(p[2] / cell),
        )
        for a, b, c in grid.get(here, []):
            q = closest_on_triangle(p, a, b, c)
            d = length(sub(p, q))
            if d < best:
                best, side = d, dot(sub(p, q), cross(sub(b, a), sub(c, a)))
        assert 0.001 <= best <= reach, f"glass vertex {p} is {best:.4f} from the body"
        assert side > 0, f"glass vertex {p} is inside the body"


def test_water_normals_are_the_surface_normals(meshes: dict[str, Obj]) -> None:
    """The vertex normals agree with central differences of the grid's
    heights, and the waves tilt the surface enough to show."""
    obj = meshes["water.obj"]
    height = {(round(x, 6), round(z, 6)): y for x, y, z in obj.positions}
    xs = sorted({x for x, _ in height})
    n = len(xs) - 1
    assert n >= 100 and xs[0] == -1 and xs[-1] == 1
    assert len(obj.positions) == (n + 1) ** 2
    h = 2 / n
    normal_of = {}
    for t in obj.triangles():
        for v, vn in t:
            normal_of[v] = obj.normals[vn]

    def at(i: int, j: int) -> float:
        return height[(round(-1 + i * h, 6), round(-1 + j * h, 6))]

    worst, tilts = 0.0, []
    for v, (x, y, z) in enumerate(obj.positions):
        i, j = round((x + 1) / h), round((z + 1) / h)
        tilts.append(degrees_between(normal_of[v], (0, 1, 0)))
        if not (0 < i < n and 0 < j < n):
            continue
        dx = (at(i + 1, j) - at(i - 1, j)) / (2 * h)
        dz = (at(i, j + 1) - at(i, j - 1)) / (2 * h)
        worst = max(worst, degrees_between(normal_of[v], (-dx, 1, -dz)))
    assert worst < 3, f"a normal is {worst:.2f} degrees off the surface's"
    tilts.sort()
    assert 4 < tilts[len(tilts) // 2] and tilts[-1] < 40, (
        tilts[len(tilts) // 2],
        tilts[-1],
    )
    lo, hi = bounds(obj.positions)
    assert 0.004 <= max(-lo[1], hi[1]) <= 0.04
