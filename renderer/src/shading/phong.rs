//! Phong direct lighting from one light.

use glam::Vec3;

use super::reflect;

/// Diffuse plus Phong specular light leaving a surface toward the viewer.
///
/// `n` is the unit normal on the viewer's side, `to_viewer` and `to_light`
/// unit vectors, `light` the light's colour at the point (already
/// attenuated and shadowed). Zero when the light is behind the surface.
/// `shininess` 0 gives a flat specular term of `ks` over the lit side.
#[inline]
pub fn phong(
    kd: Vec3,
    ks: Vec3,
    shininess: f32,
    n: Vec3,
    to_viewer: Vec3,
    to_light: Vec3,
    light: Vec3,
) -> Vec3 {
    let n_dot_l = n.dot(to_light);
    if n_dot_l <= 0.0 {
        return Vec3::ZERO;
    }
    let mut color = kd * n_dot_l;
    if ks != Vec3::ZERO {
        let r_dot_v = reflect(-to_light, n).dot(to_viewer);
        if r_dot_v > 0.0 {
            color += ks * libm::powf(r_dot_v.min(1.0), shininess);
        }
    }
    color * light
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambert_cosine() {
        let l = Vec3::new(0.0, 1.0, 1.0).normalize();
        let c = phong(Vec3::ONE, Vec3::ZERO, 0.0, Vec3::Y, Vec3::Y, l, Vec3::ONE);
        assert!((c.x - l.y).abs() < 1e-6);
    }

    #[test]
    fn back_lit_is_dark() {
        let c = phong(
            Vec3::ONE,
            Vec3::ONE,
            10.0,
            Vec3::Y,
            Vec3::Y,
            -Vec3::Y,
            Vec3::ONE,
        );
        assert_eq!(c, Vec3::ZERO);
    }

    #[test]
    fn highlight_peaks_at_mirror_direction() {
        let l = Vec3::new(1.0, 1.0, 0.0).normalize();
        let mirror = Vec3::new(-1.0, 1.0, 0.0).normalize();
        let off = Vec3::new(-0.5, 1.0, 0.0).normalize();
        let spec = |v| phong(Vec3::ZERO, Vec3::ONE, 50.0, Vec3::Y, v, l, Vec3::ONE).x;
        assert!((spec(mirror) - 1.0).abs() < 1e-5);
        assert!(spec(off) < 0.5);
    }

    #[test]
    fn zero_shininess_is_finite() {
        let l = Vec3::new(1.0, 1.0, 0.0).normalize();
        let c = phong(
            Vec3::ZERO,
            Vec3::ONE,
            0.0,
            Vec3::Y,
            Vec3::new(-1.0, 1.0, 0.0).normalize(),
            l,
            Vec3::ONE,
        );
        assert!(c.is_finite() && (c.x - 1.0).abs() < 1e-6);
    }
}
