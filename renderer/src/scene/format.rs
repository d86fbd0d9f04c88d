//! The scene file's types, as serde reads them.
//!
//! A direct, declarative translation of the seed report's Lua scene tables,
//! keeping its names (`kd`, `ks`, `tra`, `rot`, `sca`, ...). Every field but
//! the geometry has a default, so a minimal scene is a handful of lines:
//!
//! ```json
//! {
//!   "materials": { "red": { "kd": [0.8, 0.1, 0.1] } },
//!   "root": { "children": [ { "type": "sphere", "mat": "red" } ] },
//!   "lights": [ { "pos": [5, 5, 5] } ],
//!   "camera": { "pos": [0, 0, 5] }
//! }
//! ```
//!
//! The reference for every field, its default and its range is
//! `scenes/README.md`; the ranges themselves are enforced in
//! [`super::validate`]. Unknown fields are rejected everywhere.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;

use super::values::{Albedo, AmbientLight, Background, Rotations, Scale};

/// RGB triple in linear units.
pub type Rgb = [f32; 3];
/// A point or vector in scene units.
pub type Vec3 = [f32; 3];

/// A whole scene file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct Scene {
    /// Named materials, referenced by nodes' `mat`.
    #[serde(default)]
    pub materials: BTreeMap<String, Material>,
    /// The root of the node hierarchy.
    pub root: Node,
    /// Point lights.
    #[serde(default)]
    pub lights: Vec<Light>,
    /// Ambient light, multiplied by each surface's `kd`: a colour, or
    /// `"sky"` for the frame's sky irradiance.
    #[serde(default = "defaults::ambient")]
    pub ambient_light: AmbientLight,
    #[serde(default)]
    pub camera: Camera,
    #[serde(default)]
    pub render: RenderSettings,
    /// A frame sequence: frame i is at startTimeOfDay + i·timeIncrement.
    #[serde(default)]
    pub animation: Option<Animation>,
    /// The physically based sky; without it rays that leave the scene see
    /// `render.background` and no atmosphere work is done at all.
    #[serde(default)]
    pub sky: Option<SkySettings>,
    /// The folder mesh paths are relative to: the scene file's folder when
    /// read by [`super::load`], none for a scene parsed from a string.
    #[serde(skip)]
    pub asset_dir: Option<PathBuf>,
}

/// A surface's optical properties (seed report sections 1 to 3).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct Material {
    /// Diffuse reflectance.
    #[serde(default = "defaults::kd")]
    pub kd: Rgb,
    /// Specular (Phong highlight) reflectance.
    #[serde(default)]
    pub ks: Rgb,
    /// Phong exponent.
    #[serde(default)]
    pub shininess: f32,
    /// Fraction of the non-transmitted light taken by the mirror ray.
    #[serde(default)]
    pub reflectivity: f32,
    /// Fraction of light taken by the refracted ray (before Fresnel).
    #[serde(default)]
    pub transparency: f32,
    /// Index of refraction against air (1.0).
    #[serde(default = "defaults::ior")]
    pub refractive_index: f32,
    /// Perturbation of reflected and refracted rays; 0 is a perfect mirror.
    #[serde(default)]
    pub glossiness: f32,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            kd: defaults::kd(),
            ks: [0.0; 3],
            shininess: 0.0,
            reflectivity: 0.0,
            transparency: 0.0,
            refractive_index: defaults::ior(),
            glossiness: 0.0,
        }
    }
}

/// What a node is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum NodeKind {
    /// Only a transform and children.
    #[default]
    Group,
    /// Unit sphere at the origin.
    Sphere,
    /// The box [-1, 1]³.
    Cube,
    /// Capped cylinder of radius 1 about the y axis, y in [-1, 1].
    Cylinder,
    /// The square [-1, 1]² in the y = 0 plane, facing +y.
    Plane,
    /// A triangle mesh from an OBJ file (`mesh`).
    Mesh,
    /// An animated transform: identity before `t0`, its `tra`/`rot`/`sca`
    /// after `t1`, eased in between.
    Keyframe,
}

/// Easing of a keyframe's fraction (easings.net).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Ease {
    #[default]
    Linear,
    EaseInQuad,
    EaseOutQuad,
    EaseInOutQuad,
}

