//! The planet's ground: what a ray that meets the planet below the horizon
//! sees there (issue 19), as in Bruneton's (2017) and Hillaire's (2020)
//! models, with single scattering.
//!
//! A ground point g of albedo ρ reflects, as a Lambertian surface,
//!
//! L(g) = ρ/π · (E_sun + E_sky(μ)),
//!
//! where μ is the cosine of the sun's zenith angle at g,
//! E_sun = I·T(g → sun)·f·max(μ, 0) the sun's irradiance through the air
//! (f the visible fraction of its disc), and E_sky(μ) the sky's: its
//! radiance over the hemisphere above g, weighted by cos θ. The air is
//! spherically symmetric, so E_sky depends on μ alone; it is tabulated
//! once per sky at sun elevations 1° apart from −20° to 20°, where it
//! changes by orders of magnitude, and 5° apart above, and interpolated in
//! its logarithm (below −20° it is 0: single scattering leaves nothing
//! there). The eye sees T(eye → g)·L(g) plus the light
//! scattered in front of it. One bounce: the ground lights neither the air
//! nor itself.
//!
//! A scene surface gets the same light: the sun's term through
//! `sunlight` and the sky's through [`super::SkyIrradiance`] when
//! `ambientLight` is `"sky"`. A scene ground of kd = ρ therefore meets
//! the planet's ground at its edge without a seam (scenes/README.md).

use std::f64::consts::PI;

use glam::DVec3;
use rayon::prelude::*;

use super::atmosphere::{Atmosphere, PLANET_RADIUS};
use super::grid;
use super::integrate::{Method, ScatterSums, scatter_sums};
use super::sun::visible_fraction;
use super::transmittance::TransmittanceTable;

/// The sky-irradiance table's sun elevations (degrees): 1° apart from
/// the lowest to [`FINE_TOP`], then [`COARSE_STEP`] apart to 90°.
const LOWEST: f64 = -20.0;
const FINE_TOP: f64 = 20.0;
const COARSE_STEP: f64 = 5.0;
const FINE_NODES: usize = (FINE_TOP - LOWEST) as usize;
const NODES: usize = FINE_NODES + ((90.0 - FINE_TOP) / COARSE_STEP) as usize + 1;
/// Elevation rows (squared spacing, dense at the horizon, where the sky is
/// brightest) and azimuths over half the sky (it is symmetric about the
/// sun's vertical plane) of the hemisphere quadrature.
const ROWS: usize = 24;
const AZIMUTHS: usize = 16;
/// How the table's sky is integrated: the table method (0.2% from the
/// converged sky, ACCURACY.md), whatever the scene's.
const METHOD: Method = Method::Table { view: 32 };
/// Floor under irradiance before taking logarithms.
const TINY: f64 = 1e-30;

/// The light of the planet's ground under one atmosphere.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundLight {
    albedo: DVec3,
    /// ln(E_sky + TINY) at the table's sun elevations.
    log_sky: Vec<DVec3>,
}

impl GroundLight {
    /// The ground of `albedo` under `atm` (its sky table built now, on the
    /// current rayon pool: about 21,000 sky rays).
    pub fn new(atm: &Atmosphere, albedo: DVec3) -> Self {
        let log_sky = (0..NODES)
            .into_par_iter()
            .map(|i| {
                let e = node_elevation(i);
                let e_sky = hemisphere_irradiance(atm, e);
                DVec3::new(
                    libm::log(e_sky.x + TINY),
                    libm::log(e_sky.y + TINY),
                    libm::log(e_sky.z + TINY),
                )
            })
            .collect();
        Self { albedo, log_sky }
    }

    /// The sky's irradiance on level ground with the sun at elevation
    /// `elevation` (radians), from the table.
    pub fn sky_irradiance(&self, elevation: f64) -> DVec3 {
        let degrees = elevation.to_degrees();
        if !(degrees >= LOWEST) {
            return DVec3::ZERO;
        }
        let x = if degrees < FINE_TOP {
            degrees - LOWEST
        } else {
            FINE_NODES as f64 + (degrees - FINE_TOP) / COARSE_STEP
        }
        .clamp(0.0, (NODES - 1) as f64);
        let i = (x as usize).min(NODES - 2);
        let ln = catmull_rom(&self.log_sky, i, x - i as f64);
        (DVec3::new(libm::exp(ln.x), libm::exp(ln.y), libm::exp(ln.z)) - DVec3::splat(TINY))
            .max(DVec3::ZERO)
    }

    /// Radiance leaving the ground at planet-centred point `g` (on the
    /// sphere) with the sun in unit direction `sun`.
    pub fn radiance(&self, atm: &Atmosphere, g: DVec3, sun: DVec3) -> DVec3 {
        let mu = (g.dot(sun) / g.length()).clamp(-1.0, 1.0);
        let elevation = libm::asin(mu);
        let fraction = visible_fraction(elevation);
        let e_sun = if fraction > 0.0 && mu > 0.0 {
            let depth = TransmittanceTable::shared().lookup(PLANET_RADIUS, mu);
            atm.sun_intensity * atm.transmittance(depth) * (fraction * mu)
        } else {
            DVec3::ZERO
        };
        self.albedo / PI * (e_sun + self.sky_irradiance(elevation))
    }

