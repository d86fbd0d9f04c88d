//! The dynamic sky: Nishita single scattering (Rayleigh + Mie) over a
//! spherical planet, the sun by time of day, the sunlight it sends, and the
//! same scattering as fog in front of surfaces (seed report sections 6
//! and 8).
//!
//! ```json
//! "sky": { "timeOfDay": 17.0, "method": "table", "turbidity": 1, "fog": true, "fogScale": 10 }
//! ```
//!
//! Below the horizon rays meet the planet's ground ([`GroundLight`],
//! `groundAlbedo`), and with `"ambientLight": "sky"` surfaces are lit by
//! the frame's sky ([`SkyIrradiance`]).
//!
//! The scene origin is on the ground; scene units are metres of altitude.
//! [`SkyModel`] is built once per scene; [`FrameSky`] once per frame time
//! (the sun's direction and light). A scene without `sky` builds neither
//! and never calls into this module.

mod aerial;
mod atmosphere;
mod fast;
pub mod fog_study;
mod grid;
mod ground;
mod integrate;
mod irradiance;
mod phase;
pub mod study;
mod sun;
mod transmittance;
mod view_table;

use std::sync::Arc;

use glam::{DVec3, Vec3};

pub use aerial::{AerialTable, FogExtent};
pub use atmosphere::{Atmosphere, PLANET_RADIUS, TOP_RADIUS};
pub use ground::GroundLight;
pub use integrate::{Method, Scatter, ScatterSums, scatter, scatter_sums};
pub use irradiance::SkyIrradiance;
pub use phase::{cornette_shanks, rayleigh};
pub use sun::{
    COS_SUN_ANGULAR_RADIUS, SUN_ANGULAR_RADIUS, sun_direction, sunlight, visible_fraction,
};
pub use transmittance::{TransmittanceTable, optical_depth_to_top, optical_depth_to_top_with};

pub use view_table::SkyViewTable;

use crate::scene::{FogMethod, SkyMethod, SkySettings, SunLightModel};

/// Default view steps of the fog integral with the `table` method: fog
/// paths are short and nearly level, and 16 graded steps keep its
/// in-scattered light within 1.1% (daylight, worst path) of the converged
/// value at 0.57× the cost of 32 (`dusk-render fog-convergence`,
/// ACCURACY.md).
pub const FOG_SAMPLES: u32 = 16;

/// A scene's sky, ready for any frame time.
#[derive(Debug, Clone, PartialEq)]
pub struct SkyModel {
    pub atmosphere: Atmosphere,
    pub method: Method,
    /// The fog integral's method: the same with fewer view steps.
    pub fog_method: Method,
    /// Look fog up in a per-frame aerial-perspective table (the `table`
    /// method's default), marching only what the table defers.
    pub fog_table: bool,
    /// Look the sky up in a per-frame table instead of integrating it per
    /// ray (fog is always integrated).
    pub sky_view: bool,
    pub sun_disc: bool,
    pub sun_light: SunLightModel,
    pub fog: bool,
    pub fog_scale: f64,
    /// The planet's ground, unless its albedo is 0 (a black ground, as
    /// before issue 19, costs nothing).
    pub ground: Option<Arc<GroundLight>>,
    /// Whether frames project their sky's irradiance for surfaces
    /// (`"ambientLight": "sky"`); see [`SkyModel::with_sky_light`].
    pub sky_light: bool,
}