/// A node of the scene hierarchy. Its matrix is T·R·S, and a child's matrix
/// is its parent's times its own.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Node {
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default, rename = "type")]
    pub kind: NodeKind,
    /// Material name; children without one inherit it.
    #[serde(default)]
    pub mat: Option<String>,
    #[serde(default)]
    pub tra: Vec3,
    #[serde(default)]
    pub rot: Rotations,
    #[serde(default)]
    pub sca: Scale,
    #[serde(default)]
    pub children: Vec<Node>,
    /// Mesh nodes: the OBJ file, relative to the scene's folder.
    #[serde(default)]
    pub mesh: Option<String>,
    /// Mesh nodes: interpolate vertex normals (default false: flat faces).
    #[serde(default)]
    pub smooth: Option<bool>,
    /// Keyframe nodes: start time (hours).
    #[serde(default)]
    pub t0: Option<f64>,
    /// Keyframe nodes: end time (hours).
    #[serde(default)]
    pub t1: Option<f64>,
    /// Keyframe nodes: easing (default linear).
    #[serde(default)]
    pub ease: Option<Ease>,
}

/// A point light (seed: `gr.light`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Light {
    pub pos: Vec3,
    #[serde(default = "defaults::light_color")]
    pub color: Rgb,
    /// Attenuation 1 / (c0 + c1·d + c2·d²).
    #[serde(default = "defaults::falloff")]
    pub falloff: [f32; 3],
}

/// A pinhole camera.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct Camera {
    #[serde(default = "defaults::camera_pos")]
    pub pos: Vec3,
    /// View direction; give this or `lookAt`, not both. Default (0, 0, -1).
    #[serde(default)]
    pub dir: Option<Vec3>,
    /// A point to look at; give this or `dir`, not both.
    #[serde(default)]
    pub look_at: Option<Vec3>,
    #[serde(default = "defaults::camera_up")]
    pub up: Vec3,
    /// Vertical field of view in degrees.
    #[serde(default = "defaults::fov")]
    pub fov: f32,
    /// Distance of the plane in focus (depth of field).
    #[serde(default = "defaults::focal_distance")]
    pub focal_distance: f32,
    /// Lens patch side over focal distance; 0 is a pinhole (no blur).
    #[serde(default)]
    pub blur_amount: f32,
}

impl Default for Camera {
    fn default() -> Self {
        Self {
            pos: defaults::camera_pos(),
            dir: None,
            look_at: None,
            up: defaults::camera_up(),
            fov: defaults::fov(),
            focal_distance: defaults::focal_distance(),
            blur_amount: 0.0,
        }
    }
}

/// How the frame is rendered.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct RenderSettings {
    #[serde(default = "defaults::width")]
    pub width: u32,
    #[serde(default = "defaults::height")]
    pub height: u32,
    /// Anti-aliasing grid size n: n×n jittered samples per pixel; 1 is one
    /// ray through the pixel centre.
    #[serde(default = "defaults::aa")]
    pub aa: u32,
    /// Longest chain of reflected/refracted rays after the primary one.
    #[serde(default = "defaults::max_depth")]
    pub max_depth: u32,
    /// What rays that leave the scene see.
    #[serde(default)]
    pub background: Background,
    /// Seed of every random number in the frame.
    #[serde(default)]
    pub seed: u64,
    /// Rays a path takes at its first glossy hit.
    #[serde(default = "defaults::glossy_samples")]
    pub glossy_samples: u32,
    /// With depth of field and `aa` 1: an n×n grid of lens samples.
    #[serde(default = "defaults::dof_samples")]
    pub dof_samples: u32,
    /// Independent passes per pixel; 2 or more give an error estimate.
    #[serde(default = "defaults::passes")]
    pub passes: u32,
    /// Adaptive sampling: a pixel takes passes until the relative standard
    /// error of its luminance is at most this (or below the absolute floor
    /// near black, see [`crate::estimate::Adaptive`]); `passes` is then
    /// unused. None: every pixel takes `passes`.
    #[serde(default)]
    pub target_error: Option<f64>,
    /// With `targetError`: passes every pixel takes [default: 3: with
    /// 2, a 1-degree-of-freedom estimate stops noisy pixels by luck too often].
    #[serde(default)]
    pub min_passes: Option<u32>,
    /// With `targetError`: passes no pixel goes beyond [default: 8].
    #[serde(default)]
    pub max_passes: Option<u32>,
    /// Linear multiplier applied before tone mapping.
    #[serde(default = "defaults::exposure")]
    pub exposure: f32,
    #[serde(default)]
    pub tone_map: ToneMapSettings,
}

