"""The seed's final scene: a small city at sunset, 510 frames from 16:30.

The seed report (its script at the top and section 9) gives the materials,
the ground, the two roads, the two office buildings with their procedural
builders, the train with its two keyframes and the camera; this script keeps
every value it shows. What it elides ("...") is ours, and said so below: the
builders' insides (floor height, slab and glass proportions, cores), the
water, the background blocks that make a skyline, the train's materials and
the sky and fog settings.

Two looks (issue 19), `scene(look=...)`:

- "seed": the scene as the seed report gives it, lit by a constant ambient
  light (scenes/cityscape_seed.json, byte for byte the scene from before
  the looks).
- "physical", the default: the same scene with ambient light from the
  frame's sky, the sun's disc, the ground below the horizon as grass,
  asphalt roads and clear water over a dark canal bed. Every value it
  changes is in `physical_look`, to be tuned by eye
  (scenes/cityscape.json).

    dusk scene scenes/cityscape.py -o cityscape.json      # the JSON
    dusk scene scenes/cityscape.py --param look=seed -o cityscape_seed.json
    dusk submit scenes/cityscape.py --frames 0-509x22 --size 256x256 --wait
"""

from __future__ import annotations

import math
from collections.abc import Callable

from dusk.scene import (
    Animation,
    Camera,
    Material,
    Node,
    Render,
    Scene,
    Sky,
    cube,
    cylinder,
    group,
    keyframe,
    mesh,
)

FPS = 30
#: Storey height in scene units (metres): ours, the seed does not say.
FLOOR_HEIGHT = 4.0
#: Thickness of each floor's concrete slab; the rest of a storey is glass.
SLAB = 1.0
#: How far the glass sits behind the slab edge.
GLASS_INSET = 0.6
#: Half the side of a column.
COLUMN = 0.9


def storeys(shape: Callable[..., Node], floors: int, half: float) -> list[Node]:
    """The body shared by both builders: a solid core, then per storey a
    concrete slab with a band of glass above it set back from the slab edge
    (so glass reflects and refracts onto something), then the roof slab;
    `shape` is `cube` or `cylinder`, `half` the half-width (or radius)."""
    height = floors * FLOOR_HEIGHT
    glass_half = (FLOOR_HEIGHT - SLAB) / 2
    glass = half - GLASS_INSET
    parts = [
        shape(
            mat="building", tra=(0, height / 2, 0), sca=(half - 4, height / 2, half - 4)
        )
    ]
    for f in range(floors):
        base = f * FLOOR_HEIGHT
        parts.append(
            shape(
                mat="building", tra=(0, base + SLAB / 2, 0), sca=(half, SLAB / 2, half)
            )
        )
        parts.append(
            shape(
                mat="buildingGlass",
                tra=(0, base + SLAB + glass_half, 0),
                sca=(glass, glass_half, glass),
            )
        )
    parts.append(
        shape(mat="building", tra=(0, height + SLAB / 2, 0), sca=(half, SLAB / 2, half))
    )
    return parts


def column(x: float, z: float, height: float) -> Node:
    """A full-height column standing at (x, z)."""
    return cube(
        mat="building", tra=(x, height / 2, z), sca=(COLUMN, height / 2, COLUMN)
    )


def building(floors: int, width: float, column_positions: list[float]) -> Node:
    """An office block `width` square with `floors` storeys, base on y=0.

    Columns run the full height at the corners and at `column_positions`
    (fractions of the width) on the front and back.
    """
    half = width / 2
    height = floors * FLOOR_HEIGHT
    parts = storeys(cube, floors, half)
    column_xs = [-half + COLUMN, half - COLUMN] + [
        -half + p * width for p in column_positions
    ]
    for x in column_xs:
        for z in (-half + COLUMN, half - COLUMN):
            parts.append(column(x, z, height))
    return group(name=f"building_{floors}f", children=parts)


def cylinder_building(floors: int, width: float, column_positions: list[float]) -> Node:
    """A round tower `width` across with `floors` storeys, base on y=0.

    As `building`, with round slabs and glass; its columns stand on the
    front and back of the drum at `column_positions` (fractions of the
    diameter, across the x axis).
    """
    radius = width / 2
    height = floors * FLOOR_HEIGHT
    parts = storeys(cylinder, floors, radius)
    for p in column_positions:
        x = -radius + p * width
        z = math.sqrt(max(radius * radius - x * x, 0.0))
        for side in (-1, 1):
            parts.append(column(x, side * (z - COLUMN / 2), height))
    return group(name=f"tower_{floors}f", children=parts)


