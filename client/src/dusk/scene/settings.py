"""Materials, lights, camera, render settings, sky and animation.

One class per JSON object of scenes/README.md, with exactly its fields in
snake_case (the constructors also take the camelCase names). A field left
``None`` is not written, so the renderer's default applies; the defaults
quoted below are the renderer's.

```python
Material(kd=(0.6, 0.9, 0.9), ks=(0.5, 0.5, 0.5), shininess=100,
         reflectivity=0.9, transparency=0.9, refractive_index=1.5)
Light(pos=(-6, 10, 8), color=(0.9, 0.88, 0.85), falloff=(1, 0, 0))
Camera(pos=(-80, 50, 160), dir=(0.5, 0, -1), up=(0, 1, 0), fov=90)
Render(width=1024, height=1024, aa=3, background=Gradient(top=..., bottom=...))
Sky(time_of_day=17.0, fog=True, fog_scale=20, ground_albedo=(0.28, 0.56, 0.24))
Animation(start_time_of_day=16.5, time_increment=0.1 / 30, num_frames=510)
```
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

from .values import (
    SceneError,
    Vec3,
    albedo,
    boolean,
    choice,
    integer,
    json_field,
    json_object,
    nested,
    number,
    to_json,
    vec3,
)

SkyMethod = Literal["table", "seed", "reference"]
SunLight = Literal["transmittance", "skyColor"]
FogMethod = Literal["table", "march"]


@json_object
class Material:
    """A surface (README "Materials"); a node names it by its key in ``materials``."""

    kd: Vec3 | None = json_field(default=None, kind=vec3)
    """Diffuse reflectance, default (0.8, 0.8, 0.8)."""
    ks: Vec3 | None = json_field(default=None, kind=vec3)
    """Phong specular reflectance, default (0, 0, 0)."""
    shininess: float | None = json_field(default=None, kind=number)
    """Phong exponent, default 0."""
    reflectivity: float | None = json_field(default=None, kind=number)
    """Share of the non-transmitted light taken by the mirror ray, default 0."""
    transparency: float | None = json_field(default=None, kind=number)
    """Share of light taken by the refracted ray before Fresnel, default 0."""
    refractive_index: float | None = json_field(default=None, kind=number)
    """``refractiveIndex``: index of refraction against air, default 1.5."""
    glossiness: float | None = json_field(default=None, kind=number)
    """Glossy perturbation of mirror and refracted rays, default 0."""

    def to_dict(self, where: str = "material") -> dict[str, Any]:
        """The material's JSON object (only the fields that are set)."""
        return to_json(self, where)


@json_object
class Light:
    """A point light (README "Lights")."""

    pos: Vec3 = json_field(kind=vec3)
    """Position (required)."""
    color: Vec3 | None = json_field(default=None, kind=vec3)
    """Intensity, default (1, 1, 1)."""
    falloff: Vec3 | None = json_field(default=None, kind=vec3)
    """Attenuation 1 / (c0 + c1·d + c2·d²), default (1, 0, 0)."""

    def to_dict(self, where: str = "light") -> dict[str, Any]:
        """The light's JSON object."""
        return to_json(self, where)


@json_object
class Camera:
    """The view (README "Camera"); give ``dir`` or ``look_at``, not both."""

    pos: Vec3 | None = json_field(default=None, kind=vec3)
    """Eye position, default (0, 0, 10)."""
    dir: Vec3 | None = json_field(default=None, kind=vec3)
    """View direction, default (0, 0, -1)."""
    look_at: Vec3 | None = json_field(default=None, kind=vec3)
    """``lookAt``: a point to look at, instead of ``dir``."""
    up: Vec3 | None = json_field(default=None, kind=vec3)
    """Up direction, default (0, 1, 0)."""
    fov: float | None = json_field(default=None, kind=number)
    """Vertical field of view in degrees, default 50."""
    focal_distance: float | None = json_field(default=None, kind=number)
    """``focalDistance``: distance of the plane in focus, default 10."""
    blur_amount: float | None = json_field(default=None, kind=number)
    """``blurAmount``: lens patch side over ``focal_distance``, default 0 (pinhole)."""

    def _check(self, where: str) -> None:
        if self.dir is not None and self.look_at is not None:
            raise SceneError(f"{where}: give dir or lookAt, not both")

    def to_dict(self, where: str = "camera") -> dict[str, Any]:
        """The camera's JSON object."""
        return to_json(self, where)


@json_object
class Gradient:
    """A background that blends from ``bottom`` (straight down) to ``top``."""

    top: Vec3 = json_field(kind=vec3)
    """Colour straight up."""
    bottom: Vec3 = json_field(kind=vec3)
    """Colour straight down."""

    def to_dict(self, where: str = "background") -> dict[str, Any]:
        """``{"top": [...], "bottom": [...]}``."""
        return to_json(self, where)


@json_object
class ToneMap:
    """Hable's filmic curve (README "Tone mapping"), ``render.toneMap``."""

    toe_strength: float | None = json_field(default=None, kind=number)
    """``toeStrength``, default 0.5."""
    toe_length: float | None = json_field(default=None, kind=number)
    """``toeLength``, default 0.5."""
    shoulder_strength: float | None = json_field(default=None, kind=number)
    """``shoulderStrength``, default 2.0 (stops)."""
    shoulder_length: float | None = json_field(default=None, kind=number)
    """``shoulderLength``, default 0.5."""
    shoulder_angle: float | None = json_field(default=None, kind=number)
    """``shoulderAngle``, default 0."""
    gamma: float | None = json_field(default=None, kind=number)
    """Power applied to the linear section, default 1."""

    def to_dict(self, where: str = "toneMap") -> dict[str, Any]:
        """The tone curve's JSON object."""
        return to_json(self, where)