impl RenderSettings {
    /// `targetError` with the pass bounds (defaults filled in), if adaptive
    /// sampling is asked for.
    pub fn adaptive(&self) -> Option<(f64, u32, u32)> {
        self.target_error.map(|t| {
            (
                t,
                self.min_passes.unwrap_or_else(defaults::min_passes),
                self.max_passes.unwrap_or_else(defaults::max_passes),
            )
        })
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            width: defaults::width(),
            height: defaults::height(),
            aa: defaults::aa(),
            max_depth: defaults::max_depth(),
            background: Background::default(),
            seed: 0,
            glossy_samples: defaults::glossy_samples(),
            dof_samples: defaults::dof_samples(),
            passes: defaults::passes(),
            target_error: None,
            min_passes: None,
            max_passes: None,
            exposure: defaults::exposure(),
            tone_map: ToneMapSettings::default(),
        }
    }
}

/// The frames of an animation (seed: `gr.animate`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct Animation {
    /// Time of frame 0 [default: the sky's time of day, else 12].
    #[serde(default)]
    pub start_time_of_day: Option<f64>,
    /// Hours between frames.
    pub time_increment: f64,
    pub num_frames: u32,
}

/// How the sky's scattering integral is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum SkyMethod {
    /// Graded view march with a precomputed sun-transmittance table.
    #[default]
    Table,
    /// The seed's midpoint march (8 view segments, 16 light samples).
    Seed,
    /// Converged quadrature, for reference images (slow).
    Reference,
}

/// What colours the sun's light on surfaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum SunLightModel {
    /// The sun's intensity times the transmittance toward the sun.
    #[default]
    Transmittance,
    /// The seed's choice: the sky's colour in the sun's direction.
    SkyColor,
}

/// The dynamic sky (seed report sections 6 and 8).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct SkySettings {
    /// Hours of the day; drives the sun (12 is noon, 18 sunset).
    #[serde(default = "defaults::time_of_day")]
    pub time_of_day: f64,
    /// Solar intensity (the seed's and Scratchapixel's 20).
    #[serde(default = "defaults::sun_intensity")]
    pub sun_intensity: f64,
    #[serde(default)]
    pub method: SkyMethod,
    /// View-ray steps [default: 8 for `seed`, 32 for `table`, 2048 for
    /// `reference`].
    #[serde(default)]
    pub view_samples: Option<u32>,
    /// View-ray steps of the fog integral [default: 16 for `table` (fog
    /// paths are short and nearly level; ACCURACY.md), 2048 for
    /// `reference`; `seed` uses its view count].
    #[serde(default)]
    pub fog_samples: Option<u32>,
    /// Light-ray samples of the `seed` method [default 16].
    #[serde(default)]
    pub light_samples: Option<u32>,
    /// Mie phase asymmetry g.
    #[serde(default = "defaults::mie_g")]
    pub mie_g: f64,
    /// Multiplier of the Mie (aerosol) density; 1 is a clear day.
    #[serde(default = "defaults::turbidity")]
    pub turbidity: f64,
    /// Draw the sun's disc.
    #[serde(default)]
    pub sun_disc: bool,
    /// Look the sky up in a per-frame table (built for the camera's
    /// altitude) instead of integrating it for every ray.
    #[serde(default = "defaults::sky_view")]
    pub sky_view: bool,
    #[serde(default)]
    pub sun_light: SunLightModel,
    /// Aerial perspective in front of surfaces.
    #[serde(default = "defaults::fog")]
    pub fog: bool,
    /// Metres of air per scene unit along fog paths.
    #[serde(default = "defaults::fog_scale")]
    pub fog_scale: f64,
    /// How the `table` method finds the fog: from the per-frame
    /// aerial-perspective table, or by marching every path.
    #[serde(default)]
    pub fog_method: FogMethod,
    /// Reflectance of the planet's ground below the horizon (0: the
    /// ground is black, as before issue 19).
    #[serde(default = "defaults::ground_albedo")]
    pub ground_albedo: Albedo,
}