impl SkyModel {
    pub fn new(s: &SkySettings) -> Self {
        let method = match s.method {
            SkyMethod::Seed => Method::Seed {
                view: s.view_samples.unwrap_or(8),
                light: s.light_samples.unwrap_or(16),
            },
            SkyMethod::Table => Method::Table {
                view: s.view_samples.unwrap_or(32),
            },
            SkyMethod::Reference => Method::Reference {
                view: s.view_samples.unwrap_or(2048),
            },
        };
        let fog_method = match method {
            Method::Seed { light, .. } => Method::Seed {
                view: s.fog_samples.unwrap_or(s.view_samples.unwrap_or(8)),
                light,
            },
            Method::Table { .. } => Method::Table {
                view: s.fog_samples.unwrap_or(FOG_SAMPLES),
            },
            Method::Reference { .. } => Method::Reference {
                view: s.fog_samples.unwrap_or(2048),
            },
        };
        // Build the shared table now, not inside the first pixel (the
        // ground's light reads it whatever the method).
        TransmittanceTable::shared();
        let atmosphere = Atmosphere::new(s.turbidity, s.mie_g, s.sun_intensity);
        let albedo = glam::Vec3::from(s.ground_albedo.0).as_dvec3();
        Self {
            atmosphere,
            method,
            fog_method,
            fog_table: matches!(method, Method::Table { .. }) && s.fog_method == FogMethod::Table,
            sky_view: s.sky_view,
            sun_disc: s.sun_disc,
            sun_light: s.sun_light,
            fog: s.fog,
            fog_scale: s.fog_scale,
            ground: (albedo != DVec3::ZERO)
                .then(|| Arc::new(GroundLight::new(&atmosphere, albedo))),
            sky_light: false,
        }
    }

    /// The model with its frames' sky irradiance projected (`on`) or not.
    pub fn with_sky_light(mut self, on: bool) -> Self {
        self.sky_light = on;
        self
    }

    /// The sky of a frame: [`SkyModel::at`], with the fog's
    /// aerial-perspective table built for the frame's `extent` if the
    /// model has fog and uses the table.
    pub fn frame(&self, time_of_day: f64, eye_altitude: f64, extent: FogExtent) -> FrameSky {
        let mut sky = self.at(time_of_day, eye_altitude);
        if self.fog && self.fog_table {
            let table = AerialTable::build(&self.atmosphere, sky.sun, extent);
            sky.aerial = Some(Arc::new(table));
        }
        sky
    }

    /// The sky at a frame time, for an eye at `eye_altitude` metres (the
    /// altitude the sky-view table is built for); fog is marched.
    pub fn at(&self, time_of_day: f64, eye_altitude: f64) -> FrameSky {
        let sun = sun_direction(time_of_day);
        let eye = eye_altitude.max(0.0);
        let ground = DVec3::new(0.0, PLANET_RADIUS, 0.0);
        let light = match self.sun_light {
            SunLightModel::Transmittance => sunlight(&self.atmosphere, sun, 0.0),
            SunLightModel::SkyColor => {
                let fraction = visible_fraction(libm::asin(sun.y.clamp(-1.0, 1.0)));
                scatter(
                    &self.atmosphere,
                    self.method,
                    ground,
                    0.0,
                    sun,
                    f64::INFINITY,
                    sun,
                )
                .inscatter
                    * fraction
            }
        };
        let view = self.sky_view.then(|| {
            Arc::new(SkyViewTable::build_over(
                &self.atmosphere,
                self.method,
                eye,
                sun,
                self.ground.clone(),
            ))
        });
        let toward_sun = self
            .atmosphere
            .transmittance(optical_depth_to_top(PLANET_RADIUS + eye, sun.y));
        let mut frame = FrameSky {
            model: self.clone(),
            sun,
            sun_light: light.as_vec3(),
            view,
            aerial: None,
            toward_sun,
            irradiance: None,
        };
        if self.sky_light {
            let eye_point = glam::Vec3::new(0.0, eye as f32, 0.0);
            let sky = &frame;
            let irradiance = SkyIrradiance::project(|d| {
                sky.arriving(eye_point, d.as_vec3(), false, None).as_dvec3()
            });
            frame.irradiance = Some(irradiance);
        }
        frame
    }
}

/// The sky of one frame.
#[derive(Debug, Clone)]
pub struct FrameSky {
    pub model: SkyModel,
    /// Unit direction toward the sun.
    pub sun: DVec3,
    /// Colour of the sun as a distant light on surfaces.
    pub sun_light: Vec3,
    /// The sky-view table, if the model uses one.
    pub view: Option<Arc<SkyViewTable>>,
    /// The fog's aerial-perspective table, if the frame has one.
    pub aerial: Option<Arc<AerialTable>>,
    /// Transmittance from the eye toward the sun (for the sun's disc).
    toward_sun: DVec3,
    /// The sky's irradiance for surfaces, if the model projects it.
    pub irradiance: Option<SkyIrradiance>,
}