def _background(value: Any, where: str) -> Any:
    """``render.background``: a colour, or a :class:`Gradient` (or its dict)."""
    if isinstance(value, (Gradient, Mapping)):
        return nested(Gradient)(value, where)
    return vec3(value, where)


@json_object
class Render:
    """Image size, sampling and output (README "Render")."""

    width: int | None = json_field(default=None, kind=integer)
    """Image width in pixels, default 512."""
    height: int | None = json_field(default=None, kind=integer)
    """Image height in pixels, default 512."""
    aa: int | None = json_field(default=None, kind=integer)
    """n×n jittered samples per pixel, default 3; 1 is anti-aliasing off."""
    max_depth: int | None = json_field(default=None, kind=integer)
    """``maxDepth``: longest chain of mirror/refracted rays, default 8."""
    background: Vec3 | Gradient | Mapping[str, Vec3] | None = json_field(
        default=None, kind=_background
    )
    """What rays leaving the scene see: a colour or a Gradient, default black."""
    seed: int | None = json_field(default=None, kind=integer)
    """Seed of every random number in the frame, default 0."""
    glossy_samples: int | None = json_field(default=None, kind=integer)
    """``glossySamples``: rays at a path's first glossy hit, default 4."""
    passes: int | None = json_field(default=None, kind=integer)
    """Independent passes per pixel (2 or more give an error estimate), default 2."""
    target_error: float | None = json_field(default=None, kind=number)
    """``targetError``: adaptive sampling, passes until the relative standard
    error of a pixel's luminance is at most this (``passes`` is then unused)."""
    min_passes: int | None = json_field(default=None, kind=integer)
    """``minPasses``: with ``target_error``, passes every pixel takes, default 3."""
    max_passes: int | None = json_field(default=None, kind=integer)
    """``maxPasses``: with ``target_error``, the most a pixel takes, default 8."""
    dof_samples: int | None = json_field(default=None, kind=integer)
    """``dofSamples``: lens grid side with depth of field and aa 1, default 3."""
    exposure: float | None = json_field(default=None, kind=number)
    """Linear scale before tone mapping, default 1."""
    tone_map: ToneMap | Mapping[str, float] | None = json_field(
        default=None, kind=nested(ToneMap)
    )
    """``toneMap``: the filmic curve's parameters (a ToneMap or its dict)."""

    def to_dict(self, where: str = "render") -> dict[str, Any]:
        """The render settings' JSON object."""
        return to_json(self, where)


@json_object
class Sky:
    """The physically based sky and its fog (README "Sky")."""

    time_of_day: float | None = json_field(default=None, kind=number)
    """``timeOfDay``: hours, the frame time without ``--time``, default 12."""
    sun_intensity: float | None = json_field(default=None, kind=number)
    """``sunIntensity``, default 20."""
    method: SkyMethod | None = json_field(
        default=None, kind=choice("table", "seed", "reference")
    )
    """How the scattering integral is evaluated, default "table"."""
    view_samples: int | None = json_field(default=None, kind=integer)
    """``viewSamples``: steps along the view ray (default by method)."""
    fog_samples: int | None = json_field(default=None, kind=integer)
    """``fogSamples``: steps along each fog path (default by method)."""
    light_samples: int | None = json_field(default=None, kind=integer)
    """``lightSamples``: ``seed`` method only, default 16."""
    mie_g: float | None = json_field(default=None, kind=number)
    """``mieG``: Mie phase asymmetry, default 0.76."""
    turbidity: float | None = json_field(default=None, kind=number)
    """Multiplier of aerosol density, default 1 (a clear day)."""
    sun_disc: bool | None = json_field(default=None, kind=boolean)
    """``sunDisc``: draw the sun's disc, default false."""
    sky_view: bool | None = json_field(default=None, kind=boolean)
    """``skyView``: per-frame sky table instead of integrating, default false."""
    sun_light: SunLight | None = json_field(
        default=None, kind=choice("transmittance", "skyColor")
    )
    """``sunLight``: colour of the sun's light on surfaces, default "transmittance"."""
    fog: bool | None = json_field(default=None, kind=boolean)
    """Aerial perspective in front of surfaces, default true."""
    fog_scale: float | None = json_field(default=None, kind=number)
    """``fogScale``: metres of air per scene unit along fog paths, default 1."""
    fog_method: FogMethod | None = json_field(
        default=None, kind=choice("table", "march")
    )
    """``fogMethod``: fog from the per-frame aerial-perspective table or
    marched along every path, default "table" (``method`` "table" only)."""
    ground_albedo: float | Vec3 | None = json_field(default=None, kind=albedo)
    """``groundAlbedo``: the planet's ground below the horizon, lit by the
    sun and the sky: a reflectance, a number (grey) or [r, g, b], each in
    [0, 1] (checked here). Unset, the renderer's default."""

    def to_dict(self, where: str = "sky") -> dict[str, Any]:
        """The sky's JSON object."""
        return to_json(self, where)


@json_object
class Animation:
    """A frame sequence: frame i is at start_time_of_day + i·time_increment."""

    start_time_of_day: float | None = json_field(default=None, kind=number)
    """``startTimeOfDay``: time of frame 0, default the sky's timeOfDay, else 12."""
    time_increment: float = json_field(kind=number)
    """``timeIncrement``: hours between frames (required)."""
    num_frames: int = json_field(kind=integer)
    """``numFrames``: frames 0 to num_frames − 1 (required)."""

    def to_dict(self, where: str = "animation") -> dict[str, Any]:
        """The animation's JSON object."""
        return to_json(self, where)


__all__ = [
    "Animation",
    "Camera",
    "Gradient",
    "Light",
    "Material",
    "Render",
    "Sky",
    "ToneMap",
]
