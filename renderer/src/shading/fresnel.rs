//! Schlick's Fresnel approximation and the seed's light-mixing weights.
//!
//! The seed (section 2, after Graphics Compendium ch. 33) splits a hit's
//! colour into direct, reflected and refracted parts:
//! direct = (1−r)(1−t), reflected = r(1−t) + t·F, refracted = t(1−F),
//! where r is the material's reflectivity, t its transparency and F the
//! Fresnel reflectance. The three sum to 1 for any r, t in [0, 1].

/// The two sides of a surface crossing, as refractive indices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interface {
    /// Index on the side the ray comes from.
    pub n1: f32,
    /// Index on the side it goes to.
    pub n2: f32,
}

impl Interface {
    /// A ray entering (`entering`) or leaving a material of index `ior`
    /// surrounded by air: leaving swaps the indices (the seed flips the
    /// normal and takes the reciprocal index).
    pub fn new(ior: f32, entering: bool) -> Self {
        if entering {
            Self { n1: 1.0, n2: ior }
        } else {
            Self { n1: ior, n2: 1.0 }
        }
    }
}

/// Schlick's Fresnel reflectance at a crossing where the incident ray makes
/// `cos_i` with the normal.
///
/// Uses the cosine of the larger angle, the one on the less dense side: the
/// incident angle when entering a denser medium, the transmitted angle when
/// leaving one (using the incident angle there is a known mistake). Under
/// total internal reflection F = 1; with equal indices there is no
/// interface and F = 0.
pub fn schlick(cos_i: f32, interface: Interface) -> f32 {
    let Interface { n1, n2 } = interface;
    if n1 == n2 {
        return 0.0;
    }
    let cos_i = cos_i.clamp(0.0, 1.0);
    let cos = if n1 <= n2 {
        cos_i
    } else {
        let eta = n1 / n2;
        let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
        if sin2_t >= 1.0 {
            return 1.0;
        }
        (1.0 - sin2_t).sqrt()
    };
    let r0 = ((n1 - n2) / (n1 + n2)).powi(2);
    let m = 1.0 - cos;
    let m5 = m * m * m * m * m;
    r0 + (1.0 - r0) * m5
}

/// How a hit's colour is split between its three sources.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixWeights {
    pub direct: f32,
    pub reflected: f32,
    pub refracted: f32,
}

impl MixWeights {
    /// The seed's mixing for reflectivity `r`, transparency `t` and Fresnel
    /// reflectance `f`.
    pub fn new(r: f32, t: f32, f: f32) -> Self {
        Self {
            direct: (1.0 - r) * (1.0 - t),
            reflected: r * (1.0 - t) + t * f,
            refracted: t * (1.0 - f),
        }
    }
}

#[cfg(test)]
// Tests compute expected values with std's functions; pixels never do.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    #[test]
    fn normal_incidence_is_r0() {
        for n in [1.1f32, 1.33, 1.5, 1.7, 3.0] {
            let r0 = ((n - 1.0) / (n + 1.0)).powi(2);
            let enter = schlick(1.0, Interface::new(n, true));
            let leave = schlick(1.0, Interface::new(n, false));
            assert!((enter - r0).abs() < 1e-7, "entering n = {n}");
            assert!((leave - r0).abs() < 1e-7, "leaving n = {n}");
        }
    }

    #[test]
    fn grazing_tends_to_one() {
        let f = schlick(1e-4, Interface::new(1.5, true));
        assert!(f > 0.999, "{f}");
        assert!(schlick(0.0, Interface::new(1.5, true)) == 1.0);
    }

    #[test]
    fn monotone_in_angle() {
        let mut last = 0.0;
        for i in (0..=100).rev() {
            let f = schlick(i as f32 / 100.0, Interface::new(1.5, true));
            assert!(f >= last);
            last = f;
        }
    }

    #[test]
    fn total_internal_reflection_gives_one() {
        let critical_cos = (1.0f32 - (1.0 / 1.5f32).powi(2)).sqrt();
        assert_eq!(
            schlick(critical_cos - 1e-3, Interface::new(1.5, false)),
            1.0
        );
        assert!(schlick(critical_cos + 1e-3, Interface::new(1.5, false)) < 1.0);
    }

    #[test]
    fn leaving_uses_the_transmitted_angle() {
        // Leaving glass at 30° inside is the same crossing as entering at
        // the matching outside angle: F must agree.
        let inside = 30f32.to_radians();
        let outside = (1.5 * inside.sin()).asin();
        let leave = schlick(inside.cos(), Interface::new(1.5, false));
        let enter = schlick(outside.cos(), Interface::new(1.5, true));
        assert!((leave - enter).abs() < 1e-6, "{leave} vs {enter}");
    }

    #[test]
    fn no_interface_no_reflection() {
        assert_eq!(schlick(0.3, Interface::new(1.0, true)), 0.0);
        assert_eq!(schlick(0.3, Interface::new(1.0, false)), 0.0);
    }

    #[test]
    fn weights_sum_to_one() {
        for r in 0..=10 {
            for t in 0..=10 {
                for f in 0..=10 {
                    let w = MixWeights::new(r as f32 / 10.0, t as f32 / 10.0, f as f32 / 10.0);
                    let sum = w.direct + w.reflected + w.refracted;
                    assert!((sum - 1.0).abs() < 1e-6);
                    assert!(w.direct >= 0.0 && w.reflected >= 0.0 && w.refracted >= 0.0);
                }
            }
        }
    }
}
