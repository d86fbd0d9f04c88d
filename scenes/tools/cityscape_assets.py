#!/usr/bin/env python3
"""Writes the meshes of the seed's sunset cityscape (report sections 9 and 10)
into scenes/assets/: the ground plane, the train and its glass, and a wave
surface for the water.

Run from anywhere: `python3 scenes/tools/cityscape_assets.py`. The outputs are
committed; `--check` regenerates them in memory and exits 1 naming every
committed file that differs (the contract of generated.py).

Model units. `plane.obj` is the square [-1, 1]² at y = 0 (the renderer's
half-size-1 convention: the seed's `sca: 10000` gives a 20 km ground).
`train.obj` is three carriages in a row along z, the leading one (with the
nose) at -z, the direction of travel; at the seed's `sca: 5` a carriage is
about 22 x 3.5 x 4 scene units. `train_glass.obj` is its window band and
windscreen, in the same frame. `water.obj` is a grid over x, z in [-1, 1]
with small sine waves, to be scaled by ~100.

Every file gives a vertex normal (`vn`) for every vertex, so a mesh node with
`"smooth": true` interpolates them: the train's are averaged only across
edges where faces meet at less than CREASE_DEGREES (hard edges keep separate
vertices), the water's are the wave's analytic normals.
"""

from __future__ import annotations

import itertools
import math
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from generated import write_or_check

ASSETS = Path(__file__).resolve().parent.parent / "assets"
SCRIPT = "scenes/tools/cityscape_assets.py"

Vec = tuple[float, float, float]
Triangle = tuple[Vec, Vec, Vec]

# Faces meeting at more than this angle keep a hard edge.
CREASE_DEGREES = 40.0

# The train's cross-section (model units; x across, y up, z along the track).
HALF_WIDTH = 0.35  # body half-width: 3.5 scene units wide at sca 5
ROOF = 0.80  # top of the roof
FLOOR = 0.16  # underside of the body; bogies and underframe below
ROOF_RADIUS = 0.17  # rounded roof edges
SILL_RADIUS = 0.04  # rounded lower edges
ROOF_SEGMENTS = 8
SILL_SEGMENTS = 4

# The carriages along z, front (-z) to back.
NOSE_LENGTH = 1.4
LEAD_LENGTH = 4.8  # the leading carriage, nose included
CARRIAGE_LENGTH = 4.5
GAP = 0.12
CARRIAGES = 3
NOSE_RINGS = 16

# The glass: how far its inner and outer faces stand off the body.
GLASS_INSET = 0.002
GLASS_OUTSET = 0.010
WINDOW_BOTTOM = 0.45
WINDOW_TOP = 0.62
DOOR_BOTTOM = 0.24


def fmt(x: float) -> str:
    s = f"{x:.6f}"
    return "0.000000" if s == "-0.000000" else s


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def mul(a: Vec, s: float) -> Vec:
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def unit(a: Vec) -> Vec:
    n = math.sqrt(dot(a, a))
    return (a[0] / n, a[1] / n, a[2] / n)


def angle(a: Vec, b: Vec) -> float:
    return math.atan2(math.sqrt(dot(cross(a, b), cross(a, b))), dot(a, b))