#: Background blocks for a skyline (ours): (x, z, floors, width, rotation).
SKYLINE = [
    (-150, -60, 14, 40, 5),
    (-90, -150, 20, 36, -8),
    (10, -120, 16, 44, 12),
    (120, -110, 22, 38, 0),
    (200, -40, 10, 46, -15),
    (-220, -180, 26, 40, 10),
    (60, -260, 30, 50, -5),
    (230, -220, 18, 42, 20),
]


#: The seed's grass; in the physical look also the ground below the horizon.
GRASS_KD = (0.28, 0.56, 0.24)
#: Where the canal's water mesh (a wave grid over x, z in [-1, 1]) is placed.
WATER_TRA = (70, 0.7, 50)
WATER_SCA = (130, 30, 9)

#: The looks `scene(look=...)` makes.
LOOKS = ("physical", "seed")


# ------------------------------------------------------ the physical look
#
# Issue 19: the sunset should look like one. In the seed look every surface
# gets the same constant ambient light (0.3 grey times its kd) whatever the
# sky does, so shadows are a flat grey, the grey road reads as shadow, and
# the canal is a blue mirror with no depth. The physical look keeps all of
# the seed look and changes only what is set here, in one place, so that
# these values can be tuned by eye (they are first guesses, not measured):
# ambient light from the frame's sky, the sun's disc, the planet's ground
# lit as grass, asphalt for the roads and clear water over a dark canal bed.
def physical_look(s: Scene) -> None:
    """Turn the seed look, `s`, into the physical look."""
    # Surfaces lit by the frame's own sky (its irradiance, through
    # spherical harmonics) instead of a constant that ignores the sunset.
    s.ambient_light = "sky"
    assert s.sky is not None
    # The sun's disc in view, and the ground below the horizon the grass
    # of the foreground, lit by the sun and the sky.
    s.sky.sun_disc = True
    s.sky.ground_albedo = GRASS_KD
    # Asphalt, darker than the seed's road and faintly blue, with a broad
    # dull highlight: with the sky's light in the shadows it no longer reads
    # as one.
    s.materials["road"] = Material(
        kd=(0.12, 0.12, 0.13), ks=(0.1, 0.1, 0.1), shininess=20
    )
    # Clear water: a dielectric that transmits all (transparency 1, index
    # 1.33) and reflects only as Fresnel says (reflectivity 0), with a
    # sharp highlight, over the dark bed below.
    s.materials["water"] = Material(
        kd=(0.02, 0.03, 0.035),
        ks=(0.6, 0.6, 0.6),
        shininess=300,
        reflectivity=0,
        transparency=1.0,
        refractive_index=1.33,
    )
    # The canal's bed, dark silt seen through the water: a thin slab under
    # the water's footprint from y = -0.01 to 0.03, so that its top neither
    # z-fights the ground (y = 0) nor reaches the wave troughs (y >= 0.07).
    s.material("canalBed", kd=(0.05, 0.06, 0.05))
    s.add(
        cube(
            name="cube_canalBed",
            mat="canalBed",
            tra=(WATER_TRA[0], 0.01, WATER_TRA[2]),
            sca=(WATER_SCA[0], 0.02, WATER_SCA[2]),
        )
    )


