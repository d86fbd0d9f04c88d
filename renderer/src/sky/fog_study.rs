//! Error against run time of the fog integral: the study behind
//! `dusk-render fog-convergence` and ACCURACY.md.
//!
//! Fog paths are short and nearly level next to the sky's (which cross
//! the whole atmosphere), so they need far fewer view steps for the same
//! accuracy. The study marches segments like a city scene's: eyes at 2, 50
//! and 150 m, directions from 45° down to 30° up around the compass,
//! lengths of 20 m to 100 km of air (ending early where a downward ray
//! meets the ground), under every sun of the sky study; each step count
//! is timed on one thread and compared with the converged reference.

use std::time::Instant;

use glam::DVec3;

use super::luminance;
use rayon::prelude::*;

use super::aerial::{AerialTable, FogExtent};
use super::atmosphere::{Atmosphere, PLANET_RADIUS};
use super::integrate::{Method, Scatter, scatter};
use super::study::{SUN_ELEVATIONS, sun_at};
use super::{FOG_SAMPLES, deferred_fog_method};

/// One fog path: its start (planet-centred), altitude, direction, length.
#[derive(Debug, Clone, Copy)]
pub struct Path {
    pub p: DVec3,
    pub h: f64,
    pub dir: DVec3,
    pub length: f64,
}

/// The study's paths.
pub fn paths() -> Vec<Path> {
    const HEIGHTS: [f64; 3] = [2.0, 50.0, 150.0];
    const ELEVATIONS: [f64; 10] = [-45.0, -10.0, -3.0, -1.0, -0.3, 0.3, 1.0, 3.0, 10.0, 30.0];
    const LENGTHS: [f64; 5] = [20.0, 200.0, 2_000.0, 20_000.0, 100_000.0];
    let mut out = Vec::new();
    for h in HEIGHTS {
        for e in ELEVATIONS {
            for k in 0..12 {
                let (a, er) = ((f64::from(k) * 30.0 + 15.0).to_radians(), e.to_radians());
                let dir = DVec3::new(
                    libm::sin(a) * libm::cos(er),
                    libm::sin(er),
                    -libm::cos(a) * libm::cos(er),
                );
                // A downward path ends on the (locally flat) ground.
                let ground = if e < 0.0 {
                    h / -libm::sin(er)
                } else {
                    f64::INFINITY
                };
                for length in LENGTHS {
                    if length <= ground {
                        out.push(Path {
                            p: DVec3::new(0.0, PLANET_RADIUS + h, 0.0),
                            h,
                            dir,
                            length,
                        });
                    }
                }
            }
        }
    }
    out
}

/// Fog of every path under every sun, by sun then path.
pub type Fogs = Vec<Vec<Scatter>>;

fn run(atm: &Atmosphere, method: Method, paths: &[Path], parallel: bool) -> Fogs {
    let one = |sun: DVec3, q: &Path| scatter(atm, method, q.p, q.h, q.dir, q.length, sun);
    SUN_ELEVATIONS
        .iter()
        .map(|&e| {
            let sun = sun_at(e);
            if parallel {
                paths.par_iter().map(|q| one(sun, q)).collect()
            } else {
                paths.iter().map(|q| one(sun, q)).collect()
            }
        })
        .collect()
}

/// Evaluates `method` on the calling thread; the fogs and the mean
/// nanoseconds per evaluation.
pub fn evaluate(atm: &Atmosphere, method: Method, paths: &[Path]) -> (Fogs, f64) {
    let start = Instant::now();
    let fogs = run(atm, method, paths, false);
    let n = (SUN_ELEVATIONS.len() * paths.len()) as f64;
    (fogs, start.elapsed().as_secs_f64() * 1e9 / n)
}

/// The study's paths looked up in an aerial-perspective table built per
/// sun for the paths' extent (150 m, 100 km), marched where the table
/// defers as a frame's fog does: the fogs, the mean
/// nanoseconds per lookup (calling thread), and the mean seconds a table
/// took to build (on the current rayon pool).
pub fn evaluate_table(atm: &Atmosphere, paths: &[Path]) -> (Fogs, f64, f64) {
    let extent = FogExtent {
        top: paths.iter().map(|q| q.h).fold(0.0, f64::max),
        reach: paths.iter().map(|q| q.length).fold(0.0, f64::max),
    };
    let (mut fogs, mut lookup, mut build) = (Vec::new(), 0.0, 0.0);
    for &e in &SUN_ELEVATIONS {
        let sun = sun_at(e);
        let started = Instant::now();
        let table = AerialTable::build(atm, sun, extent);
        build += started.elapsed().as_secs_f64();
        let started = Instant::now();
        let one = |q: &Path| {
            table.fog(q.p, q.h, q.dir, q.length).unwrap_or_else(|| {
                let march = deferred_fog_method(Method::Table { view: FOG_SAMPLES });
                scatter(atm, march, q.p, q.h, q.dir, q.length, sun)
            })
        };
        fogs.push(paths.iter().map(one).collect());
        lookup += started.elapsed().as_secs_f64();
    }
    let n = SUN_ELEVATIONS.len() as f64;
    (fogs, lookup * 1e9 / (n * paths.len() as f64), build / n)
}

