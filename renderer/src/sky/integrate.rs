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
    density_f32, sphere_distances,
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
    pub(crate) const NONE: Scatter = Scatter {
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
    let Some(sums) = scatter_sums(atm, method, p, h, d, t_max, sun) else {
        return Scatter::NONE;
    };
    Scatter {
        inscatter: sums.radiance(atm, d.dot(sun)),
        transmittance: atm.transmittance(sums.view_depth),
    }
}

/// The integrals behind [`scatter`] before the phase functions and the
/// sun's intensity are applied: smooth in the view direction (the phase
/// functions, peaked toward the sun, are not), so they interpolate well.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ScatterSums {
    /// Σ transmittance × Rayleigh density × length.
    pub rayleigh: DVec3,
    /// Σ transmittance × Mie density × length.
    pub mie: DVec3,
    pub view_depth: OpticalDepth,
    /// Where the ray meets the planet's ground, if it does within its
    /// length.
    pub ground_distance: Option<f64>,
    /// The planet's ground seen at its end, through the air (radiance; 0
    /// until [`super::GroundLight::add_seen`] sets it).
    pub ground: DVec3,
}

impl ScatterSums {
    /// The radiance arriving from the ray for a view at cosine `mu` to the
    /// sun: the in-scattered light, plus the ground seen, if any.
    pub fn radiance(&self, atm: &Atmosphere, mu: f64) -> DVec3 {
        let phase_r = rayleigh(mu);
        let phase_m = cornette_shanks(mu, atm.mie_g);
        atm.sun_intensity
            * (self.rayleigh * atm.rayleigh * phase_r + self.mie * (atm.mie * phase_m))
            + self.ground
    }
}

/// The sums of the scattering integral along the ray; `None` where the
/// ray meets no air.
pub fn scatter_sums(
    atm: &Atmosphere,
    method: Method,
    p: DVec3,
    h: f64,
    d: DVec3,
    t_max: f64,
    sun: DVec3,
) -> Option<ScatterSums> {
    let segment = air_segment(p, h, d)?;
    let (start, end) = (segment.start, segment.end.min(t_max));
    if !(end > start) {
        return None;
    }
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
    Some(ScatterSums {
        rayleigh: sum_r,
        mie: sum_m,
        view_depth,
        ground_distance: (segment.hits_ground && segment.end <= t_max).then_some(segment.end),
        ground: DVec3::ZERO,
    })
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

/// The graded march: the view ray is split where it enters and leaves the
/// planet's shadow (found analytically, so the boundary is exact rather
/// than a sample's guess); each piece is marched at t = a + L·u², u on a
/// uniform grid, each step evaluated at its midpoint with the optical depth
/// up to that midpoint (half the step). Shadowed pieces only add optical
/// depth, with a quarter of the steps. The sun's optical depth comes from
/// `to_sun`.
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
    let (mut sum_r, mut sum_m) = (DVec3::ZERO, DVec3::ZERO);
    let mut depth = OpticalDepth::default();
    for (a0, b0, lit) in lit_pieces(p, d, start, end, sun) {
        let steps = if lit { view } else { (view / 4).max(1) };
        let (length, n) = (b0 - a0, f64::from(steps));
        let mut a = a0;
        for i in 0..steps {
            let u = f64::from(i + 1) / n;
            let b = a0 + length * u * u;
            let len = b - a;
            let x = p + d * (0.5 * (a + b));
            let hx = altitude(x);
            let rho = density_f32(hx);
            if lit {
                let to_mid = depth + rho * (0.5 * len);
                let t = atm.transmittance_f32(to_mid + to_sun(x, hx));
                sum_r += t * (rho.rayleigh * len);
                sum_m += t * (rho.mie * len);
            }
            depth = depth + rho * len;
            a = b;
        }
    }
    (sum_r, sum_m, depth)
}