def scene(look: str = "physical") -> Scene:
    if look not in LOOKS:
        raise ValueError(f"unknown look {look!r}: one of {', '.join(map(repr, LOOKS))}")
    s = Scene()
    # The seed's materials, exactly.
    s.material("grass", kd=GRASS_KD, ks=(0, 0, 0), shininess=0)
    s.material("road", kd=(0.2, 0.2, 0.2), ks=(0.2, 0.2, 0.2), shininess=200)
    s.material("building", kd=(0.85, 0.8, 0.75), ks=(0.5, 0.5, 0.5), shininess=25)
    s.material(
        "buildingGlass",
        kd=(0.6, 0.9, 0.9),
        ks=(0.5, 0.5, 0.5),
        shininess=100,
        reflectivity=0.9,
        transparency=0.9,
        refractive_index=1.5,
    )
    s.material(
        "water",
        kd=(0.2, 0.2, 0.8),
        ks=(0.8, 0.8, 0.8),
        shininess=200,
        reflectivity=0.8,
        transparency=0.8,
        refractive_index=1.33,
    )
    # The train's (the seed does not show them): painted metal, tinted glass.
    # Behind the glass is the body itself (no openings are cut), so the
    # glass is mostly reflective and only a little transparent.
    s.material(
        "trainBody",
        kd=(0.82, 0.84, 0.86),
        ks=(0.6, 0.6, 0.6),
        shininess=80,
        reflectivity=0.15,
    )
    s.material(
        "trainGlass",
        kd=(0.04, 0.06, 0.08),
        ks=(0.9, 0.9, 0.9),
        shininess=300,
        reflectivity=0.35,
        transparency=0.35,
        refractive_index=1.5,
    )

    s.add(mesh("assets/plane.obj", name="mesh_ground", mat="grass", sca=10000))
    s.add(
        group(
            name="node_scene",
            tra=(0, 0, 0),
            rot=("y", -10),
            children=[
                cube(
                    name="cube_road1",
                    mat="road",
                    tra=(-40, 0.25, -1000),
                    sca=(20, 0.25, 1200),
                )
            ],
        )
    )
    s.add(
        cube(name="cube_road2", mat="road", tra=(-200, 0.25, 80), sca=(400, 0.25, 20))
    )
    s.add(
        group(
            name="node_building1",
            tra=(-5, 0, 15),
            children=[building(floors=8, width=50, column_positions=[0.25, 0.75])],
        )
    )
    s.add(
        group(
            name="node_building2",
            tra=(90, 0, 15),
            rot=("y", 20),
            children=[cylinder_building(floors=12, width=50, column_positions=[0.5])],
        )
    )
    # Ours: a canal between the second road and the buildings, waves shown
    # with interpolated normals (seed section 10), and a skyline behind.
    s.add(
        mesh(
            "assets/water.obj",
            name="mesh_water",
            mat="water",
            smooth=True,
            # Waves reach ±0.021 of the y scale: the surface stays above
            # the ground in its troughs.
            tra=WATER_TRA,
            sca=WATER_SCA,
        )
    )
    s.add(
        group(
            name="node_skyline",
            children=[
                group(
                    tra=(x, 0, z),
                    rot=("y", r),
                    children=[building(floors=f, width=w, column_positions=[0.5])],
                )
                for x, z, f, w, r in SKYLINE
            ],
        )
    )
    # The seed's train: arrives 16.8–17.2 (easeOutQuad), leaves 17.4–18.2
    # (easeInQuad).
    s.add(
        group(
            name="node_train",
            tra=(-25, 0.5, 200),
            children=[
                keyframe(
                    name="keyframe_trainArrive",
                    t0=16.8,
                    t1=17.2,
                    ease="easeOutQuad",
                    tra=(0, 0, -200),
                    children=[
                        keyframe(
                            name="keyframe_trainLeave",
                            t0=17.4,
                            t1=18.2,
                            ease="easeInQuad",
                            tra=(0, 0, -500),
                            children=[
                                group(
                                    name="node_train",
                                    sca=5,
                                    children=[
                                        mesh(
                                            "assets/train.obj",
                                            name="mesh_train",
                                            mat="trainBody",
                                            smooth=True,
                                        ),
                                        mesh(
                                            "assets/train_glass.obj",
                                            name="mesh_trainGlass",
                                            mat="trainGlass",
                                            smooth=True,
                                        ),
                                    ],
                                )
                            ],
                        )
                    ],
                )
            ],
        )
    )

    s.camera = Camera(pos=(-80, 50, 160), dir=(0.5, 0, -1), up=(0, 1, 0), fov=90)
    s.ambient_light = (0.3, 0.3, 0.3)
    # Ours: the physical sky with fog at city scale, looked up in the
    # per-frame sky-view table (2.2x faster frames; ACCURACY.md, "Sky").
    s.sky = Sky(time_of_day=16.5, fog=True, fog_scale=20, sky_view=True)
    s.animation = Animation(
        start_time_of_day=16.5, time_increment=0.1 / FPS, num_frames=17 * FPS
    )
    # Adaptive sampling (ACCURACY.md, "Adaptive sampling"): 2×2 samples a
    # pass placed by a scrambled Sobol sequence, 2 to 8 passes until a
    # pixel's relative error is 2%. On the bench's crops at 1024×1024 this
    # has 0.39-0.58× the true RMSE of the fixed 3×3 × 2 passes before issue
    # 17, for 0.68× the rays of 3 to 12 passes.
    s.render = Render(
        width=1024,
        height=1024,
        aa=2,
        target_error=0.02,
        min_passes=2,
        max_passes=8,
        exposure=0.6,
    )
    if look == "physical":
        physical_look(s)
    else:
        # The seed had no ground below the horizon: black, as before issue
        # 19, so that the seed look renders the same bytes as it did.
        s.sky.ground_albedo = 0
    return s