/// The converged fogs, on the current rayon pool.
pub fn reference(atm: &Atmosphere, steps: u32, paths: &[Path]) -> Fogs {
    run(atm, Method::Reference { view: steps }, paths, true)
}

/// Errors of one setting against the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FogErrors {
    /// Max relative luminance error of the in-scattered light, sun ≥ 3°.
    pub max_inscatter_day: f64,
    /// 95th percentile of the same, sun at or below 0°.
    pub p95_inscatter_twilight: f64,
    /// Max of the same, sun at or below 0°.
    pub max_inscatter_twilight: f64,
    /// Max absolute error of the transmittance (any channel, any path).
    pub max_transmittance: f64,
}

/// Compares `got` with `truth`; in-scatter below 1e-6 of its sun's
/// brightest is skipped (no meaningful relative error).
pub fn errors(got: &Fogs, truth: &Fogs) -> FogErrors {
    let mut e = FogErrors {
        max_inscatter_day: 0.0,
        p95_inscatter_twilight: 0.0,
        max_inscatter_twilight: 0.0,
        max_transmittance: 0.0,
    };
    let mut twilight = Vec::new();
    for ((g, t), &sun) in got.iter().zip(truth).zip(&SUN_ELEVATIONS) {
        let floor = t.iter().map(|s| luminance(s.inscatter)).fold(0.0, f64::max) * 1e-6;
        for (a, b) in g.iter().zip(t) {
            let dt = (a.transmittance - b.transmittance).abs().max_element();
            e.max_transmittance = e.max_transmittance.max(dt);
            let reference = luminance(b.inscatter);
            if reference <= floor {
                continue;
            }
            let rel = (luminance(a.inscatter) - reference).abs() / reference;
            if sun >= 3.0 {
                e.max_inscatter_day = e.max_inscatter_day.max(rel);
            } else if sun <= 0.0 {
                twilight.push(rel);
            }
        }
    }
    twilight.sort_by(f64::total_cmp);
    if let Some(&last) = twilight.last() {
        e.max_inscatter_twilight = last;
        e.p95_inscatter_twilight = twilight[(twilight.len() - 1) * 95 / 100];
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_fog_steps_stay_close_to_converged() {
        // Every 13th path of the study (all heights, lengths and most
        // directions), against a 1024-step reference.
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let paths: Vec<Path> = paths().into_iter().step_by(13).collect();
        let truth = reference(&atm, 1024, &paths);
        let (fogs, _) = evaluate(&atm, Method::Table { view: FOG_SAMPLES }, &paths);
        let e = errors(&fogs, &truth);
        assert!(e.max_inscatter_day < 0.015, "{e:?}");
        assert!(e.max_inscatter_twilight < 0.01, "{e:?}");
        assert!(e.max_transmittance < 0.025, "{e:?}");
        let (coarse, _) = evaluate(&atm, Method::Table { view: 4 }, &paths);
        assert!(
            errors(&coarse, &truth).max_inscatter_day > 4.0 * e.max_inscatter_day,
            "the study can tell step counts apart"
        );
    }

    #[test]
    fn the_aerial_table_meets_the_issue_17_targets() {
        // Every 7th path against a 1024-step reference: daylight within
        // 0.5%, twilight p95 within the 16-step march's (0.23%),
        // transmittance within 5e-3 (the full study: ACCURACY.md).
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let paths: Vec<Path> = paths().into_iter().step_by(7).collect();
        let truth = reference(&atm, 1024, &paths);
        let (fogs, _, _) = evaluate_table(&atm, &paths);
        let e = errors(&fogs, &truth);
        assert!(e.max_inscatter_day < 5e-3, "{e:?}");
        assert!(e.p95_inscatter_twilight < 2.3e-3, "{e:?}");
        assert!(e.max_transmittance < 5e-3, "{e:?}");
    }

    #[test]
    fn paths_cover_heights_directions_and_lengths() {
        let p = paths();
        assert!(p.len() > 1000);
        assert!(
            p.iter()
                .all(|q| q.length.is_finite() && q.dir.is_normalized())
        );
        assert!(p.iter().any(|q| q.length == 100_000.0 && q.dir.y > 0.0));
        assert!(
            !p.iter()
                .any(|q| q.dir.y < 0.0 && q.length * -q.dir.y > q.h + 1e-9),
            "no path runs under the ground"
        );
    }
}