/// [start, end] split into at most three pieces, each lit by the sun or in
/// the planet's shadow: the shadow is the half-cylinder of radius R behind
/// the planet, {x : x·s < 0, |x − (x·s)s| < R}.
/// (Returned as an iterator over a fixed array: this runs for every sky and
/// fog evaluation, and a `Vec` here cost 3% of a frame in allocations.)
pub(super) fn lit_pieces(
    p: DVec3,
    d: DVec3,
    start: f64,
    end: f64,
    sun: DVec3,
) -> impl Iterator<Item = (f64, f64, bool)> {
    // The shadow lies behind the planet, where x·s < 0; a point of the
    // piece is at most max(|start|, |end|)·|d| from p, so if p·s exceeds
    // that (the sun well up, the path scene-sized) none of it is in the
    // shadow and the cylinder need not be solved. The same pieces either
    // way, for any d within 1e-6 of unit length.
    let reach = start.abs().max(end.abs()) * (1.0 + 1e-6);
    let shadow = (p.dot(sun) <= reach)
        .then(|| shadow_interval(p, d, sun))
        .flatten()
        .map(|(a, b)| (a.max(start), b.min(end)))
        .filter(|(a, b)| b > a);
    let pieces = match shadow {
        None => [(start, end, true), (end, end, true), (end, end, true)],
        Some((a, b)) => [(start, a, true), (a, b, false), (b, end, true)],
    };
    pieces.into_iter().filter(|(x, y, _)| y > x)
}

/// Where the line p + t·d is inside the shadow half-cylinder, if anywhere.
fn shadow_interval(p: DVec3, d: DVec3, sun: DVec3) -> Option<(f64, f64)> {
    let p_perp = p - p.dot(sun) * sun;
    let d_perp = d - d.dot(sun) * sun;
    let a = d_perp.length_squared();
    let (mut t0, mut t1) = if a < 1e-300 {
        // Parallel to the axis: inside for all t or none.
        if p_perp.length_squared() >= PLANET_RADIUS * PLANET_RADIUS {
            return None;
        }
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        let b = p_perp.dot(d_perp);
        let c = p_perp.length_squared() - PLANET_RADIUS * PLANET_RADIUS;
        let disc = b * b - a * c;
        if !(disc >= 0.0) {
            return None;
        }
        let q = -(b + b.signum() * disc.sqrt());
        let (r0, r1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
        (r0.min(r1), r0.max(r1))
    };
    // The behind-the-planet half: (p + t·d)·s < 0.
    let (ps, ds) = (p.dot(sun), d.dot(sun));
    if ds == 0.0 {
        if ps >= 0.0 {
            return None;
        }
    } else {
        let t_plane = -ps / ds;
        if ds > 0.0 {
            t1 = t1.min(t_plane);
        } else {
            t0 = t0.max(t_plane);
        }
    }
    (t1 > t0).then_some((t0, t1))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pieces as they were before the short cut: the shadow cylinder
    /// always solved.
    fn solved(p: DVec3, d: DVec3, start: f64, end: f64, sun: DVec3) -> Vec<(f64, f64, bool)> {
        let shadow = shadow_interval(p, d, sun)
            .map(|(a, b)| (a.max(start), b.min(end)))
            .filter(|(a, b)| b > a);
        let pieces = match shadow {
            None => [(start, end, true), (end, end, true), (end, end, true)],
            Some((a, b)) => [(start, a, true), (a, b, false), (b, end, true)],
        };
        pieces.into_iter().filter(|(x, y, _)| y > x).collect()
    }

    #[test]
    fn the_short_cut_past_the_shadow_leaves_the_pieces_as_they_were() {
        let mut shadowed = 0;
        for sun_e in [60.0f64, 5.0, 0.5, 0.0, -0.5, -3.0, -12.0] {
            let e = sun_e.to_radians();
            let sun = DVec3::new(0.0, libm::sin(e), libm::cos(e));
            for h in [0.0, 50.0, 3_000.0] {
                let p = DVec3::new(120.0, PLANET_RADIUS + h, -40.0);
                for k in 0..24 {
                    let a = f64::from(k) * 0.7;
                    let d = DVec3::new(libm::sin(a), libm::cos(a * 1.3) * 0.4, libm::cos(a))
                        .normalize();
                    for end in [10.0, 5_000.0, 200_000.0, 3e6] {
                        let fast: Vec<_> = lit_pieces(p, d, 0.0, end, sun).collect();
                        let want = solved(p, d, 0.0, end, sun);
                        shadowed += usize::from(want.iter().any(|piece| !piece.2));
                        assert_eq!(fast, want, "sun {sun_e}° h {h} d {d} end {end}");
                    }
                }
            }
        }
        assert!(shadowed > 20, "only {shadowed} paths met the shadow");
    }
}
