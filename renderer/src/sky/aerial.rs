//! The per-frame aerial-perspective table: the fog in front of a surface
//! as a lookup instead of a march at every hit (in the spirit of Hillaire
//! 2020's froxel volume, laid out for a ray tracer whose rays start
//! anywhere in the scene, not only at the camera).
//!
//! For a frame's sun, the table holds cumulative scattering sums along
//! columns of rays: from [`SLICES`] altitudes spanning the scene, in
//! [`ELEVATIONS`] view elevations (spaced as the square root of sin e, so
//! dense at the horizon), at [`AZIMUTHS`] azimuths from the sun's (the
//! atmosphere is symmetric about the sun's vertical plane), at
//! [`DISTANCES`] + 1 distances graded as the square (dense near the
//! origin) out to the scene's fog reach. Each node stores, from the
//! column's origin to its distance, the Rayleigh and Mie sums before the
//! phase functions (RGB each; the phase is exact per ray, so the Mie peak
//! is never smeared by the grid) and the view optical depth, from which
//! the RGB transmittance follows.
//!
//! A lookup blends the eight columns around the ray's altitude, elevation
//! and azimuth at the two distance nodes around the path's length, then
//! interpolates within the cell in the form that is exact for a uniform
//! cell: optical depth linearly (ln T), and the sums by the fraction
//! (1 − e^{−x·f}) / (1 − e^{−x}) of the cell's optical thickness x.
//!
//! Two things would make the columns kinked where no interpolation is
//! good, and both are taken out of the table and applied per ray instead:
//! - **The earth's shadow.** Columns are built as if the planet cast none
//!   (the sun's transmittance below the horizon is the table's horizon
//!   value, continuous), and a lookup adds only the lit pieces of its own
//!   path, found analytically as the march finds them: the sums at the
//!   pieces' ends are differences of the cumulative sums. In shadow a
//!   path's air only dims (optical depth, no in-scatter), exactly as the
//!   march does today.
//! - **The ground.** Columns run through the planet (density held at its
//!   sea-level value), and a lookup stops at its own ray's meeting with
//!   the ground, as the march does.
//!
//! What the table does not hold is integrated directly, with the march:
//! paths longer than its reach and origins above its top altitude.

use std::f64::consts::PI;

use glam::{DVec3, Vec4};
use rayon::prelude::*;

use super::atmosphere::{
    Atmosphere, MIE_SCALE_HEIGHT, OpticalDepth, PLANET_RADIUS, RAYLEIGH_SCALE_HEIGHT, TOP_RADIUS,
    air_segment, altitude, density, sphere_distances,
};
use super::fast;
use super::integrate::{Scatter, ScatterSums, lit_pieces};
use super::luminance;
use super::transmittance::TransmittanceTable;

/// Altitude slices from the ground to the scene's top.
pub const SLICES: usize = 5;
/// View elevation nodes over [−90°, 90°] (odd: the horizontal is a node).
pub const ELEVATIONS: usize = 97;
/// Azimuth nodes over [0°, 180°] from the sun's azimuth.
pub const AZIMUTHS: usize = 17;
/// Distance cells out to the reach.
pub const DISTANCES: usize = 64;
/// Floats in two adjacent nodes (a multiple of four).
const PAIR: usize = 2 * VALUES;
const _: () = assert!(PAIR.is_multiple_of(4));
/// Least share of a path's shadowless sums that its lit pieces may hold
/// when they are found by difference (see [`AerialTable::fog`]).
const MIN_LIT_SHARE: f64 = 0.5;
/// Values per node: the Rayleigh and Mie sums (RGB each), the optical
/// depth (Rayleigh, Mie), and the logarithms of the sums' rates of growth
/// there (RGB each).
const VALUES: usize = 14;

/// The part of the atmosphere a frame's fog paths can reach: origins from
/// the ground up to `top` metres, paths up to `reach` metres of air.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FogExtent {
    pub top: f64,
    pub reach: f64,
}

/// One frame's aerial-perspective table.
#[derive(Debug, Clone)]
pub struct AerialTable {
    /// Column-major nodes: slice, elevation, azimuth, then distance.
    nodes: Vec<[f32; VALUES]>,
    extent: FogExtent,
    /// The sun's horizontal direction (x, z), unit, or zero at the zenith.
    sun_azimuth: (f64, f64),
    sun: DVec3,
    atm: Atmosphere,
}

