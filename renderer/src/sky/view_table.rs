//! A per-frame table of the sky seen from one altitude, so that a pixel's
//! sky costs a lookup rather than an integral (after Hillaire 2020's
//! sky-view table).
//!
//! The table holds, for 192 azimuths × 108 elevations, the scattering sums
//! before the phase functions ([`ScatterSums`]); a lookup interpolates
//! their logarithms bilinearly (interpolating radiance itself errs by tens
//! of percent in twilight) and applies the exact Rayleigh and Mie phase
//! functions for the view's angle to the sun, so the sharp Mie peak is not
//! smeared by the table. Elevation rows are spaced as the square of the
//! elevation, dense at the horizon where the sky changes fastest, and the
//! horizon itself lies between two rows that are never interpolated
//! across (above it rays reach space, below it the ground).

use std::f64::consts::{FRAC_PI_2, PI};

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::atmosphere::{Atmosphere, PLANET_RADIUS};
use super::integrate::{Method, ScatterSums, scatter_sums};

const AZIMUTHS: usize = 192;
/// Rows per half (above and below the horizon).
const HALF_ROWS: usize = 54;
/// Floor under the sums before taking logarithms.
const TINY: f64 = 1e-30;

/// The table of one frame's sky.
#[derive(Debug, Clone)]
pub struct SkyViewTable {
    /// ln(sum + TINY), Rayleigh then Mie, row-major: row (0 = zenith side of
    /// the upper half ... ) then azimuth.
    log_rayleigh: Vec<Vec3>,
    log_mie: Vec<Vec3>,
}

/// The direction of azimuth `phi` and elevation `e` (radians): the
/// convention of `dusk-render sky` (φ = 0 looks along −Z).
fn direction(phi: f64, e: f64) -> DVec3 {
    DVec3::new(
        libm::sin(phi) * libm::cos(e),
        libm::sin(e),
        -libm::cos(phi) * libm::cos(e),
    )
}

/// Elevation of row `k` of a half (0 nearest the horizon), unsigned.
fn row_elevation(k: usize) -> f64 {
    let u = (k as f64 + 0.5) / HALF_ROWS as f64;
    FRAC_PI_2 * u * u
}

impl SkyViewTable {
    /// Builds the table for an eye at altitude `h` (metres) with the sun in
    /// direction `sun`, on the current rayon pool.
    pub fn build(atm: &Atmosphere, method: Method, h: f64, sun: DVec3) -> Self {
        let p = DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
        let cells: Vec<(Vec3, Vec3)> = (0..2 * HALF_ROWS * AZIMUTHS)
            .into_par_iter()
            .map(|i| {
                let (row, a) = (i / AZIMUTHS, i % AZIMUTHS);
                let phi = -PI + 2.0 * PI * (a as f64 + 0.5) / AZIMUTHS as f64;
                let e = if row < HALF_ROWS {
                    row_elevation(row)
                } else {
                    -row_elevation(row - HALF_ROWS)
                };
                let s = scatter_sums(atm, method, p, h, direction(phi, e), f64::INFINITY, sun)
                    .unwrap_or_default();
                let ln = |v: DVec3| (v + DVec3::splat(TINY)).as_vec3().map(libm::logf);
                (ln(s.rayleigh), ln(s.mie))
            })
            .collect();
        let (log_rayleigh, log_mie) = cells.into_iter().unzip();
        Self {
            log_rayleigh,
            log_mie,
        }
    }

    /// The scattering sums toward unit direction `d`.
    pub fn sums(&self, d: DVec3) -> ScatterSums {
        let e = libm::asin(d.y.clamp(-1.0, 1.0));
        let phi = libm::atan2(d.x, -d.z);
        // Fractional row within the half the direction is in.
        let half = if e >= 0.0 { 0 } else { HALF_ROWS };
        let fr = ((e.abs() / FRAC_PI_2).sqrt() * HALF_ROWS as f64 - 0.5)
            .clamp(0.0, (HALF_ROWS - 1) as f64);
        let fa = (phi + PI) / (2.0 * PI) * AZIMUTHS as f64 - 0.5;
        let (r0, wr) = (fr.floor() as usize, (fr - fr.floor()) as f32);
        let r1 = (r0 + 1).min(HALF_ROWS - 1);
        let a_floor = fa.floor();
        let wa = (fa - a_floor) as f32;
        let a0 = (a_floor as isize).rem_euclid(AZIMUTHS as isize) as usize;
        let a1 = (a0 + 1) % AZIMUTHS;
        let at = |table: &[Vec3], r: usize, a: usize| table[(half + r) * AZIMUTHS + a];
        let lerp = |table: &[Vec3]| {
            let top = at(table, r0, a0).lerp(at(table, r0, a1), wa);
            let bottom = at(table, r1, a0).lerp(at(table, r1, a1), wa);
            let ln = top.lerp(bottom, wr);
            (ln.map(libm::expf).as_dvec3() - DVec3::splat(TINY)).max(DVec3::ZERO)
        };
        ScatterSums {
            rayleigh: lerp(&self.log_rayleigh),
            mie: lerp(&self.log_mie),
            view_depth: Default::default(),
        }
    }

    /// Sky radiance toward unit direction `d` with the sun along `sun`.
    pub fn radiance(&self, atm: &Atmosphere, d: DVec3, sun: DVec3) -> DVec3 {
        self.sums(d).radiance(atm, d.dot(sun))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sky::integrate::scatter;

    #[test]
    fn lookups_match_direct_evaluation() {
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let method = Method::Table { view: 32 };
        for sun_e in [60f64, 10.0, 2.0] {
            let sun = direction(0.3, sun_e.to_radians());
            let table = SkyViewTable::build(&atm, method, 1.0, sun);
            let p = DVec3::new(0.0, PLANET_RADIUS + 1.0, 0.0);
            let mut worst: f64 = 0.0;
            for a in 0..13 {
                for e in [0.7f64, 3.0, 10.0, 30.0, 70.0] {
                    let d = direction(f64::from(a) * 0.5 - 3.0, e.to_radians());
                    let direct = scatter(&atm, method, p, 1.0, d, f64::INFINITY, sun).inscatter;
                    let looked = table.radiance(&atm, d, sun);
                    let l = |c: DVec3| 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
                    worst = worst.max((l(looked) / l(direct) - 1.0).abs());
                }
            }
            assert!(worst < 0.01, "sun {sun_e}°: worst {worst}");
        }
    }

    #[test]
    fn below_the_horizon_and_at_the_poles() {
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let sun = direction(0.0, 0.2);
        let t = SkyViewTable::build(&atm, Method::Table { view: 16 }, 1.0, sun);
        for d in [
            DVec3::Y,
            -DVec3::Y,
            DVec3::new(1.0, -1e-6, 0.0).normalize(),
            DVec3::new(0.0, 0.0, 1.0),
        ] {
            let l = t.radiance(&atm, d, sun);
            assert!(l.is_finite() && l.min_element() >= 0.0, "{d}: {l}");
        }
    }
}