/// The sky a pixel's camera rays see where the sky-view table does not
/// hold it (its guarded cells, near the earth's shadow and the planet's
/// limb: from sunset on, their integrations took a fifth of a cityscape
/// frame's time). An integration costs as much as some 25 lookups, so a
/// pixel's camera rays share one, at the pixel's centre: a pixel shows the
/// mean of the sky over its footprint, and where the sky changes linearly
/// across it (near the horizon in twilight by up to 5% over a pixel of the
/// cityscape's 0.09°) the centre's value is that mean, to second order,
/// while any one ray's would be off by half the change. The pixel still
/// depends on nothing but its own position. Only the sky above the
/// horizontal is shared: below it, toward the planet's limb, the sky
/// brightens into a band so thin and steep that its pixels need every ray
/// (sharing there moved them by up to 45 levels of 8 bits). Rays on the
/// sun's disc, whose light follows the transmittance along each ray, and
/// rays of other kinds (reflections, and every ray of a scene without a
/// table) are integrated one by one as well.
#[derive(Debug, Clone, Copy)]
pub struct PixelSky {
    /// The direction through the pixel's centre.
    centre: Vec3,
    /// Once integrated: the centre's sky as [`FrameSky::integrate`] gives
    /// it (`None` inside where its ray meets no air).
    seen: Option<Option<(DVec3, DVec3, bool)>>,
}

impl PixelSky {
    /// The sky of the pixel whose centre is seen along unit `centre`.
    pub fn new(centre: Vec3) -> Self {
        Self { centre, seen: None }
    }
}

impl FrameSky {
    /// Planet-centred position and altitude of a scene point (altitude
    /// clamped at the ground).
    fn locate(origin: Vec3) -> (DVec3, f64) {
        let h = f64::from(origin.y).max(0.0);
        (
            DVec3::new(f64::from(origin.x), PLANET_RADIUS + h, f64::from(origin.z)),
            h,
        )
    }

    /// Radiance of the sky seen along a ray leaving the scene: the sky, or
    /// below the horizon the planet's ground through the air, plus the
    /// sun's disc if the model draws it. With the sky-view table, rays see
    /// the sky of the eye's altitude (within a scene of tens of metres the
    /// difference is far below the table's accuracy), except where the
    /// table does not hold it (see [`SkyViewTable::sums`]); otherwise the
    /// ray's own origin is used.
    pub fn radiance(&self, origin: Vec3, dir: Vec3) -> Vec3 {
        self.arriving(origin, dir, self.model.sun_disc, None)
    }

    /// [`FrameSky::radiance`] for a camera ray of the pixel whose directly
    /// integrated sky is kept in `pixel` (see [`PixelSky`]).
    pub fn radiance_in_pixel(&self, origin: Vec3, dir: Vec3, pixel: &mut PixelSky) -> Vec3 {
        self.arriving(origin, dir, self.model.sun_disc, Some(pixel))
    }

    /// Sky light on a surface of unit normal `n` and reflectance 1 (E/π),
    /// or 0 if the model does not project it.
    #[inline]
    pub fn ambient(&self, n: Vec3) -> Vec3 {
        self.irradiance.map_or(Vec3::ZERO, |e| e.ambient(n))
    }