/// The eight columns around a direction and altitude, with their weights.
struct Corners {
    columns: [usize; 8],
    weights: [f32; 8],
}

/// Cumulative sums at one distance along a blended column.
struct Cumulative {
    rayleigh: DVec3,
    mie: DVec3,
    depth: OpticalDepth,
}

impl AerialTable {
    /// Builds the table for a frame's sun (unit direction) on the current
    /// rayon pool. Columns are independent, so the table does not depend
    /// on the number of threads.
    pub fn build(atm: &Atmosphere, sun: DVec3, extent: FogExtent) -> Self {
        let extent = FogExtent {
            top: extent.top.max(1.0),
            reach: extent.reach.max(1.0),
        };
        let columns = SLICES * ELEVATIONS * AZIMUTHS;
        let sun_azimuth = horizontal_unit(sun);
        let nodes = (0..columns)
            .into_par_iter()
            .flat_map_iter(|c| {
                let (slice, rest) = (c / (ELEVATIONS * AZIMUTHS), c % (ELEVATIONS * AZIMUTHS));
                let (row, az) = (rest / AZIMUTHS, rest % AZIMUTHS);
                let h = extent.top * slice as f64 / (SLICES - 1) as f64;
                let dir = column_direction(row, az, sun_azimuth);
                column(atm, sun, h, dir, extent.reach)
            })
            .collect();
        Self {
            nodes,
            extent,
            sun_azimuth,
            sun,
            atm: *atm,
        }
    }

    /// The extent the table covers.
    pub fn extent(&self) -> FogExtent {
        self.extent
    }

