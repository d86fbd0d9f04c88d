//! A per-frame table of the sky seen from one altitude, so that a pixel's
//! sky costs a lookup rather than an integral (after Hillaire 2020's
//! sky-view table).
//!
//! The table holds, for 192 azimuths × 108 elevations, the scattering sums
//! before the phase functions ([`ScatterSums`]), and below the limb the
//! planet's ground seen through the air ([`GroundLight`]); a lookup interpolates
//! their logarithms bilinearly (interpolating radiance itself errs by tens
//! of percent in twilight) and applies the exact Rayleigh and Mie phase
//! functions for the view's angle to the sun, so the sharp Mie peak is not
//! smeared by the table. Elevation rows are spaced as the square of the
//! elevation, dense at the horizon where the sky changes fastest, and the
//! horizon itself lies between two rows that are never interpolated
//! across (above it rays reach space, below it the ground).
//!
//! In twilight the sums change by orders of magnitude across the earth's
//! shadow, within a cell or two, where no interpolation is good (up to
//! 100% off). So the build checks every cell, and a cell's lookups are
//! integrated directly instead if its corners differ by more than
//! [`MAX_CORNER_RATIO`] (the shadow's edge may cross it anywhere), or if
//! the table misses the sums integrated at the cell's centre, where
//! interpolation is least informed, by more than [`GUARD_TOLERANCE`].
//! Above the horizon in daylight no cell needs that; at sunset and in
//! twilight 10–20% of the table does, and just below the horizon (rays
//! meeting the ground at distances that change fast) the first rows
//! always do.

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::atmosphere::{Atmosphere, PLANET_RADIUS};
use super::fast;
use super::ground::GroundLight;
use super::integrate::{Method, ScatterSums, scatter_sums};

const AZIMUTHS: usize = 192;
/// Rows per half (above and below the horizon).
const HALF_ROWS: usize = 54;
/// Floor under the sums before taking logarithms.
const TINY: f64 = 1e-30;
/// Largest relative error of a cell's interpolated sums at its centre, per
/// colour channel, before the cell's lookups are integrated directly.
const GUARD_TOLERANCE: f64 = 0.005;
/// Channels that carry less than this share of a sum's luminance are not
/// held to the tolerance (they cannot change the colour visibly).
const GUARD_FLOOR: f64 = 1e-3;
/// Beyond the planet's limb as seen from the higher of two altitudes, how
/// far (radians, 0.1°) the sky of one still stands for the other's.
const HORIZON_MARGIN: f64 = 0.1 * PI / 180.0;
/// Largest ratio between the luminances of a sum at a cell's corners for
/// which its interpolation is trusted.
const MAX_CORNER_RATIO: f64 = 4.0;

/// The table of one frame's sky.
#[derive(Debug, Clone)]
pub struct SkyViewTable {
    /// ln(sum + TINY), Rayleigh then Mie, row-major: row (the upper half's
    /// rows from the horizon up, then the lower half's from the horizon
    /// down) then azimuth.
    log_rayleigh: Vec<Vec3>,
    log_mie: Vec<Vec3>,
    /// ln(ground seen + TINY): the planet's ground at the end of rays that
    /// meet it, through the air (0 above the limb or without a ground).
    log_ground: Vec<Vec3>,
    /// Per cell, indexed by its first row and azimuth: whether lookups in
    /// it are integrated directly (the guard above).
    direct: Vec<bool>,
    /// What a direct integration needs.
    atm: Atmosphere,
    method: Method,
    h: f64,
    sun: DVec3,
    ground: Option<Arc<GroundLight>>,
}

/// Where a direction falls in the table: its half's first row, the cell's
/// first row and azimuth, and the weights of the next row and azimuth.
#[derive(Debug, Clone, Copy)]
struct Place {
    half: usize,
    r0: usize,
    a0: usize,
    wr: f32,
    wa: f32,
}

/// The luminance of a sum's scattered light, `sum` weighted by its
/// scattering coefficient `beta`.
fn scattered_luminance(sum: DVec3, beta: DVec3) -> f64 {
    let v = sum * beta;
    0.2126 * v.x + 0.7152 * v.y + 0.0722 * v.z
}

