//! The atmosphere model: a planet and its air as concentric spheres, with
//! Rayleigh and Mie scattering whose densities fall off exponentially with
//! altitude (Nishita et al. 1993).
//!
//! Constants are those of Bruneton's "Precomputed Atmospheric Scattering: a
//! New Implementation" (2017), which are consistent with Rayleigh's λ⁻⁴ law
//! at 680, 550 and 440 nm and with a clear-sky Mie aerosol; Scratchapixel's
//! table (used by the seed) puts red Rayleigh about 35% lower and Mie 5×
//! higher. `turbidity` scales the Mie density (2–5 gives a hazy day).
//!
//! All geometry is in f64 and in metres, with the planet's centre at the
//! origin: a scene point (x, y, z) sits at (x, R + y, z). An f32 position at
//! 6.36e6 m resolves only 0.5 m, and |p|² − R² for a point 1 m up loses
//! about 30% of its digits in f32 (see the tests); in f64, and with the
//! altitude carried explicitly where it matters, it is exact enough.

use glam::DVec3;

use super::fast;

/// Planet radius (m), Bruneton 2017.
pub const PLANET_RADIUS: f64 = 6_360_000.0;
/// Radius of the top of the atmosphere (m), Bruneton 2017.
pub const TOP_RADIUS: f64 = 6_420_000.0;
/// Rayleigh scale height (m).
pub const RAYLEIGH_SCALE_HEIGHT: f64 = 8000.0;
/// Mie scale height (m).
pub const MIE_SCALE_HEIGHT: f64 = 1200.0;
/// Rayleigh scattering coefficients at sea level, per metre (R, G, B).
pub const RAYLEIGH_SCATTERING: DVec3 = DVec3::new(5.802e-6, 13.558e-6, 33.1e-6);
/// Mie scattering coefficient at sea level, per metre (grey).
pub const MIE_SCATTERING: f64 = 3.996e-6;
/// Mie extinction over scattering (absorption by aerosols).
pub const MIE_EXTINCTION_RATIO: f64 = 4.44 / 3.996;

/// A configured atmosphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Atmosphere {
    pub rayleigh: DVec3,
    pub mie: f64,
    pub mie_extinction: f64,
    /// Mie phase asymmetry g in [0, 1).
    pub mie_g: f64,
    /// Solar irradiance scale (the seed's "sun intensity").
    pub sun_intensity: f64,
}

impl Atmosphere {
    pub fn new(turbidity: f64, mie_g: f64, sun_intensity: f64) -> Self {
        Self {
            rayleigh: RAYLEIGH_SCATTERING,
            mie: MIE_SCATTERING * turbidity,
            mie_extinction: MIE_SCATTERING * MIE_EXTINCTION_RATIO * turbidity,
            mie_g,
            sun_intensity,
        }
    }

    /// Transmittance for optical depths (Rayleigh, Mie) per unit density.
    #[inline]
    pub fn transmittance(&self, depth: OpticalDepth) -> DVec3 {
        let tau = self.optical_thickness(depth);
        DVec3::new(libm::exp(-tau.x), libm::exp(-tau.y), libm::exp(-tau.z))
    }

    /// [`Atmosphere::transmittance`] through the f32 [`fast::exp`] (within
    /// 2 ulp of f32, and at least 1.2e-38): for a per-ray lookup whose
    /// result ends in an f32 pixel.
    #[inline]
    pub fn transmittance_f32(&self, depth: OpticalDepth) -> DVec3 {
        (-self.optical_thickness(depth))
            .as_vec3()
            .map(fast::exp)
            .as_dvec3()
    }

    /// The RGB optical thickness τ of optical depths (Rayleigh, Mie).
    #[inline]
    fn optical_thickness(&self, depth: OpticalDepth) -> DVec3 {
        self.rayleigh * depth.rayleigh + DVec3::splat(self.mie_extinction * depth.mie)
    }
}

