//! Mirror reflection and refraction directions.

use glam::Vec3;

/// Mirror direction of `d` about the unit normal `n` (either orientation).
#[inline]
pub fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * d.dot(n) * n
}

/// Refracted direction of the unit direction `d` through a surface with
/// unit normal `n` facing against `d` (dot(d, n) ≤ 0), going from index
/// `n1` into index `n2`; `None` under total internal reflection (Snell's
/// law: n1 sin θi = n2 sin θt).
#[inline]
pub fn refract(d: Vec3, n: Vec3, n1: f32, n2: f32) -> Option<Vec3> {
    if n1 == n2 {
        return Some(d);
    }
    let eta = n1 / n2;
    let cos_i = (-d.dot(n)).clamp(0.0, 1.0);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((eta * d + (eta * cos_i - cos_t) * n).normalize())
}

#[cfg(test)]
// Tests compute expected values with std's functions; pixels never do.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    #[test]
    fn reflection_mirrors_the_normal_component() {
        let d = Vec3::new(1.0, -1.0, 0.0).normalize();
        let r = reflect(d, Vec3::Y);
        assert!((r - Vec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-6);
        assert_eq!(
            reflect(d, -Vec3::Y),
            r,
            "normal orientation does not matter"
        );
    }

    #[test]
    fn snell_law_holds() {
        for deg in [0.0f32, 10.0, 30.0, 45.0, 60.0, 80.0, 89.0] {
            let th = deg.to_radians();
            let d = Vec3::new(th.sin(), -th.cos(), 0.0);
            let t = refract(d, Vec3::Y, 1.0, 1.5).unwrap();
            assert!((t.length() - 1.0).abs() < 1e-6);
            assert!((1.0 * th.sin() - 1.5 * t.x).abs() < 1e-6, "at {deg}°");
            assert!(t.y < 0.0, "continues through the surface");
        }
    }

    #[test]
    fn equal_indices_pass_straight_through() {
        let d = Vec3::new(0.3, -0.8, 0.1).normalize();
        let t = refract(d, Vec3::Y, 1.33, 1.33).unwrap();
        assert!((t - d).length() < 1e-6);
    }

    #[test]
    fn total_internal_reflection_past_critical_angle() {
        let critical = (1.0f32 / 1.5).asin();
        let at = |th: f32| Vec3::new(th.sin(), -th.cos(), 0.0);
        assert!(refract(at(critical - 1e-3), Vec3::Y, 1.5, 1.0).is_some());
        assert!(refract(at(critical + 1e-3), Vec3::Y, 1.5, 1.0).is_none());
        let grazing = refract(at(critical - 1e-6), Vec3::Y, 1.5, 1.0).unwrap();
        assert!(grazing.is_finite() && (grazing.length() - 1.0).abs() < 1e-5);
    }
}