    /// Bytes the table holds.
    pub fn bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<[f32; VALUES]>()
    }

    /// The fog over the first `t` metres of the ray from `p` (planet-
    /// centred, altitude `h`) in unit direction `d`, or `None` where the
    /// table does not reach or would be wrong (the caller integrates
    /// directly).
    pub fn fog(&self, p: DVec3, h: f64, d: DVec3, t: f64) -> Option<Scatter> {
        if !(h <= self.extent.top && t <= self.extent.reach) {
            return None;
        }
        let end = air_end(p, h, d, t);
        if !(end > 0.0) {
            return Some(Scatter::NONE);
        }
        let corners = self.corners(h, d);
        let at_end = self.cumulative(&corners, end);
        let sums = |x: f64| -> (DVec3, DVec3) {
            if x <= 0.0 {
                (DVec3::ZERO, DVec3::ZERO)
            } else if x >= end {
                (at_end.rayleigh, at_end.mie)
            } else {
                let c = self.cumulative(&corners, x);
                (c.rayleigh, c.mie)
            }
        };
        let (mut rayleigh, mut mie) = (DVec3::ZERO, DVec3::ZERO);
        let mut differenced = false;
        for (a, b, lit) in lit_pieces(p, d, 0.0, end, self.sun) {
            if lit {
                let ((ra, ma), (rb, mb)) = (sums(a), sums(b));
                rayleigh += (rb - ra).max(DVec3::ZERO);
                mie += (mb - ma).max(DVec3::ZERO);
                differenced |= a > 0.0;
            }
        }
        // A lit piece after a shadowed one is a difference of cumulative
        // sums; where it is small beside them, the table's error in them
        // would swamp it (twilight paths climbing out of the shadow), so
        // such a path is integrated directly.
        let light = |r: DVec3, m: DVec3| luminance(r * self.atm.rayleigh + m * self.atm.mie);
        if differenced && light(rayleigh, mie) < MIN_LIT_SHARE * light(at_end.rayleigh, at_end.mie)
        {
            return None;
        }
        let sums = ScatterSums {
            rayleigh,
            mie,
            view_depth: at_end.depth,
            ..Default::default()
        };
        Some(Scatter {
            inscatter: sums.radiance(&self.atm, d.dot(self.sun)),
            transmittance: self.atm.transmittance_f32(at_end.depth),
        })
    }

    /// The columns around altitude `h` and direction `d`.
    fn corners(&self, h: f64, d: DVec3) -> Corners {
        let s = (h / self.extent.top).clamp(0.0, 1.0) * (SLICES - 1) as f64;
        let y = d.y.clamp(-1.0, 1.0);
        let u = y.signum() * y.abs().sqrt();
        let e = (u + 1.0) * 0.5 * (ELEVATIONS - 1) as f64;
        let a = azimuth_from(d, self.sun_azimuth) / PI * (AZIMUTHS - 1) as f64;
        let (s0, ws) = split(s, SLICES);
        let (e0, we) = split(e, ELEVATIONS);
        let (a0, wa) = split(a, AZIMUTHS);
        let mut columns = [0; 8];
        let mut weights = [0.0; 8];
        for k in 0..8 {
            let (ds, de, da) = (k >> 2, (k >> 1) & 1, k & 1);
            columns[k] = ((s0 + ds) * ELEVATIONS + e0 + de) * AZIMUTHS + a0 + da;
            let w = |bit: usize, frac: f64| if bit == 1 { frac } else { 1.0 - frac };
            weights[k] = (w(ds, ws) * w(de, we) * w(da, wa)) as f32;
        }
        Corners { columns, weights }
    }

    /// The blended column's cumulative sums at distance `t` ≤ reach.
    fn cumulative(&self, corners: &Corners, t: f64) -> Cumulative {
        let reach = self.extent.reach;
        let x = (t / reach).clamp(0.0, 1.0).sqrt() * DISTANCES as f64;
        let i = (fast::floor(x) as usize).min(DISTANCES - 1);
        let (t0, t1) = (node_distance(i, reach), node_distance(i + 1, reach));
        let f = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        // The two nodes lie side by side, so each corner is one run of
        // 2 × VALUES floats, blended four lanes at a time (the same
        // products and sums, in the same order, as one float at a time).
        let mut lanes = [Vec4::ZERO; PAIR / 4];
        for (&column, &w) in corners.columns.iter().zip(&corners.weights) {
            let base = column * (DISTANCES + 1) + i;
            let pair: &[f32; PAIR] = self.nodes[base..base + 2]
                .as_flattened()
                .try_into()
                .expect("two nodes");
            let w = Vec4::splat(w);
            for (k, sum) in lanes.iter_mut().enumerate() {
                *sum += w * Vec4::from_slice(&pair[4 * k..4 * k + 4]);
            }
        }
        let mut both = [0.0f32; PAIR];
        for (k, lane) in lanes.iter().enumerate() {
            lane.write_to_slice(&mut both[4 * k..4 * k + 4]);
        }
        let (n0, n1) = both.split_at(VALUES);
        let (n0, n1): (&[f32; VALUES], &[f32; VALUES]) = (
            n0.try_into().expect("VALUES"),
            n1.try_into().expect("VALUES"),
        );
        let get = |n: &[f32; VALUES], k: usize| f64::from(n[k]);
        let rgb = |n: &[f32; VALUES], k: usize| DVec3::new(get(n, k), get(n, k + 1), get(n, k + 2));
        let d0 = OpticalDepth {
            rayleigh: get(n0, 6),
            mie: get(n0, 7),
        };
        let cell = OpticalDepth {
            rayleigh: (get(n1, 6) - d0.rayleigh).max(0.0),
            mie: (get(n1, 7) - d0.mie).max(0.0),
        };
        // Within the cell each sum's rate is taken as exponential between
        // its values at the nodes (exact for a uniform cell, and for the
        // steep sunlight of a grazing sun), scaled to the cell's sum.
        let share = |k: usize| {
            let fall = rgb(n0, k) - rgb(n1, k);
            DVec3::new(
                exponential_share(fall.x, f),
                exponential_share(fall.y, f),
                exponential_share(fall.z, f),
            )
        };
        Cumulative {
            rayleigh: rgb(n0, 0) + share(8) * (rgb(n1, 0) - rgb(n0, 0)),
            mie: rgb(n0, 3) + share(11) * (rgb(n1, 3) - rgb(n0, 3)),
            depth: d0 + cell * f,
        }
    }
}

/// Of a cell over which a rate falls exponentially by `fall` in its
/// logarithm, the share of the rate's integral that lies within the
/// cell's first fraction `f`: (1 − e^{−x·f}) / (1 − e^{−x}), f when flat.
fn exponential_share(x: f64, f: f64) -> f64 {
    if x.abs() < 0.1 {
        // Its series to second order; the next term is below 1e-4·f here.
        let g = 1.0 - f;
        f * (1.0 + x * g * 0.5 + x * x * g * (1.0 - 2.0 * f) / 12.0)
    } else {
        libm::expm1(-x * f) / libm::expm1(-x)
    }
}