class Solid:
    """Triangles grouped into named objects (OBJ `o` lines). Each part added
    is closed and wound counter-clockwise seen from outside."""

    def __init__(self) -> None:
        self.objects: list[tuple[str, list[Triangle]]] = []

    def begin(self, name: str) -> None:
        self.objects.append((name, []))

    def triangle(self, a: Vec, b: Vec, c: Vec) -> None:
        self.objects[-1][1].append((a, b, c))

    def quad(self, a: Vec, b: Vec, c: Vec, d: Vec) -> None:
        """A planar (or nearly) quad, counter-clockwise a, b, c, d."""
        self.triangle(a, b, c)
        self.triangle(a, c, d)

    def fan(self, centre: Vec, loop: list[Vec]) -> None:
        """A convex polygon around `centre`, its loop counter-clockwise."""
        for i, p in enumerate(loop):
            self.triangle(centre, p, loop[(i + 1) % len(loop)])

    def box(self, lo: Vec, hi: Vec) -> None:
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        self.quad((x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1))  # +z
        self.quad((x1, y0, z0), (x0, y0, z0), (x0, y1, z0), (x1, y1, z0))  # -z
        self.quad((x1, y0, z1), (x1, y0, z0), (x1, y1, z0), (x1, y1, z1))  # +x
        self.quad((x0, y0, z0), (x0, y0, z1), (x0, y1, z1), (x0, y1, z0))  # -x
        self.quad((x0, y1, z1), (x1, y1, z1), (x1, y1, z0), (x0, y1, z0))  # +y
        self.quad((x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1))  # -y

    def rings(self, rings: list[list[Vec]]) -> None:
        """Joins loops of equal length, each counter-clockwise seen from +z,
        listed from -z to +z, into a tube (open at both ends)."""
        for front, back in itertools.pairwise(rings):
            n = len(front)
            for j in range(n):
                k = (j + 1) % n
                self.quad(front[j], front[k], back[k], back[j])

    def cylinder_x(
        self, centre: Vec, radius: float, x0: float, x1: float, sides: int
    ) -> None:
        """A closed cylinder along x from x0 to x1 (a wheel), one vertex at
        its lowest point."""
        _, cy, cz = centre
        loop = []
        for i in range(sides):
            a = -math.pi / 2 + 2 * math.pi * i / sides
            loop.append((cy + radius * math.sin(a), cz - radius * math.cos(a)))
        # The loop runs counter-clockwise seen from +x (y up, -z to the right).
        near = [(x0, y, z) for y, z in loop]
        far = [(x1, y, z) for y, z in loop]
        for j in range(sides):
            k = (j + 1) % sides
            self.quad(near[j], near[k], far[k], far[j])
        self.fan((x1, cy, cz), far)
        self.fan((x0, cy, cz), near[::-1])


def arc(
    cx: float, cy: float, r: float, a0: float, a1: float, n: int
) -> list[tuple[float, float]]:
    return [
        (
            cx + r * math.cos(a0 + (a1 - a0) * i / n),
            cy + r * math.sin(a0 + (a1 - a0) * i / n),
        )
        for i in range(n + 1)
    ]


def profile() -> list[tuple[float, float]]:
    """The body's cross-section in (x, y), counter-clockwise seen from +z:
    a flat floor, rounded sills, vertical sides, rounded roof edges."""
    w, h = HALF_WIDTH, math.pi / 2
    right = arc(w - SILL_RADIUS, FLOOR + SILL_RADIUS, SILL_RADIUS, -h, 0, SILL_SEGMENTS)
    right += arc(w - ROOF_RADIUS, ROOF - ROOF_RADIUS, ROOF_RADIUS, 0, h, ROOF_SEGMENTS)
    left = [(-x, y) for x, y in reversed(right)]
    return right + left


# The nose: cross-sections of the body profile shrunk about the floor's
# centre line as they go forward. u runs 0 (where the nose meets the body)
# to 1 (the tip); superellipses give a tangent join and a rounded tip.
NOSE_MIN_HEIGHT = 0.22  # the tip's height, as a fraction of the body's above the floor
NOSE_MIN_WIDTH = 0.30
NOSE_SKIRT = 0.08  # how far the nose's underside drops toward the tip (a skirt)
NOSE_HEIGHT_POWER = 1.7  # < 2: a longer, more pointed slope on top
NOSE_WIDTH_POWER = 2.6  # > 2: blunter in plan


def superellipse(u: float, lo: float, p: float) -> float:
    return lo + (1 - lo) * math.pow(1 - math.pow(min(u, 1.0), p), 1 / p)