    /// [`FrameSky::radiance`], with the sun's disc only if `disc`, and the
    /// directly integrated sky shared through `pixel` where given.
    fn arriving(&self, origin: Vec3, dir: Vec3, disc: bool, pixel: Option<&mut PixelSky>) -> Vec3 {
        let d = dir.as_dvec3();
        let atm = &self.model.atmosphere;
        let (p, h) = Self::locate(origin);
        let looked_up = self.view.as_ref().and_then(|table| table.sums(h, d));
        let seen = match (looked_up, pixel) {
            (Some(sums), _) => Some((
                sums.radiance(atm, d.dot(self.sun)),
                self.toward_sun,
                d.y < 0.0 && sums.ground != DVec3::ZERO,
            )),
            (None, Some(pixel)) if self.shares(pixel, d) => *pixel
                .seen
                .get_or_insert_with(|| self.integrate(p, h, pixel.centre.as_dvec3())),
            (None, _) => self.integrate(p, h, d),
        };
        let Some((mut l, toward, on_ground)) = seen else {
            return Vec3::ZERO;
        };
        if disc && !on_ground && d.dot(self.sun) > COS_SUN_ANGULAR_RADIUS {
            let solid_angle = std::f64::consts::PI * SUN_ANGULAR_RADIUS * SUN_ANGULAR_RADIUS;
            l += atm.sun_intensity / solid_angle * toward;
        }
        finite(l)
    }

    /// Whether a camera ray toward `d` in a cell the table does not hold
    /// takes its pixel's shared sky ([`PixelSky`]).
    fn shares(&self, pixel: &PixelSky, d: DVec3) -> bool {
        self.view.is_some()
            && d.y > 0.0
            && pixel.centre.y > 0.0
            && d.dot(self.sun) <= COS_SUN_ANGULAR_RADIUS
    }

    /// The sky toward `d` from planet-centred `p` (altitude `h`),
    /// integrated: its radiance without the disc, the transmittance toward
    /// the sun along it, and whether it ends on the ground; `None` where
    /// the ray meets no air.
    fn integrate(&self, p: DVec3, h: f64, d: DVec3) -> Option<(DVec3, DVec3, bool)> {
        let atm = &self.model.atmosphere;
        let mut sums = scatter_sums(atm, self.model.method, p, h, d, f64::INFINITY, self.sun)?;
        if let Some(ground) = &self.model.ground {
            ground.add_seen(&mut sums, atm, p, d, self.sun);
        }
        Some((
            sums.radiance(atm, d.dot(self.sun)),
            atm.transmittance(sums.view_depth),
            sums.ground_distance.is_some(),
        ))
    }

    /// Aerial perspective over the first `t` scene units of a ray: the
    /// colour `surface` seen at that distance becomes
    /// surface · T(0, t) + inscatter(0, t), from the frame's
    /// aerial-perspective table where it holds the path, else marched.
    pub fn fog(&self, origin: Vec3, dir: Vec3, t: f32, surface: Vec3) -> Vec3 {
        let (p, h) = Self::locate(origin);
        let (d, distance) = (dir.as_dvec3(), f64::from(t) * self.model.fog_scale);
        let looked_up = self
            .aerial
            .as_ref()
            .and_then(|table| table.fog(p, h, d, distance));
        let s = looked_up.unwrap_or_else(|| {
            let method = if self.aerial.is_some() {
                deferred_fog_method(self.model.fog_method)
            } else {
                self.model.fog_method
            };
            scatter(&self.model.atmosphere, method, p, h, d, distance, self.sun)
        });
        finite(surface.as_dvec3() * s.transmittance + s.inscatter)
    }
}

/// How the paths an aerial-perspective table defers are marched: with
/// twice the fog's steps. They are few (past the table's reach, or
/// twilight paths climbing out of the earth's shadow) and the hardest
/// (long), so this costs little and keeps the table's twilight error
/// within the 16-step march's (ACCURACY.md, "Fog").
pub fn deferred_fog_method(fog: Method) -> Method {
    match fog {
        Method::Table { view } => Method::Table {
            view: view.saturating_mul(2),
        },
        other => other,
    }
}

/// Rec. 709 luminance of a linear RGB radiance.
pub(crate) fn luminance(c: DVec3) -> f64 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Radiance as f32, with any non-finite component (a bug) as 0.
fn finite(v: DVec3) -> Vec3 {
    let v = v.as_vec3();
    Vec3::select(v.is_finite_mask(), v.max(Vec3::ZERO), Vec3::ZERO)
}

#[cfg(test)]
mod tests;