/// Integrated density along a path, Rayleigh and Mie, in metres of
/// sea-level-equivalent air.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OpticalDepth {
    pub rayleigh: f64,
    pub mie: f64,
}

impl std::ops::Add for OpticalDepth {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            rayleigh: self.rayleigh + o.rayleigh,
            mie: self.mie + o.mie,
        }
    }
}

impl std::ops::Mul<f64> for OpticalDepth {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self {
            rayleigh: self.rayleigh * k,
            mie: self.mie * k,
        }
    }
}

/// Relative densities (Rayleigh, Mie) at altitude `h` metres. The altitude
/// is clamped at 0: a sample inside the planet must not overflow exp.
#[inline]
pub fn density(h: f64) -> OpticalDepth {
    let h = h.max(0.0);
    OpticalDepth {
        rayleigh: libm::exp(-h / RAYLEIGH_SCALE_HEIGHT),
        mie: libm::exp(-h / MIE_SCALE_HEIGHT),
    }
}

/// [`density`] through the f32 [`fast::exp`] (within 2 ulp of f32, and at
/// least 1.2e-38), for the march's inner loop.
#[inline]
pub fn density_f32(h: f64) -> OpticalDepth {
    let h = h.max(0.0);
    OpticalDepth {
        rayleigh: f64::from(fast::exp((-h / RAYLEIGH_SCALE_HEIGHT) as f32)),
        mie: f64::from(fast::exp((-h / MIE_SCALE_HEIGHT) as f32)),
    }
}

/// Altitude of a point given relative to the planet's centre.
#[inline]
pub fn altitude(p: DVec3) -> f64 {
    p.length() - PLANET_RADIUS
}

/// A ray's meeting with the sphere of radius `r` about the planet's centre,
/// from point `p` at altitude `h` (given, not re-derived) in unit direction
/// `d`: the two distances, or `None` if it misses. c = |p|² − r² is formed
/// as (h − (r − R))·(|p| + r), which keeps its digits for points near the
/// sphere.
#[inline]
pub fn sphere_distances(p: DVec3, h: f64, d: DVec3, r: f64) -> Option<(f64, f64)> {
    let b = p.dot(d);
    let radius = PLANET_RADIUS + h;
    let c = (h - (r - PLANET_RADIUS)) * (radius + r);
    let disc = b * b - c;
    if !(disc >= 0.0) {
        return None;
    }
    let sq = disc.sqrt();
    // Stable roots: q = −(b + sign(b)·√disc).
    let q = -(b + b.signum() * sq);
    if q == 0.0 {
        return Some((0.0, 0.0));
    }
    let (t0, t1) = (q, c / q);
    Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
}

/// Where a ray from `p` (altitude `h`) in direction `d` runs through air:
/// from its entry into the atmosphere (0 if inside) to where it leaves it
/// or meets the ground, and whether it meets the ground. `None` if it never
/// enters the atmosphere. Decided once here, and passed on, so that no
/// later step re-derives "does it hit the ground" from nearly equal floats.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirSegment {
    pub start: f64,
    pub end: f64,
    pub hits_ground: bool,
}

pub fn air_segment(p: DVec3, h: f64, d: DVec3) -> Option<AirSegment> {
    let (t0, t1) = sphere_distances(p, h, d, TOP_RADIUS)?;
    if t1 <= 0.0 {
        return None;
    }
    let start = t0.max(0.0);
    let mut end = t1;
    let mut hits_ground = false;
    if let Some((g0, _)) = sphere_distances(p, h.max(0.0), d, PLANET_RADIUS) {
        // Only a ground hit ahead counts; from on the ground (h = 0) a
        // ray going down hits at once, one going up or level never does.
        if g0 >= 0.0 && (h > 0.0 || d.dot(p) < 0.0) {
            end = end.min(g0);
            hits_ground = true;
        }
    }
    (end > start).then_some(AirSegment {
        start,
        end,
        hits_ground,
    })
}

