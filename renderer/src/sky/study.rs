//! Error against run time of the sky integrators: the study behind
//! `dusk-render sky-convergence` and ACCURACY.md.
//!
//! For sun elevations {90°, 30°, 10°, 3°, 0°, −3°, −8°} and a fixed set of
//! view directions covering the whole sphere, denser near the horizon and
//! around the sun, each method and sample count is timed (one thread) and
//! compared with the converged reference (the same model with many view
//! steps and exact light optical depth) seen from 1 m above the ground.

use std::time::Instant;

use glam::DVec3;

use super::luminance;
use rayon::prelude::*;

use super::atmosphere::{Atmosphere, PLANET_RADIUS};
use super::integrate::{Method, scatter};

/// Sun elevations of the study, degrees.
pub const SUN_ELEVATIONS: [f64; 7] = [90.0, 30.0, 10.0, 3.0, 0.0, -3.0, -8.0];

/// One view direction (unit) and its elevation in degrees.
#[derive(Debug, Clone, Copy)]
pub struct View {
    pub dir: DVec3,
    pub elevation: f64,
}

/// The sun at `elevation` degrees, toward −Z (the sunset side).
pub fn sun_at(elevation: f64) -> DVec3 {
    let e = elevation.to_radians();
    DVec3::new(0.0, libm::sin(e), -libm::cos(e))
}

fn direction(azimuth: f64, elevation: f64) -> DVec3 {
    let (a, e) = (azimuth.to_radians(), elevation.to_radians());
    DVec3::new(
        libm::sin(a) * libm::cos(e),
        libm::sin(e),
        -libm::cos(a) * libm::cos(e),
    )
}

/// The study's view directions for a sun at `sun_elevation`: 24 azimuths
/// × 19 elevations from −10° to 89° (most within 5° of the horizon), plus
/// 24 directions within 10° of the sun.
pub fn views(sun_elevation: f64) -> Vec<View> {
    const ELEVATIONS: [f64; 19] = [
        -10.0, -3.0, -1.0, -0.3, 0.0, 0.1, 0.3, 0.6, 1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 30.0,
        45.0, 65.0, 89.0,
    ];
    let mut views = Vec::new();
    for k in 0..24 {
        let azimuth = f64::from(k) * 15.0 + 7.5;
        for e in ELEVATIONS {
            views.push(View {
                dir: direction(azimuth, e),
                elevation: e,
            });
        }
    }
    for k in 0..24 {
        let ring = 1.0 + 9.0 * f64::from(k % 3) / 2.0;
        let angle = f64::from(k) * 15.0;
        let (e, a) = (
            sun_elevation + ring * libm::sin(angle.to_radians()),
            ring * libm::cos(angle.to_radians()),
        );
        let e = e.clamp(-89.0, 89.0);
        views.push(View {
            dir: direction(a, e),
            elevation: e,
        });
    }
    views
}

/// Evaluations of the study, by sun elevation then view.
pub type Radiances = Vec<Vec<DVec3>>;

fn eye() -> (DVec3, f64) {
    (DVec3::new(0.0, PLANET_RADIUS + 1.0, 0.0), 1.0)
}

/// Evaluates `method` over the study on the calling thread; returns the
/// radiances and the mean nanoseconds per evaluation.
pub fn evaluate(atm: &Atmosphere, method: Method) -> (Radiances, f64) {
    let (p, h) = eye();
    let start = Instant::now();
    let mut count = 0u64;
    let out: Radiances = SUN_ELEVATIONS
        .iter()
        .map(|&e| {
            let sun = sun_at(e);
            views(e)
                .iter()
                .map(|v| {
                    count += 1;
                    scatter(atm, method, p, h, v.dir, f64::INFINITY, sun).inscatter
                })
                .collect()
        })
        .collect();
    let ns = start.elapsed().as_secs_f64() * 1e9 / count as f64;
    (out, ns)
}

/// What [`evaluate_view_table`] measured.
#[derive(Debug, Clone)]
pub struct ViewTableRun {
    pub radiances: Radiances,
    /// Mean nanoseconds per lookup (one thread).
    pub ns_per_lookup: f64,
    /// Mean seconds per table build.
    pub build_seconds: f64,
    /// For each of [`SUN_ELEVATIONS`], the table's cells that integrate
    /// directly (out of [`super::SkyViewTable::CELLS`]).
    pub direct_cells: Vec<usize>,
}