/// How fog is evaluated under the `table` sky method (the `seed` and
/// `reference` methods always march their own way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum FogMethod {
    /// Looked up in a per-frame aerial-perspective table (ACCURACY.md,
    /// "Fog").
    #[default]
    Table,
    /// Marched along every path (`fogSamples` steps), as before the table.
    March,
}

/// The user parameters of Hable's piecewise power curve (2017).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
pub struct ToneMapSettings {
    /// How much the toe darkens, in [0, 1].
    #[serde(default = "defaults::toe_strength")]
    pub toe_strength: f32,
    /// How far the toe reaches, in [0, 1] (perceptual: raised to 2.2).
    #[serde(default = "defaults::toe_length")]
    pub toe_length: f32,
    /// Extra headroom above the linear section, in stops, [0, 16].
    #[serde(default = "defaults::shoulder_strength")]
    pub shoulder_strength: f32,
    /// How much of the output range the shoulder takes, in [0, 1].
    #[serde(default = "defaults::shoulder_length")]
    pub shoulder_length: f32,
    /// Overshoot of the shoulder past the white point, in [0, 1].
    #[serde(default)]
    pub shoulder_angle: f32,
    /// Power applied to the linear section, in [0.1, 10].
    #[serde(default = "defaults::gamma")]
    pub gamma: f32,
}

impl Default for ToneMapSettings {
    fn default() -> Self {
        Self {
            toe_strength: defaults::toe_strength(),
            toe_length: defaults::toe_length(),
            shoulder_strength: defaults::shoulder_strength(),
            shoulder_length: defaults::shoulder_length(),
            shoulder_angle: 0.0,
            gamma: defaults::gamma(),
        }
    }
}

/// Default values, one function each so that serde and `Default` agree.
pub(crate) mod defaults {
    use super::{Albedo, AmbientLight, Rgb};

    pub fn kd() -> Rgb {
        [0.8, 0.8, 0.8]
    }
    pub fn ior() -> f32 {
        1.5
    }
    pub fn ambient() -> AmbientLight {
        AmbientLight::Constant([0.1, 0.1, 0.1])
    }
    /// Grey 0.1, the ground Bruneton 2017's demo precomputes its sky over
    /// and the dark end of land (0.1-0.25): lit, but not brighter than the
    /// sky it meets (a 0.3 ground is about 5x the noon sky's radiance under
    /// single scattering, and clips at the sky's exposure). A scene with a
    /// ground of its own sets its kd here.
    pub fn ground_albedo() -> Albedo {
        Albedo([0.1; 3])
    }
    pub fn light_color() -> Rgb {
        [1.0, 1.0, 1.0]
    }
    pub fn falloff() -> [f32; 3] {
        [1.0, 0.0, 0.0]
    }
    pub fn camera_pos() -> [f32; 3] {
        [0.0, 0.0, 10.0]
    }
    pub fn camera_up() -> [f32; 3] {
        [0.0, 1.0, 0.0]
    }
    pub fn fov() -> f32 {
        50.0
    }
    pub fn width() -> u32 {
        512
    }
    pub fn height() -> u32 {
        512
    }
    pub fn aa() -> u32 {
        3
    }
    pub fn max_depth() -> u32 {
        8
    }
    pub fn exposure() -> f32 {
        1.0
    }
    pub fn glossy_samples() -> u32 {
        4
    }
    pub fn dof_samples() -> u32 {
        3
    }
    pub fn passes() -> u32 {
        2
    }
    pub fn min_passes() -> u32 {
        3
    }
    pub fn max_passes() -> u32 {
        8
    }
    pub fn focal_distance() -> f32 {
        10.0
    }
    pub fn toe_strength() -> f32 {
        0.5
    }
    pub fn toe_length() -> f32 {
        0.5
    }
    pub fn shoulder_strength() -> f32 {
        2.0
    }
    pub fn shoulder_length() -> f32 {
        0.5
    }
    pub fn gamma() -> f32 {
        1.0
    }
    pub fn time_of_day() -> f64 {
        12.0
    }
    pub fn sun_intensity() -> f64 {
        20.0
    }
    pub fn mie_g() -> f64 {
        0.76
    }
    pub fn turbidity() -> f64 {
        1.0
    }
    pub fn fog() -> bool {
        true
    }
    pub fn sky_view() -> bool {
        false
    }
    pub fn fog_scale() -> f64 {
        1.0
    }
}