def nose_point(x: float, y: float, u: float, z_join: float) -> Vec:
    sx = superellipse(u, NOSE_MIN_WIDTH, NOSE_WIDTH_POWER)
    sy = superellipse(u, NOSE_MIN_HEIGHT, NOSE_HEIGHT_POWER)
    floor = FLOOR - NOSE_SKIRT * u**2
    return (x * sx, floor + (y - FLOOR) * sy, z_join - NOSE_LENGTH * u)


def nose_u(k: int) -> float:
    """Ring k's position along the nose, denser toward the tip."""
    return math.sin(math.pi / 2 * k / NOSE_RINGS)


def carriage_spans() -> list[tuple[float, float]]:
    """Each carriage's (front z, back z), the train centred on z = 0."""
    lengths = [LEAD_LENGTH] + [CARRIAGE_LENGTH] * (CARRIAGES - 1)
    total = sum(lengths) + GAP * (CARRIAGES - 1)
    spans, z = [], -total / 2
    for length in lengths:
        spans.append((z, z + length))
        z += length + GAP
    return spans


def body(solid: Solid, z0: float, z1: float, nose: bool) -> None:
    loop = profile()
    centre_y = (FLOOR + ROOF) / 2
    back = [(x, y, z1) for x, y in loop]
    solid.fan((0.0, centre_y, z1), back)
    if not nose:
        front = [(x, y, z0) for x, y in loop]
        solid.rings([front, back])
        solid.fan((0.0, centre_y, z0), front[::-1])
        return
    z_join = z0 + NOSE_LENGTH
    rings = [
        [nose_point(x, y, nose_u(k), z_join) for x, y in loop]
        for k in range(NOSE_RINGS + 1)
    ]
    rings.reverse()
    solid.rings(rings + [back])
    tip = nose_point(0.0, centre_y, 1.0, z_join)
    solid.fan(tip, rings[0][::-1])


def running_gear(solid: Solid, z0: float, z1: float, nose: bool) -> None:
    """Underframe equipment between two bogies, each a frame and two axles of
    wheels, the wheels resting on y = 0."""
    wheel_r, axle_half = 0.075, 0.12
    front_bogie = z0 + (NOSE_LENGTH * 0.75 if nose else 0.55)
    back_bogie = z1 - 0.55
    for zc in (front_bogie, back_bogie):
        solid.box((-0.22, 0.05, zc - 0.27), (0.22, FLOOR + 0.01, zc + 0.27))
        for za in (zc - axle_half, zc + axle_half):
            for x0, x1 in ((0.215, 0.255), (-0.255, -0.215)):
                solid.cylinder_x((0.0, wheel_r, za), wheel_r, x0, x1, 16)
    solid.box(
        (-0.30, 0.08, front_bogie + 0.38), (0.30, FLOOR + 0.01, back_bogie - 0.38)
    )


def train() -> Solid:
    solid = Solid()
    spans = carriage_spans()
    for i, (z0, z1) in enumerate(spans):
        solid.begin(f"carriage{i + 1}")
        body(solid, z0, z1, nose=i == 0)
        solid.begin(f"running_gear{i + 1}")
        running_gear(solid, z0, z1, nose=i == 0)
    solid.begin("gangways")
    for (_, back), (front, _) in itertools.pairwise(spans):
        # A bellows between carriages, reaching a little into each.
        solid.box((-0.26, FLOOR + 0.02, back - 0.02), (0.26, ROOF - 0.10, front + 0.02))
    return solid


def side_panel(solid: Solid, z0: float, z1: float, y0: float, y1: float) -> None:
    """A thin glass slab on each side wall, from z0 to z1 and y0 to y1."""
    inner, outer = HALF_WIDTH + GLASS_INSET, HALF_WIDTH + GLASS_OUTSET
    solid.box((inner, y0, z0), (outer, y1, z1))
    solid.box((-outer, y0, z0), (-inner, y1, z1))