    /// Adds to `sums` (a ray from planet-centred `p` toward `d`) the
    /// ground it ends on, seen through the air: T(p → g)·L(g). Sums of a
    /// ray that meets no ground are left as they are.
    pub fn add_seen(
        &self,
        sums: &mut ScatterSums,
        atm: &Atmosphere,
        p: DVec3,
        d: DVec3,
        sun: DVec3,
    ) {
        if let Some(t) = sums.ground_distance {
            let seen = atm.transmittance(sums.view_depth) * self.radiance(atm, p + d * t, sun);
            sums.ground = seen.max(DVec3::ZERO);
        }
    }
}

/// The Catmull-Rom spline through `nodes` between nodes `i` and `i + 1`
/// at fraction `w` (end nodes repeated): on these smooth logarithms a
/// tenth of linear interpolation's error.
fn catmull_rom(nodes: &[DVec3], i: usize, w: f64) -> DVec3 {
    let at = |k: isize| nodes[k.clamp(0, nodes.len() as isize - 1) as usize];
    let i = i as isize;
    let (p0, p1, p2, p3) = (at(i - 1), at(i), at(i + 1), at(i + 2));
    let (w2, w3) = (w * w, w * w * w);
    0.5 * (2.0 * p1
        + (p2 - p0) * w
        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * w2
        + (3.0 * p1 - p0 - 3.0 * p2 + p3) * w3)
}

/// Sun elevation (radians) at node `i` of the table.
fn node_elevation(i: usize) -> f64 {
    let degrees = if i <= FINE_NODES {
        LOWEST + i as f64
    } else {
        FINE_TOP + COARSE_STEP * (i - FINE_NODES) as f64
    };
    degrees.to_radians()
}

/// E_sky on level ground with the sun at `elevation`: the midpoint rule on
/// the cells of the squared-elevation grid ([`super::grid`]) over half the
/// sky, each weighted by its exact cosine-weighted solid angle (so a
/// uniform sky of radiance L gives πL exactly).
fn hemisphere_irradiance(atm: &Atmosphere, elevation: f64) -> DVec3 {
    let p = DVec3::new(0.0, PLANET_RADIUS, 0.0);
    let sun = DVec3::new(0.0, libm::sin(elevation), libm::cos(elevation));
    let mut sum = DVec3::ZERO;
    for row in grid::rows(ROWS) {
        let e = row.middle;
        let (d_phi, azimuths) = grid::azimuths(AZIMUTHS, PI);
        // Both halves of the sky, by its symmetry.
        let weight = row.projected_solid_angle() * d_phi * 2.0;
        for phi in azimuths {
            let d = DVec3::new(
                libm::sin(phi) * libm::cos(e),
                libm::sin(e),
                libm::cos(phi) * libm::cos(e),
            );
            let radiance = scatter_sums(atm, METHOD, p, 0.0, d, f64::INFINITY, sun)
                .map_or(DVec3::ZERO, |s| s.radiance(atm, d.dot(sun)));
            sum += radiance * weight;
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn atm() -> Atmosphere {
        Atmosphere::new(1.0, 0.76, 20.0)
    }

    /// Between nodes the table is within 1% (0.6% at worst, just above
    /// 20° where the nodes thin out), or a millionth of noon's where the
    /// sky is all but dark.
    #[test]
    fn the_table_matches_the_quadrature_between_its_nodes() {
        let atm = atm();
        let ground = GroundLight::new(&atm, DVec3::ONE);
        let noon = hemisphere_irradiance(&atm, FRAC_PI_2);
        for e_deg in [45.3f64, 22.5, 10.7, 3.1, 0.4, -0.5, -2.5, -7.7, -15.5] {
            let e = e_deg.to_radians();
            let (table, exact) = (ground.sky_irradiance(e), hemisphere_irradiance(&atm, e));
            for c in 0..3 {
                let error = (table[c] - exact[c]).abs();
                assert!(
                    error < (0.01 * exact[c]).max(1e-6 * noon[c]),
                    "{e_deg}° channel {c}: {} vs {}",
                    table[c],
                    exact[c]
                );
            }
        }
    }

    #[test]
    fn sky_irradiance_falls_with_the_sun_and_vanishes_in_the_night() {
        let ground = GroundLight::new(&atm(), DVec3::ONE);
        let y = |e: f64| ground.sky_irradiance(e.to_radians()).y;
        assert!(y(60.0) > y(20.0) && y(20.0) > y(5.0) && y(5.0) > y(0.0) && y(0.0) > y(-6.0));
        assert!(y(-12.0) < 0.01 * y(60.0));
        assert_eq!(ground.sky_irradiance((-25f64).to_radians()), DVec3::ZERO);
        assert!(ground.sky_irradiance(f64::NAN) == DVec3::ZERO);
    }

    #[test]
    fn a_black_ground_reflects_nothing_and_a_lit_one_is_finite() {
        let atm = atm();
        let sun = DVec3::new(0.0, 0.5, 0.75f64.sqrt());
        let g = DVec3::new(1000.0, PLANET_RADIUS, -5000.0).normalize() * PLANET_RADIUS;
        let black = GroundLight::new(&atm, DVec3::ZERO);
        assert_eq!(black.radiance(&atm, g, sun), DVec3::ZERO);
        let grey = GroundLight::new(&atm, DVec3::splat(0.3));
        let l = grey.radiance(&atm, g, sun);
        assert!(l.is_finite() && l.min_element() > 0.0);
        // The sun's share dominates in daylight: the sky adds 10-30%.
        let sky_only = 0.3 / PI * grey.sky_irradiance(libm::asin(g.normalize().dot(sun)));
        assert!(sky_only.y < 0.5 * l.y, "{sky_only} of {l}");
    }
}
