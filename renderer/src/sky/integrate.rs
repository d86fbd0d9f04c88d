//! Single scattering along a view ray: the sky's colour, and the fog
//! (aerial perspective) in front of a surface.
//!
//! L = I_sun · Σ over scatter points X of β(h)·T(camera → X)·T(X → sun)·P(μ)
//! (Nishita 1993; Scratchapixel's "Simulating the Colors of the Sky"), for
//! Rayleigh and Mie, plus the transmittance T(camera → end) that fog
//! applies to the surface behind. Three integrators:
//!
//! - [`Method::Seed`]: the seed's loop, as published by Scratchapixel and
//!   kept with its flaws so that its error can be measured: uniform view
//!   segments evaluated at their midpoints after adding the whole segment's
//!   optical depth, and a light ray marched in uniform steps whose earth
//!   shadow is tested only at those steps.
//! - [`Method::Table`] (the default): view points on a quadratically graded
//!   grid (dense near the camera, where the air is), the half-segment
//!   optical-depth fix that restores second-order convergence, the sun's
//!   transmittance from the precomputed table, and an analytic earth
//!   shadow.
//! - [`Method::Reference`]: the same model, converged (many view steps and
//!   exact light optical depth), for measuring the others.

use glam::DVec3;

use super::atmosphere::{
    Atmosphere, OpticalDepth, PLANET_RADIUS, TOP_RADIUS, air_segment, altitude, density,
    in_earth_shadow, sphere_distances,
};
use super::phase::{cornette_shanks, rayleigh};
use super::transmittance::{TransmittanceTable, optical_depth_to_top};

/// How the scattering integral is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The seed's midpoint march: `view` segments, `light` samples each.
    Seed { view: u32, light: u32 },
    /// Graded view march of `view` steps with the transmittance table.
    Table { view: u32 },
    /// Converged: `view` graded steps, exact light optical depth.
    Reference { view: u32 },
}

/// What the atmosphere does to a view ray over a stretch of it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Scatter {
    /// Light scattered toward the camera (radiance).
    pub inscatter: DVec3,
    /// Fraction of light from the far end that reaches the camera.
    pub transmittance: DVec3,
}

impl Scatter {
    const NONE: Scatter = Scatter {
        inscatter: DVec3::ZERO,
        transmittance: DVec3::ONE,
    };
}

/// Scattering along the ray from `p` (planet-centred, altitude `h`, metres)
/// in unit direction `d` up to distance `t_max` (∞ for the sky), with the
/// sun in unit direction `sun`.
pub fn scatter(
    atm: &Atmosphere,
    method: Method,
    p: DVec3,
    h: f64,
    d: DVec3,
    t_max: f64,
    sun: DVec3,
) -> Scatter {
    let Some(segment) = air_segment(p, h, d) else {
        return Scatter::NONE;
    };
    let (start, end) = (segment.start, segment.end.min(t_max));
    if !(end > start) {
        return Scatter::NONE;
    }
    let mu = d.dot(sun);
    let phase_r = rayleigh(mu);
    let phase_m = cornette_shanks(mu, atm.mie_g);
    let (sum_r, sum_m, view_depth) = match method {
        Method::Seed { view, light } => seed_march(atm, p, d, start, end, sun, view, light),
        Method::Table { view } => graded_march(atm, p, d, start, end, sun, view, |x, hx| {
            let r = PLANET_RADIUS + hx;
            TransmittanceTable::shared().lookup(r, x.dot(sun) / x.length())
        }),
        Method::Reference { view } => graded_march(atm, p, d, start, end, sun, view, |x, hx| {
            optical_depth_to_top(PLANET_RADIUS + hx, x.dot(sun) / x.length())
        }),
    };
    let inscatter =
        atm.sun_intensity * (sum_r * atm.rayleigh * phase_r + sum_m * (atm.mie * phase_m));
    Scatter {
        inscatter,
        transmittance: atm.transmittance(view_depth),
    }
}

/// The seed's loop (Scratchapixel's published code, with the seed's 8 view
/// and 16 light samples by default). Returns the Rayleigh and Mie sums
/// (transmittance-weighted density × length) and the view optical depth.
#[allow(clippy::too_many_arguments)]
fn seed_march(
    atm: &Atmosphere,
    p: DVec3,
    d: DVec3,
    start: f64,
    end: f64,
    sun: DVec3,
    view: u32,
    light: u32,
) -> (DVec3, DVec3, OpticalDepth) {
    let step = (end - start) / f64::from(view);
    let (mut sum_r, mut sum_m) = (DVec3::ZERO, DVec3::ZERO);
    let mut view_depth = OpticalDepth::default();
    for i in 0..view {
        let x = p + d * (start + step * (f64::from(i) + 0.5));
        let hx = altitude(x);
        let rho = density(hx) * step;
        // The published flaw: the whole segment is added before its
        // midpoint is evaluated.
        view_depth = view_depth + rho;
        let Some((_, exit)) = sphere_distances(x, hx, sun, TOP_RADIUS) else {
            continue;
        };
        let light_step = exit.max(0.0) / f64::from(light);
        let mut light_depth = OpticalDepth::default();
        let mut shadowed = false;
        for j in 0..light {
            let xl = x + sun * (light_step * (f64::from(j) + 0.5));
            let hl = altitude(xl);
            // The published earth-shadow test: only at the samples.
            if hl < 0.0 {
                shadowed = true;
                break;
            }
            light_depth = light_depth + density(hl) * light_step;
        }
        if !shadowed {
            let t = atm.transmittance(view_depth + light_depth);
            sum_r += t * rho.rayleigh;
            sum_m += t * rho.mie;
        }
    }
    (sum_r, sum_m, view_depth)
}

/// The graded march: view points at t = start + L·u², u on a uniform grid,
/// each segment evaluated at its midpoint with the optical depth up to that
/// midpoint (half the segment), the sun's optical depth from `to_sun`, and
/// the earth's shadow tested analytically.
#[allow(clippy::too_many_arguments)]
fn graded_march(
    atm: &Atmosphere,
    p: DVec3,
    d: DVec3,
    start: f64,
    end: f64,
    sun: DVec3,
    view: u32,
    to_sun: impl Fn(DVec3, f64) -> OpticalDepth,
) -> (DVec3, DVec3, OpticalDepth) {
    let length = end - start;
    let n = f64::from(view);
    let (mut sum_r, mut sum_m) = (DVec3::ZERO, DVec3::ZERO);
    let mut depth = OpticalDepth::default();
    let mut a = start;
    for i in 0..view {
        let u = f64::from(i + 1) / n;
        let b = start + length * u * u;
        let len = b - a;
        let x = p + d * (0.5 * (a + b));
        let hx = altitude(x);
        let rho = density(hx);
        let to_mid = depth + rho * (0.5 * len);
        if !in_earth_shadow(x, sun) {
            let t = atm.transmittance(to_mid + to_sun(x, hx));
            sum_r += t * (rho.rayleigh * len);
            sum_m += t * (rho.mie * len);
        }
        depth = depth + rho * len;
        a = b;
    }
    (sum_r, sum_m, depth)
}
