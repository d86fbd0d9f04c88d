//! The sun: where it is at a time of day, and the light it sends.

use std::f64::consts::PI;

use glam::DVec3;

use super::atmosphere::{Atmosphere, PLANET_RADIUS, in_earth_shadow};
use super::transmittance::optical_depth_to_top;

/// Angular radius of the sun's disc (radians).
pub const SUN_ANGULAR_RADIUS: f64 = 0.004_65;
/// Its cosine: a direction is on the disc when its cosine to the sun's
/// centre exceeds this (tested equal to `cos(SUN_ANGULAR_RADIUS)`).
pub const COS_SUN_ANGULAR_RADIUS: f64 = 0.999_989_188_769_480_5;

/// The seed's mapping of a time of day (hours) to the sun's direction, on
/// the YZ plane: θ = π(t − 6)/12, sun = (0, sin θ, cos θ). It rises at +Z
/// at 6:00, stands overhead at noon and sets at −Z at 18:00.
pub fn sun_direction(time_of_day: f64) -> DVec3 {
    let theta = PI * (time_of_day - 6.0) / 12.0;
    DVec3::new(0.0, libm::sin(theta), libm::cos(theta))
}

/// The fraction of the sun's disc above the horizon plane, for a disc whose
/// centre stands at `elevation` radians: the area of the disc above a chord
/// at signed distance α = elevation / radius from its centre,
/// (π/2 + asin α + α√(1 − α²)) / π. It makes the sun light fade smoothly
/// as the disc crosses the horizon instead of popping off.
pub fn visible_fraction(elevation: f64) -> f64 {
    let a = (elevation / SUN_ANGULAR_RADIUS).clamp(-1.0, 1.0);
    ((PI / 2.0 + libm::asin(a) + a * (1.0 - a * a).sqrt()) / PI).clamp(0.0, 1.0)
}

/// Sunlight arriving at altitude `h` metres above the scene origin: the
/// sun's intensity times the transmittance toward it, times the visible
/// fraction of its disc, divided by π so that a white diffuse surface
/// facing the sun reflects the radiance a Lambertian one would (dusk's
/// Phong term has no 1/π).
pub fn sunlight(atm: &Atmosphere, sun: DVec3, h: f64) -> DVec3 {
    let p = DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
    let elevation = libm::asin(sun.y.clamp(-1.0, 1.0));
    let fraction = visible_fraction(elevation);
    if fraction == 0.0 || in_earth_shadow(p, sun) && sun.y < -SUN_ANGULAR_RADIUS {
        return DVec3::ZERO;
    }
    // Toward the centre of the disc, or its visible top edge once the
    // centre is below the horizon.
    let mu = sun.y.max(0.0);
    let t = atm.transmittance(optical_depth_to_top(PLANET_RADIUS + h, mu));
    atm.sun_intensity * t * (fraction / PI)
}

#[cfg(test)]
// Tests compute expected values with std's functions; pixels never do.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    #[test]
    fn the_discs_cosine_is_its_radius_cosine() {
        assert_eq!(COS_SUN_ANGULAR_RADIUS, libm::cos(SUN_ANGULAR_RADIUS));
    }

    #[test]
    fn the_seed_s_clock() {
        assert!((sun_direction(6.0) - DVec3::Z).length() < 1e-12);
        assert!((sun_direction(12.0) - DVec3::Y).length() < 1e-12);
        assert!((sun_direction(18.0) + DVec3::Z).length() < 1e-12);
        assert!(sun_direction(17.0).y > 0.0 && sun_direction(17.0).z < 0.0);
    }

    #[test]
    fn disc_fraction_fades_smoothly() {
        assert_eq!(visible_fraction(1.0), 1.0);
        assert_eq!(visible_fraction(-1.0), 0.0);
        assert!((visible_fraction(0.0) - 0.5).abs() < 1e-12);
        let mut last = 0.0;
        for k in -100..=100 {
            let f = visible_fraction(f64::from(k) * SUN_ANGULAR_RADIUS / 80.0);
            assert!(f >= last);
            last = f;
        }
    }

    #[test]
    fn sunlight_reddens_and_fades_at_sunset() {
        let atm = Atmosphere::new(1.0, 0.76, 20.0);
        let noon = sunlight(&atm, sun_direction(12.0), 1.0);
        let low = sunlight(
            &atm,
            DVec3::new(0.0, 2f64.to_radians().sin(), -1.0).normalize(),
            1.0,
        );
        let set = sunlight(&atm, sun_direction(18.2), 1.0);
        assert!(noon.z / noon.x > 0.7, "noon sun is near white: {noon}");
        assert!(low.z / low.x < 0.1, "low sun is red: {low}");
        assert_eq!(set, DVec3::ZERO, "after the disc is gone");
        // Transmittance at 2°, measured in the technical notes: about
        // (0.28, 0.066, 0.0036) with these constants' kin.
        let t = low / (atm.sun_intensity / PI);
        assert!(t.x > 0.15 && t.x < 0.45 && t.z < 0.02, "{t}");
    }
}