/// Where the first `t` metres of the ray from `p` (altitude `h`) toward
/// `d` leave the air: [`air_segment`]'s end clipped to `t`, 0 where the ray
/// meets no air. A path shorter than the way straight up to the top cannot
/// reach it, so then only the ground is tested (as fog paths nearly always
/// are); the result is the same to the bit.
fn air_end(p: DVec3, h: f64, d: DVec3, t: f64) -> f64 {
    if !(t < TOP_RADIUS - PLANET_RADIUS - h) {
        return air_segment(p, h, d).map_or(0.0, |segment| segment.end.min(t));
    }
    let ground = sphere_distances(p, h.max(0.0), d, PLANET_RADIUS)
        .map(|(g0, _)| g0)
        .filter(|&g0| g0 >= 0.0 && (h > 0.0 || d.dot(p) < 0.0));
    ground.map_or(t, |g0| g0.min(t))
}

/// Distance of node `i` of a column reaching `reach` metres.
fn node_distance(i: usize, reach: f64) -> f64 {
    let u = i as f64 / DISTANCES as f64;
    reach * u * u
}

/// A fractional index into `n` nodes: the lower node (so that it and the
/// next exist) and the weight of the next.
fn split(x: f64, n: usize) -> (usize, f64) {
    let i = (fast::floor(x).max(0.0) as usize).min(n - 2);
    (i, (x - i as f64).clamp(0.0, 1.0))
}

/// The unit horizontal (x, z) part of `v`, or zero if it is vertical.
fn horizontal_unit(v: DVec3) -> (f64, f64) {
    let len = (v.x * v.x + v.z * v.z).sqrt();
    if len < 1e-12 {
        (0.0, 0.0)
    } else {
        (v.x / len, v.z / len)
    }
}

/// The angle (radians, [0, π]) between the horizontal parts of `d` and
/// the sun; 0 if either is vertical.
fn azimuth_from(d: DVec3, sun: (f64, f64)) -> f64 {
    let len2 = d.x * d.x + d.z * d.z;
    if len2 < 1e-24 || sun == (0.0, 0.0) {
        return 0.0;
    }
    fast::acos(((d.x * sun.0 + d.z * sun.1) / len2.sqrt()).clamp(-1.0, 1.0))
}

/// The direction of elevation row `row` and azimuth node `az` (to the
/// sun's right: the table is symmetric, so the side does not matter).
fn column_direction(row: usize, az: usize, sun: (f64, f64)) -> DVec3 {
    let u = 2.0 * row as f64 / (ELEVATIONS - 1) as f64 - 1.0;
    let y = u.signum() * u * u;
    let horizontal = (1.0 - y * y).max(0.0).sqrt();
    let alpha = PI * az as f64 / (AZIMUTHS - 1) as f64;
    let (s, c) = (libm::sin(alpha), libm::cos(alpha));
    // The sun's azimuth, or −Z when the sun is at the zenith.
    let (sx, sz) = if sun == (0.0, 0.0) { (0.0, -1.0) } else { sun };
    let (x, z) = (sx * c - sz * s, sz * c + sx * s);
    DVec3::new(x * horizontal, y, z * horizontal).normalize()
}