def windows(solid: Solid, z0: float, z1: float, lead: bool) -> None:
    """Door glass near each end of the straight body and a row of windows
    between them."""
    door, door_inset, margin, gap = 0.14, 0.32, 0.14, 0.07
    doors = [z1 - door_inset - door]
    if lead:
        doors.insert(0, z0 + 0.20)  # the cab door, just behind the nose
    else:
        doors.insert(0, z0 + door_inset)
    for zd in doors:
        side_panel(solid, zd, zd + door, DOOR_BOTTOM, WINDOW_TOP)
    start, end = doors[0] + door + margin, doors[1] - margin
    count = max(1, round((end - start + gap) / 0.52))
    length = (end - start - gap * (count - 1)) / count
    for k in range(count):
        a = start + k * (length + gap)
        side_panel(solid, a, a + length, WINDOW_BOTTOM, WINDOW_TOP)


# The windscreen covers the nose's top between these u and roof angles.
SCREEN_U = (0.10, 0.62)
SCREEN_ANGLE = math.radians(38)  # lowest point on the roof edges, above horizontal
SCREEN_STEPS = (14, 16)  # along u, across


def roof_point(v: float) -> tuple[float, float]:
    """The roof's upper contour for v in [-1, 1]: -1 and 1 are at
    SCREEN_ANGLE on the left and right roof edges, arc length linear in v."""
    flat = HALF_WIDTH - ROOF_RADIUS
    bend = ROOF_RADIUS * (math.pi / 2 - SCREEN_ANGLE)
    s = abs(v) * (flat + bend)
    if s <= flat:
        x, y = s, ROOF
    else:
        a = math.pi / 2 - (s - flat) / ROOF_RADIUS
        x, y = flat + ROOF_RADIUS * math.cos(
            a
        ), ROOF - ROOF_RADIUS + ROOF_RADIUS * math.sin(a)
    return (math.copysign(x, v) if v else 0.0, y)


def windscreen(solid: Solid, z_join: float) -> None:
    """A curved glass slab on the nose's sloping top: the nose surface in
    (u, v), offset along its normal by the glass's inset and outset."""

    def surface(u: float, v: float) -> Vec:
        x, y = roof_point(v)
        return nose_point(x, y, u, z_join)

    def normal(u: float, v: float) -> Vec:
        e = 1e-5
        du = sub(surface(u + e, v), surface(u - e, v))
        dv = sub(surface(u, v + e), surface(u, v - e))
        return unit(cross(dv, du))  # outward: up and forward

    def sheet(offset: float) -> list[list[Vec]]:
        (u0, u1), (nu, nv) = SCREEN_U, SCREEN_STEPS
        grid = []
        for i in range(nu + 1):
            u = u0 + (u1 - u0) * i / nu
            row = []
            for j in range(nv + 1):
                v = -1 + 2 * j / nv
                row.append(add(surface(u, v), mul(normal(u, v), offset)))
            grid.append(row)
        return grid

    inner, outer = sheet(GLASS_INSET), sheet(GLASS_OUTSET)
    nu, nv = SCREEN_STEPS
    for i in range(nu):
        for j in range(nv):
            # Rows run forward (u up, -z) and columns left to right (v, +x).
            solid.quad(
                outer[i][j], outer[i][j + 1], outer[i + 1][j + 1], outer[i + 1][j]
            )
            solid.quad(
                inner[i][j], inner[i + 1][j], inner[i + 1][j + 1], inner[i][j + 1]
            )
    rim_outer = (
        [outer[0][j] for j in range(nv)]
        + [outer[i][nv] for i in range(nu)]
        + [outer[nu][j] for j in range(nv, 0, -1)]
        + [outer[i][0] for i in range(nu, 0, -1)]
    )
    rim_inner = (
        [inner[0][j] for j in range(nv)]
        + [inner[i][nv] for i in range(nu)]
        + [inner[nu][j] for j in range(nv, 0, -1)]
        + [inner[i][0] for i in range(nu, 0, -1)]
    )
    n = len(rim_outer)
    for j in range(n):
        k = (j + 1) % n
        solid.quad(rim_inner[j], rim_inner[k], rim_outer[k], rim_outer[j])