/// Whether the planet blocks the sun (unit direction `s`) from point `p`:
/// p is in the planet's shadow cylinder, on its far side. Analytic, so a
/// light ray that clips the planet between samples cannot leak light.
#[inline]
pub fn in_earth_shadow(p: DVec3, s: DVec3) -> bool {
    let along = p.dot(s);
    along < 0.0 && (p - along * s).length_squared() < PLANET_RADIUS * PLANET_RADIUS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ground_distance_from_one_metre_is_exact_in_f64_and_wrong_in_f32() {
        // A camera 1 m up looking 45° down meets flat-ish ground at √2 m.
        let h = 1.0;
        let p = DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
        let d = DVec3::new(1.0, -1.0, 0.0).normalize();
        let (t0, _) = sphere_distances(p, h, d, PLANET_RADIUS).unwrap();
        assert!((t0 - 2f64.sqrt()).abs() < 1e-6, "{t0}");
        // The naive f32 quadratic: c = |p|² − R² in f32.
        let (pf, df, rf) = (p.as_vec3(), d.as_vec3(), PLANET_RADIUS as f32);
        let b = pf.dot(df);
        let c = pf.dot(pf) - rf * rf;
        let naive = -b - (b * b - c).max(0.0).sqrt();
        let error = (f64::from(naive) - t0).abs() / t0;
        assert!(
            error > 0.05,
            "naive f32 is off by {error} (expected badly wrong)"
        );
    }

    #[test]
    fn segments_for_up_level_and_down_rays() {
        let h = 2.0;
        let p = DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
        let up = air_segment(p, h, DVec3::Y).unwrap();
        assert!(!up.hits_ground && (up.end - (TOP_RADIUS - PLANET_RADIUS - h)).abs() < 1e-6);
        let level = air_segment(p, h, DVec3::X).unwrap();
        assert!(
            !level.hits_ground,
            "a level ray from 2 m clears the curved ground"
        );
        let down = air_segment(p, h, DVec3::new(0.0, -1.0, 0.0)).unwrap();
        assert!(down.hits_ground && (down.end - h).abs() < 1e-9);
        // On the ground exactly: level does not hit, a hair down does.
        let p0 = DVec3::new(0.0, PLANET_RADIUS, 0.0);
        assert!(!air_segment(p0, 0.0, DVec3::X).unwrap().hits_ground);
        let hair = DVec3::new(1.0, -1e-9, 0.0).normalize();
        assert!(air_segment(p0, 0.0, hair).is_none_or(|s| s.hits_ground));
    }

    #[test]
    fn outside_the_atmosphere() {
        let h = 100_000.0;
        let p = DVec3::new(0.0, PLANET_RADIUS + h, 0.0);
        assert!(
            air_segment(p, h, DVec3::Y).is_none(),
            "looking away: no air"
        );
        let s = air_segment(p, h, -DVec3::Y).unwrap();
        assert!((s.start - (h - 60_000.0)).abs() < 1e-6 && s.hits_ground);
    }

    #[test]
    fn earth_shadow() {
        let s = DVec3::Z;
        assert!(!in_earth_shadow(
            DVec3::new(0.0, PLANET_RADIUS + 10.0, 0.0),
            s
        ));
        assert!(in_earth_shadow(
            DVec3::new(0.0, PLANET_RADIUS - 10.0, -1.0),
            s
        ));
        assert!(in_earth_shadow(
            DVec3::new(0.0, 0.0, -PLANET_RADIUS - 1000.0),
            s
        ));
        assert!(!in_earth_shadow(
            DVec3::new(0.0, PLANET_RADIUS + 10_000.0, -1e5),
            s
        ));
    }

    #[test]
    fn density_never_overflows() {
        let d = density(-110_000.0);
        assert_eq!(d.rayleigh, 1.0);
        assert!(density(1e9).mie == 0.0 && density(1e9).rayleigh == 0.0);
    }
}