/// Whether the sums at a cell's four corners span more than
/// [`MAX_CORNER_RATIO`] (a zero corner beside a lit one always does).
fn corners_spread(atm: &Atmosphere, corners: &[ScatterSums; 4]) -> bool {
    let spread = |part: fn(&ScatterSums) -> DVec3, beta: DVec3| {
        let l = corners.map(|c| scattered_luminance(part(&c), beta));
        let lo = l.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = l.iter().copied().fold(0.0, f64::max);
        hi > MAX_CORNER_RATIO * lo
    };
    spread(|c| c.rayleigh, atm.rayleigh)
        || spread(|c| c.mie, DVec3::splat(atm.mie))
        || spread(|c| c.ground, DVec3::ONE)
}

/// Whether `table`'s sums are too far from the integrated `exact` ones:
/// any channel of the Rayleigh or the Mie sum, weighted by its scattering
/// coefficient, or of the ground seen, off by more than
/// [`GUARD_TOLERANCE`] of itself. Radiance is a non-negative combination
/// of the three, so it is then within the tolerance too, in luminance and
/// per channel.
fn misses(atm: &Atmosphere, table: &ScatterSums, exact: &ScatterSums) -> bool {
    let check = |looked: DVec3, exact: DVec3, beta: DVec3| {
        let floor = GUARD_FLOOR * scattered_luminance(exact, beta);
        let (looked, exact) = (looked * beta, exact * beta);
        (0..3)
            .any(|c| exact[c] > floor && (looked[c] - exact[c]).abs() > GUARD_TOLERANCE * exact[c])
    };
    check(table.rayleigh, exact.rayleigh, atm.rayleigh)
        || check(table.mie, exact.mie, DVec3::splat(atm.mie))
        || check(table.ground, exact.ground, DVec3::ONE)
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

/// Elevation at fractional row `k` of a half (0 nearest the horizon),
/// unsigned.
fn row_elevation(k: f64) -> f64 {
    let u = (k + 0.5) / HALF_ROWS as f64;
    FRAC_PI_2 * u * u
}

/// How far below the horizontal (radians) the planet's limb lies for an
/// eye at altitude `h` (metres).
fn horizon_dip(h: f64) -> f64 {
    libm::acos(PLANET_RADIUS / (PLANET_RADIUS + h.max(0.0)))
}

/// Azimuth at fractional column `a`.
fn column_azimuth(a: f64) -> f64 {
    -PI + 2.0 * PI * (a + 0.5) / AZIMUTHS as f64
}

/// The direction at fractional row `k` of half `half` and column `a`.
fn table_direction(half: usize, k: f64, a: f64) -> DVec3 {
    let e = row_elevation(k);
    direction(column_azimuth(a), if half == 0 { e } else { -e })
}

impl SkyViewTable {
    /// Cells (and corners) in a table.
    pub const CELLS: usize = 2 * HALF_ROWS * AZIMUTHS;

    /// Builds the table for an eye at altitude `h` (metres) with the sun in
    /// direction `sun`, on the current rayon pool, over a black ground.
    pub fn build(atm: &Atmosphere, method: Method, h: f64, sun: DVec3) -> Self {
        Self::build_over(atm, method, h, sun, None)
    }

    /// [`SkyViewTable::build`] over the planet's `ground`, if any.
    pub fn build_over(
        atm: &Atmosphere,
        method: Method,
        h: f64,
        sun: DVec3,
        ground: Option<Arc<GroundLight>>,
    ) -> Self {
        let cells = Self::CELLS;
        let split = |i: usize| {
            (
                i / AZIMUTHS / HALF_ROWS * HALF_ROWS,
                i / AZIMUTHS % HALF_ROWS,
                i % AZIMUTHS,
            )
        };
        let mut table = Self {
            log_rayleigh: Vec::new(),
            log_mie: Vec::new(),
            log_ground: Vec::new(),
            direct: vec![false; cells],
            atm: *atm,
            method,
            h,
            sun,
            ground,
        };
        let corners: Vec<[Vec3; 3]> = (0..cells)
            .into_par_iter()
            .map(|i| {
                let (half, row, a) = split(i);
                let s = table.integrate(table_direction(half, row as f64, a as f64));
                let ln = |v: DVec3| (v + DVec3::splat(TINY)).as_vec3().map(libm::logf);
                [ln(s.rayleigh), ln(s.mie), ln(s.ground)]
            })
            .collect();
        table.log_rayleigh = corners.iter().map(|c| c[0]).collect();
        table.log_mie = corners.iter().map(|c| c[1]).collect();
        table.log_ground = corners.iter().map(|c| c[2]).collect();
        // The cell below the horizon that the planet's limb crosses: rays
        // above it graze past the ground into space, rays below it end on
        // the ground, which no interpolation bridges. (Lookups between the
        // horizon and the first row use the first cell.)
        let limb = horizon_dip(h);
        let limb_row = (0..HALF_ROWS - 1)
            .find(|&r| limb < row_elevation(r as f64 + 1.0))
            .unwrap_or(HALF_ROWS - 1);
        // The last row of a half starts no cell (lookups above it stay on it).
        table.direct = (0..cells)
            .into_par_iter()
            .map(|i| {
                let (half, row, a) = split(i);
                (half == HALF_ROWS && row == limb_row)
                    || row + 1 < HALF_ROWS && {
                        let at = |wr: f32, wa: f32| {
                            table.interpolate(Place {
                                half,
                                r0: row,
                                a0: a,
                                wr,
                                wa,
                            })
                        };
                        let corners = [at(0.0, 0.0), at(0.0, 1.0), at(1.0, 0.0), at(1.0, 1.0)];
                        let centre = table_direction(half, row as f64 + 0.5, a as f64 + 0.5);
                        corners_spread(atm, &corners)
                            || misses(atm, &at(0.5, 0.5), &table.integrate(centre))
                    }
            })
            .collect();
        table
    }

    /// Whether a ray from `altitude` (metres) toward unit direction `d`
    /// sees the sky this table holds for the eye. Away from the horizon the
    /// sky of tens of metres higher or lower differs far less than the
    /// table's accuracy; near it the planet's limb does not: from 50 m it
    /// lies 0.23° below the horizontal, from the ground at 0°, and between
    /// the two the sky of one altitude is the ground of the other. So a
    /// ray from another altitude within that band (and a margin) is
    /// integrated directly.
    fn serves(&self, altitude: f64, d: DVec3) -> bool {
        // Rays from the eye (camera rays, most of them) skip the test.
        altitude == self.h || {
            let band = horizon_dip(altitude.max(self.h)) + HORIZON_MARGIN;
            fast::asin(d.y.clamp(-1.0, 1.0)).abs() > band
        }
    }

    /// How many of the table's cells are integrated directly.
    pub fn direct_cells(&self) -> usize {
        self.direct.iter().filter(|&&d| d).count()
    }

    /// The sums integrated toward `d` from the eye, with the ground seen.
    fn integrate(&self, d: DVec3) -> ScatterSums {
        let p = DVec3::new(0.0, PLANET_RADIUS + self.h, 0.0);
        let mut sums = scatter_sums(
            &self.atm,
            self.method,
            p,
            self.h,
            d,
            f64::INFINITY,
            self.sun,
        )
        .unwrap_or_default();
        if let Some(ground) = &self.ground {
            ground.add_seen(&mut sums, &self.atm, p, d, self.sun);
        }
        sums
    }

    /// Where unit direction `d` falls in the table.
    fn place(d: DVec3) -> Place {
        let e = fast::asin(d.y.clamp(-1.0, 1.0));
        let phi = fast::atan2(d.x, -d.z);
        // Fractional row within the half the direction is in.
        let half = if e >= 0.0 { 0 } else { HALF_ROWS };
        let fr = ((e.abs() / FRAC_PI_2).sqrt() * HALF_ROWS as f64 - 0.5)
            .clamp(0.0, (HALF_ROWS - 1) as f64);
        let fa = (phi + PI) / (2.0 * PI) * AZIMUTHS as f64 - 0.5;
        let a_floor = fast::floor(fa);
        Place {
            half,
            r0: fast::floor(fr) as usize,
            a0: (a_floor as isize).rem_euclid(AZIMUTHS as isize) as usize,
            wr: (fr - fast::floor(fr)) as f32,
            wa: (fa - a_floor) as f32,
        }
    }

    /// The sums interpolated at `place`.
    fn interpolate(&self, place: Place) -> ScatterSums {
        let Place {
            half,
            r0,
            a0,
            wr,
            wa,
        } = place;
        let r1 = (r0 + 1).min(HALF_ROWS - 1);
        let a1 = (a0 + 1) % AZIMUTHS;
        let at = |table: &[Vec3], r: usize, a: usize| table[(half + r) * AZIMUTHS + a];
        let lerp = |table: &[Vec3]| {
            let top = at(table, r0, a0).lerp(at(table, r0, a1), wa);
            let bottom = at(table, r1, a0).lerp(at(table, r1, a1), wa);
            let ln = top.lerp(bottom, wr);
            (ln.map(fast::exp).as_dvec3() - DVec3::splat(TINY)).max(DVec3::ZERO)
        };
        // Only rays below the horizon can meet the ground.
        let sees_ground = half != 0 && self.ground.is_some();
        ScatterSums {
            rayleigh: lerp(&self.log_rayleigh),
            mie: lerp(&self.log_mie),
            ground: if sees_ground {
                lerp(&self.log_ground)
            } else {
                DVec3::ZERO
            },
            ..Default::default()
        }
    }

    /// The scattering sums toward unit direction `d` for a ray from
    /// `altitude`, or `None` where the table does not hold them (a cell it
    /// integrates directly, or a ray it does not serve): the caller then
    /// integrates from the ray's own origin, so that such rays come out as
    /// they would without the table.
    pub fn sums(&self, altitude: f64, d: DVec3) -> Option<ScatterSums> {
        let place = Self::place(d);
        let direct = self.direct[(place.half + place.r0) * AZIMUTHS + place.a0];
        (!direct && self.serves(altitude, d)).then(|| self.interpolate(place))
    }

    /// Sky radiance toward unit direction `d` from the table's eye with the
    /// sun along `sun`, integrated from that eye where the table does not
    /// hold it.
    pub fn radiance(&self, atm: &Atmosphere, d: DVec3, sun: DVec3) -> DVec3 {
        self.sums(self.h, d)
            .unwrap_or_else(|| self.integrate(d))
            .radiance(atm, d.dot(sun))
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
    fn lookups_stay_close_at_the_horizon_and_across_the_earths_shadow() {
        // Where the shadow crosses the sky near the horizon the sums change
        // by orders of magnitude within a cell, and just below the horizon
        // the ground's distance changes fast; unguarded interpolation was
        // off by up to 100% there.
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let method = Method::Table { view: 32 };
        let p = DVec3::new(0.0, PLANET_RADIUS + 1.0, 0.0);
        let l = |c: DVec3| 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
        for sun_e in [30.0f64, 1.0, 0.0, -3.0, -6.0] {
            let sun = direction(0.0, sun_e.to_radians());
            let table = SkyViewTable::build(&atm, method, 1.0, sun);
            let mut pairs = Vec::new();
            for a in 0..72 {
                for e in [
                    -3.1f64, -1.2, -0.4, -0.07, 0.05, 0.2, 0.45, 0.8, 1.3, 2.1, 3.4, 5.5, 8.9,
                    14.4, 23.3,
                ] {
                    // Off the table's grid: 1.7° + 5° steps in azimuth.
                    let d = direction((1.7 + 5.0 * f64::from(a)).to_radians(), e.to_radians());
                    let direct = scatter(&atm, method, p, 1.0, d, f64::INFINITY, sun).inscatter;
                    pairs.push((l(table.radiance(&atm, d, sun)), l(direct)));
                }
            }
            let brightest = pairs.iter().map(|p| p.1).fold(0.0, f64::max);
            let worst = pairs
                .iter()
                .filter(|(_, direct)| *direct > 1e-6 * brightest)
                .map(|(looked, direct)| (looked / direct - 1.0).abs())
                .fold(0.0, f64::max);
            assert!(worst < 0.01, "sun {sun_e}°: worst {worst}");
        }
    }

    #[test]
    fn daylight_tables_integrate_only_beside_the_horizon() {
        // With the sun high, only the rows just below the horizon (rays
        // meeting the ground at distances that change fast) need the guard.
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let table = SkyViewTable::build(&atm, Method::Table { view: 32 }, 1.0, direction(0.5, 0.6));
        assert!(table.direct[..HALF_ROWS * AZIMUTHS].iter().all(|d| !d));
        assert!(table.direct_cells() < SkyViewTable::CELLS / 10);
    }

    #[test]
    fn rays_from_other_altitudes_near_the_horizon_are_left_to_the_caller() {
        // From 50 m the limb is 0.23° below the horizontal; a ray from the
        // ground at −0.2° meets the ground, one from 50 m passes into space.
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let sun = direction(0.5, 0.4);
        let table = SkyViewTable::build(&atm, Method::Table { view: 16 }, 50.0, sun);
        let grazing = direction(1.0, (-0.2f64).to_radians());
        let high = direction(1.0, 20f64.to_radians());
        assert!(table.serves(50.0, grazing));
        assert!(!table.serves(0.0, grazing));
        assert!(table.serves(0.0, high));
        assert!(table.sums(0.0, grazing).is_none());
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