def train_glass() -> Solid:
    solid = Solid()
    for i, (z0, z1) in enumerate(carriage_spans()):
        solid.begin(f"glass{i + 1}")
        if i == 0:
            windscreen(solid, z0 + NOSE_LENGTH)
            windows(solid, z0 + NOSE_LENGTH, z1, lead=True)
        else:
            windows(solid, z0, z1, lead=False)
    return solid


def key(p: Vec) -> tuple[str, str, str]:
    return (fmt(p[0]), fmt(p[1]), fmt(p[2]))


def crease_normals(triangles: list[Triangle]) -> list[tuple[Vec, Vec, Vec]]:
    """Each corner's normal: the corner-angle-weighted mean of the normals of
    the faces at that vertex within CREASE_DEGREES of the corner's own face."""
    faces = [unit(cross(sub(b, a), sub(c, a))) for a, b, c in triangles]
    around: dict[tuple[str, str, str], list[tuple[Vec, float]]] = {}
    for t, n in zip(triangles, faces):
        for k in range(3):
            p, q, r = t[k], t[(k + 1) % 3], t[(k + 2) % 3]
            around.setdefault(key(p), []).append((n, angle(sub(q, p), sub(r, p))))
    limit = math.cos(math.radians(CREASE_DEGREES))
    out = []
    for t, n in zip(triangles, faces):
        corner = []
        for p in t:
            s = (0.0, 0.0, 0.0)
            for m, w in around[key(p)]:
                if dot(m, n) >= limit:
                    s = add(s, mul(m, w))
            corner.append(unit(s))
        out.append((corner[0], corner[1], corner[2]))
    return out


def header(title: str, lines: Iterable[str]) -> list[str]:
    out = [f"# {title}", f"# Generated by {SCRIPT}; do not edit."]
    out += [f"# {line}" for line in lines]
    out.append(f"# Regenerate: python3 {SCRIPT} (check: --check)")
    return out


def bounds_line(points: Iterable[Vec]) -> str:
    pts = list(points)
    lo = [min(p[i] for p in pts) for i in range(3)]
    hi = [max(p[i] for p in pts) for i in range(3)]
    return (
        "bounds: " + " ".join(f"{a:.3f}..{b:.3f}" for a, b in zip(lo, hi)) + " (x y z)"
    )


def solid_obj(title: str, about: list[str], solid: Solid) -> str:
    """OBJ text: one `v` and one `vn` per distinct (position, normal), faces
    `f i//i`, an `o` per object."""
    everything = [p for _, tris in solid.objects for t in tris for p in t]
    count = sum(len(tris) for _, tris in solid.objects)
    lines = header(title, about + [bounds_line(everything), f"{count} triangles"])
    index: dict[tuple[tuple[str, str, str], tuple[str, str, str]], int] = {}
    vertices: list[str] = []
    faces: list[str] = []
    for name, tris in solid.objects:
        faces.append(f"o {name}")
        for t, normals in zip(tris, crease_normals(tris)):
            if len({key(p) for p in t}) < 3:
                raise ValueError(f"{name}: degenerate triangle {t}")
            corners = []
            for p, n in zip(t, normals):
                k = (key(p), key(n))
                if k not in index:
                    index[k] = len(index) + 1
                    vertices.append("v " + " ".join(k[0]))
                    vertices.append("vn " + " ".join(k[1]))
                corners.append(index[k])
            faces.append("f " + " ".join(f"{i}//{i}" for i in corners))
    return "\n".join(lines + vertices + faces) + "\n"


def plane_obj() -> str:
    lines = header(
        "ground plane: the square [-1, 1]^2 in y = 0, facing +y",
        ["(the renderer's half-size-1 convention: sca 10000 gives a 20 km ground)"],
    )
    for x, z in ((-1, -1), (-1, 1), (1, 1), (1, -1)):
        lines.append(f"v {fmt(x)} {fmt(0)} {fmt(z)}")
        lines.append(f"vn {fmt(0)} {fmt(1)} {fmt(0)}")
    lines += ["f 1//1 2//2 3//3", "f 1//1 3//3 4//4"]
    return "\n".join(lines) + "\n"