/// One column's nodes: the cumulative sums from altitude `h` along `d`,
/// as if the planet cast no shadow and held sea-level air below its
/// surface (both are applied per ray; see the module docs).
///
/// Each cell is integrated from its ends by the exponential trapezoid,
/// L·(a − b)/ln(a/b), which is exact where a rate falls exponentially:
/// densities do along a straight path in an exponential atmosphere, and
/// the sums' rates nearly do (most steeply under a grazing sun). Their
/// logarithms come without a logarithm: ln ρ = −h/H and ln T = −τ.
fn column(atm: &Atmosphere, sun: DVec3, h: f64, d: DVec3, reach: f64) -> Vec<[f32; VALUES]> {
    let to_sun = TransmittanceTable::shared();
    let p = DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
    let mut out = Vec::with_capacity(DISTANCES + 1);
    let mut previous: Option<Sample> = None;
    let (mut rayleigh, mut mie) = (DVec3::ZERO, DVec3::ZERO);
    let mut depth = OpticalDepth::default();
    for i in 0..=DISTANCES {
        let t = node_distance(i, reach);
        let x = p + d * t;
        let hx = altitude(x).max(0.0);
        let ln_rho = (-hx / RAYLEIGH_SCALE_HEIGHT, -hx / MIE_SCALE_HEIGHT);
        let rho = density(hx);
        if let Some(prev) = &previous {
            let len = t - prev.t;
            depth.rayleigh +=
                len * exp_trapezoid(prev.rho.rayleigh, rho.rayleigh, prev.ln_rho.0 - ln_rho.0);
            depth.mie += len * exp_trapezoid(prev.rho.mie, rho.mie, prev.ln_rho.1 - ln_rho.1);
        }
        let sun_depth = to_sun.lookup(PLANET_RADIUS + hx, x.dot(sun) / x.length());
        let tau = atm.rayleigh * (depth.rayleigh + sun_depth.rayleigh)
            + DVec3::splat(atm.mie_extinction * (depth.mie + sun_depth.mie));
        let through = DVec3::new(libm::exp(-tau.x), libm::exp(-tau.y), libm::exp(-tau.z));
        let here = Sample {
            t,
            rho,
            ln_rho,
            rate_r: through * rho.rayleigh,
            rate_m: through * rho.mie,
            ln_rate_r: DVec3::splat(ln_rho.0) - tau,
            ln_rate_m: DVec3::splat(ln_rho.1) - tau,
        };
        if let Some(prev) = &previous {
            let len = t - prev.t;
            let cell = |a: DVec3, b: DVec3, la: DVec3, lb: DVec3| {
                let fall = la - lb;
                DVec3::new(
                    exp_trapezoid(a.x, b.x, fall.x),
                    exp_trapezoid(a.y, b.y, fall.y),
                    exp_trapezoid(a.z, b.z, fall.z),
                ) * len
            };
            rayleigh += cell(prev.rate_r, here.rate_r, prev.ln_rate_r, here.ln_rate_r);
            mie += cell(prev.rate_m, here.rate_m, prev.ln_rate_m, here.ln_rate_m);
        }
        let f = |v: f64| v as f32;
        out.push([
            f(rayleigh.x),
            f(rayleigh.y),
            f(rayleigh.z),
            f(mie.x),
            f(mie.y),
            f(mie.z),
            f(depth.rayleigh),
            f(depth.mie),
            f(here.ln_rate_r.x),
            f(here.ln_rate_r.y),
            f(here.ln_rate_r.z),
            f(here.ln_rate_m.x),
            f(here.ln_rate_m.y),
            f(here.ln_rate_m.z),
        ]);
        previous = Some(here);
    }
    out
}

/// What a column needs of its previous node.
struct Sample {
    t: f64,
    rho: OpticalDepth,
    ln_rho: (f64, f64),
    rate_r: DVec3,
    rate_m: DVec3,
    ln_rate_r: DVec3,
    ln_rate_m: DVec3,
}

/// The mean over a cell of a rate that falls exponentially from `a` to
/// `b`, given `fall` = ln a − ln b: (a − b)/fall, or the plain mean when
/// nearly flat (where the ratio loses its digits).
fn exp_trapezoid(a: f64, b: f64, fall: f64) -> f64 {
    if fall.abs() < 1e-4 {
        0.5 * (a + b)
    } else {
        (a - b) / fall
    }
}

#[cfg(test)]
mod tests {
    use super::super::integrate::{Method, scatter};
    use super::*;

    fn sun_at(elevation_deg: f64, azimuth_deg: f64) -> DVec3 {
        let (e, a) = (elevation_deg.to_radians(), azimuth_deg.to_radians());
        DVec3::new(
            libm::sin(a) * libm::cos(e),
            libm::sin(e),
            -libm::cos(a) * libm::cos(e),
        )
    }

    fn reference(atm: &Atmosphere, p: DVec3, h: f64, d: DVec3, t: f64, sun: DVec3) -> Scatter {
        scatter(atm, Method::Reference { view: 2048 }, p, h, d, t, sun)
    }

    fn rel(a: DVec3, b: DVec3) -> f64 {
        let l = |c: DVec3| 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
        (l(a) - l(b)).abs() / l(b).max(1e-30)
    }

    #[test]
    fn columns_start_at_zero_and_grow() {
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let nodes = column(&atm, sun_at(30.0, 0.0), 10.0, DVec3::X, 5_000.0);
        assert_eq!(nodes.len(), DISTANCES + 1);
        assert_eq!(
            nodes[0][..8],
            [0.0; 8],
            "no sums and no depth at the origin"
        );
        for w in nodes.windows(2) {
            assert!((0..8).all(|v| w[1][v] > w[0][v]), "{w:?}");
        }
    }