/// Evaluates the sky-view table built with `method` (one table per sun,
/// built on the current pool) over the study.
pub fn evaluate_view_table(atm: &Atmosphere, method: Method) -> ViewTableRun {
    let (_, h) = eye();
    let mut build = 0.0;
    let mut lookup = 0.0;
    let mut count = 0u64;
    let mut direct_cells = Vec::new();
    let radiances = SUN_ELEVATIONS
        .iter()
        .map(|&e| {
            let sun = sun_at(e);
            let start = Instant::now();
            let table = super::SkyViewTable::build(atm, method, h, sun);
            build += start.elapsed().as_secs_f64();
            direct_cells.push(table.direct_cells());
            let start = Instant::now();
            let r: Vec<DVec3> = views(e)
                .iter()
                .map(|v| {
                    count += 1;
                    table.radiance(atm, v.dir, sun)
                })
                .collect();
            lookup += start.elapsed().as_secs_f64();
            r
        })
        .collect();
    ViewTableRun {
        radiances,
        ns_per_lookup: lookup * 1e9 / count as f64,
        build_seconds: build / SUN_ELEVATIONS.len() as f64,
        direct_cells,
    }
}

/// The reference radiances, in parallel on the current rayon pool.
pub fn reference(atm: &Atmosphere, view_steps: u32) -> Radiances {
    let (p, h) = eye();
    SUN_ELEVATIONS
        .iter()
        .map(|&e| {
            let sun = sun_at(e);
            views(e)
                .par_iter()
                .map(|v| {
                    scatter(
                        atm,
                        Method::Reference { view: view_steps },
                        p,
                        h,
                        v.dir,
                        f64::INFINITY,
                        sun,
                    )
                    .inscatter
                })
                .collect()
        })
        .collect()
}

fn chromaticity(c: DVec3) -> (f64, f64) {
    let sum = c.x + c.y + c.z;
    if sum > 0.0 {
        (c.x / sum, c.y / sum)
    } else {
        (0.0, 0.0)
    }
}

/// Errors of one method against the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Errors {
    /// Mean relative luminance error, all views above the horizon, all suns.
    pub mean: f64,
    /// Max relative luminance error, views above the horizon, sun ≥ 3°.
    pub max_day: f64,
    /// 95th percentile relative luminance error, views above the horizon,
    /// sun at or below 0° (twilight).
    pub p95_twilight: f64,
    /// Max relative luminance error, twilight.
    pub max_twilight: f64,
    /// Max chromaticity (r, g share) error, views above the horizon.
    pub max_chroma: f64,
}

/// Compares `got` with `truth`. Directions whose reference luminance is
/// below 1e-6 of the brightest of their sun are skipped (no meaningful
/// relative error; deep night).
pub fn errors(got: &Radiances, truth: &Radiances) -> Errors {
    let (mut sum, mut n, mut max_day, mut max_chroma, mut max_tw) =
        (0.0, 0usize, 0.0f64, 0.0f64, 0.0f64);
    let mut twilight = Vec::new();
    for (k, &sun) in SUN_ELEVATIONS.iter().enumerate() {
        let vs = views(sun);
        let brightest = truth[k].iter().map(|c| luminance(*c)).fold(0.0, f64::max);
        for (i, v) in vs.iter().enumerate() {
            let (a, b) = (got[k][i], truth[k][i]);
            let lb = luminance(b);
            if v.elevation < 0.0 || lb <= 1e-6 * brightest {
                continue;
            }
            let rel = (luminance(a) / lb - 1.0).abs();
            sum += rel;
            n += 1;
            if sun >= 3.0 {
                max_day = max_day.max(rel);
            }
            if sun <= 0.0 {
                twilight.push(rel);
                max_tw = max_tw.max(rel);
            }
            let ((ar, ag), (br, bg)) = (chromaticity(a), chromaticity(b));
            max_chroma = max_chroma.max((ar - br).abs().max((ag - bg).abs()));
        }
    }
    twilight.sort_by(f64::total_cmp);
    let p95 = twilight
        .get(((twilight.len() as f64 * 0.95) as usize).min(twilight.len().saturating_sub(1)))
        .copied()
        .unwrap_or(0.0);
    Errors {
        mean: sum / n.max(1) as f64,
        max_day,
        p95_twilight: p95,
        max_twilight: max_tw,
        max_chroma,
    }
}

#[cfg(test)]
// Tests compute expected values with std's functions; pixels never do.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    #[test]
    fn views_cover_the_sphere_and_the_sun() {
        let v = views(10.0);
        assert_eq!(v.len(), 24 * 19 + 24);
        assert!(v.iter().all(|v| (v.dir.length() - 1.0).abs() < 1e-12));
        let near_sun = v
            .iter()
            .filter(|v| v.dir.dot(sun_at(10.0)) > 10f64.to_radians().cos() - 1e-9)
            .count();
        assert!(near_sun >= 24);
    }

    #[test]
    fn errors_of_the_reference_against_itself_are_zero() {
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let (r, _) = evaluate(&atm, Method::Table { view: 4 });
        let e = errors(&r, &r);
        assert_eq!(e.mean, 0.0);
        assert_eq!(e.max_chroma, 0.0);
    }
}