# The water: a sum of sine waves y = sum a sin(k (x cos d + z sin d) + phase),
# (amplitude, wavelength, direction in degrees from +x, phase), model units.
WAVES = [
    (0.006, 0.47, 15.0, 0.4),
    (0.005, 0.31, -40.0, 1.9),
    (0.004, 0.23, 70.0, 4.2),
    (0.004, 0.17, 130.0, 2.7),
    (0.003, 0.15, -100.0, 5.3),
]
WATER_QUADS = 120


def wave(x: float, z: float) -> tuple[float, float, float]:
    """Height and its x and z derivatives."""
    y = dx = dz = 0.0
    for a, wavelength, direction, phase in WAVES:
        k = 2 * math.pi / wavelength
        cx, cz = math.cos(math.radians(direction)), math.sin(math.radians(direction))
        arg = k * (x * cx + z * cz) + phase
        y += a * math.sin(arg)
        dx += a * k * cx * math.cos(arg)
        dz += a * k * cz * math.cos(arg)
    return y, dx, dz


def water_obj() -> str:
    n = WATER_QUADS
    about = [
        f"a {n}x{n} grid of quads over x, z in [-1, 1] (tobj splits each along its first corner)",
        "y = sum of a sin(2 pi / wavelength (x cos d + z sin d) + phase), with (a, wavelength, d):",
    ]
    about += [f"  ({a}, {wl}, {d} deg)" for a, wl, d, _ in WAVES]
    about.append("normals: the analytic normal (-dy/dx, 1, -dy/dz), normalised")
    lines = header("water: a wave surface facing +y", about)
    for i in range(n + 1):
        for j in range(n + 1):
            x, z = -1 + 2 * i / n, -1 + 2 * j / n
            y, dx, dz = wave(x, z)
            nx, ny, nz = unit((-dx, 1.0, -dz))
            lines.append(f"v {fmt(x)} {fmt(y)} {fmt(z)}")
            lines.append(f"vn {fmt(nx)} {fmt(ny)} {fmt(nz)}")
    for i in range(n):
        for j in range(n):
            a, b = i * (n + 1) + j + 1, (i + 1) * (n + 1) + j + 1
            # Counter-clockwise seen from +y: (x, z), (x, z+), (x+, z+), (x+, z).
            lines.append(f"f {a}//{a} {a + 1}//{a + 1} {b + 1}//{b + 1} {b}//{b}")
    return "\n".join(lines) + "\n"


def train_obj() -> str:
    spans = carriage_spans()
    about = [
        f"{CARRIAGES} carriages along z, the nose at -z (the direction of travel), wheels on y = 0;",
        f"each carriage {2 * HALF_WIDTH:.2f} wide, {ROOF:.2f} tall, "
        + ", ".join(f"{z1 - z0:.2f}" for z0, z1 in spans)
        + f" long, {GAP:.2f} apart (x 5 for the seed's sca 5)",
        f"normals averaged across edges sharper than {CREASE_DEGREES:.0f} degrees only",
    ]
    return solid_obj("train body", about, train())


def train_glass_obj() -> str:
    about = [
        "the train's window band (thin slabs on the side walls) and windscreen (on the nose),",
        f"standing {GLASS_INSET} to {GLASS_OUTSET} off train.obj's surface, in its frame",
    ]
    return solid_obj("train glass", about, train_glass())


FILES: dict[str, Callable[[], str]] = {
    "plane.obj": plane_obj,
    "train.obj": train_obj,
    "train_glass.obj": train_glass_obj,
    "water.obj": water_obj,
}


def main(argv: list[str]) -> int:
    files = {f"assets/{name}": make() for name, make in FILES.items()}
    return write_or_check(ASSETS.parent, files, argv, __file__)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