    #[test]
    fn a_lookup_matches_the_converged_march_in_daylight() {
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let sun = sun_at(20.0, 40.0);
        let table = AerialTable::build(
            &atm,
            sun,
            FogExtent {
                top: 150.0,
                reach: 20_000.0,
            },
        );
        for (h, e, a, t) in [
            (37.0, 3.0, 10.0, 1_234.0),
            (5.0, -2.0, 170.0, 140.0),
            (120.0, 0.5, 80.0, 19_000.0),
            (60.0, 25.0, 33.0, 5.0),
        ] {
            let p = DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
            let d = sun_at(e, a);
            let got = table.fog(p, h, d, t).unwrap();
            let want = reference(&atm, p, h, d, t, sun);
            assert!(
                rel(got.inscatter, want.inscatter) < 5e-3,
                "{h} {e} {a} {t}: {got:?} {want:?}"
            );
            assert!((got.transmittance - want.transmittance).abs().max_element() < 1e-3);
        }
    }

    #[test]
    fn the_earths_shadow_is_applied_per_ray() {
        // Sun just below the horizon: low paths are in shadow, so their
        // in-scatter is (almost) nothing, while paths climbing into the lit
        // air gain light; both as the converged march says.
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let sun = sun_at(-0.5, 0.0);
        let table = AerialTable::build(
            &atm,
            sun,
            FogExtent {
                top: 200.0,
                reach: 60_000.0,
            },
        );
        for (h, e, a, t) in [(150.0, 1.0, 0.0, 50_000.0), (20.0, 2.0, 30.0, 40_000.0)] {
            let p = DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
            let d = sun_at(e, a);
            let got = table.fog(p, h, d, t).unwrap();
            let want = reference(&atm, p, h, d, t, sun);
            assert!(
                rel(got.inscatter, want.inscatter) < 1e-2,
                "{h} {e} {t}: {got:?} {want:?}"
            );
        }
    }

    #[test]
    fn a_downward_path_stops_at_the_ground() {
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let sun = sun_at(10.0, 0.0);
        let table = AerialTable::build(
            &atm,
            sun,
            FogExtent {
                top: 100.0,
                reach: 10_000.0,
            },
        );
        let (h, d) = (50.0, sun_at(-5.0, 90.0));
        let p = DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
        let short = table.fog(p, h, d, 2_000.0).unwrap();
        let long = table.fog(p, h, d, 9_000.0).unwrap();
        assert_eq!(
            short, long,
            "both end where the ray meets the ground (~574 m)"
        );
        let want = reference(&atm, p, h, d, 9_000.0, sun);
        assert!(rel(long.inscatter, want.inscatter) < 5e-3);
    }

    #[test]
    fn outside_its_extent_the_table_defers() {
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let table = AerialTable::build(
            &atm,
            sun_at(30.0, 0.0),
            FogExtent {
                top: 100.0,
                reach: 1_000.0,
            },
        );
        let p = |h: f64| DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
        assert!(table.fog(p(10.0), 10.0, DVec3::X, 1_001.0).is_none());
        assert!(table.fog(p(101.0), 101.0, DVec3::X, 10.0).is_none());
        assert!(table.fog(p(10.0), 10.0, DVec3::X, 0.0).unwrap() == Scatter::NONE);
    }

    #[test]
    fn the_short_cut_to_the_air_end_is_the_air_segments_end() {
        let p = |h: f64| DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
        for h in [0.0, 1.0, 50.0, 2_000.0, 59_000.0] {
            for y in [-1.0, -0.3, -0.01, -1e-4, 0.0, 1e-4, 0.01, 0.5, 1.0] {
                let d = DVec3::new((1.0f64 - y * y).sqrt(), y, 0.0);
                for t in [0.0, 1.0, 100.0, 5_000.0, 59_999.0, 200_000.0, 2e6] {
                    let exact = air_segment(p(h), h, d).map_or(0.0, |s| s.end.min(t));
                    assert_eq!(air_end(p(h), h, d, t), exact, "h {h} y {y} t {t}");
                }
            }
        }
    }

    #[test]
    fn the_table_does_not_depend_on_threads() {
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let build = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    AerialTable::build(
                        &atm,
                        sun_at(5.0, 20.0),
                        FogExtent {
                            top: 80.0,
                            reach: 3_000.0,
                        },
                    )
                })
        };
        assert!(build(1).nodes == build(3).nodes);
    }
}
