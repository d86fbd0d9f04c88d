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
            color += ks * specular_power(r_dot_v.min(1.0), shininess);
        }
    }
    color * light
}

/// x^shininess for x in [0, 1]. Whole exponents (every scene's so far)
/// are raised by square-and-multiply, a handful of products in a fixed
/// order instead of `powf`'s logarithm and exponential (a profile of the
/// cityscape put `powf` at 4% of a frame); others by `powf`.
#[inline]
fn specular_power(x: f32, shininess: f32) -> f32 {
    const MOST_SQUARINGS: f32 = 65536.0;
    if shininess.fract() != 0.0 || !(0.0..MOST_SQUARINGS).contains(&shininess) {
        return libm::powf(x, shininess);
    }
    let (mut base, mut exponent, mut power) = (x, shininess as u32, 1.0f32);
    while exponent > 0 {
        if exponent & 1 == 1 {
            power *= base;
        }
        base *= base;
        exponent >>= 1;
    }
    power
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_exponents_match_powf() {
        for &n in &[0.0f32, 1.0, 2.0, 25.0, 80.0, 200.0, 300.0] {
            for i in 0..=100 {
                let x = i as f32 / 100.0;
                let (fast, exact) = (specular_power(x, n), libm::powf(x, n));
                assert!(
                    (fast - exact).abs() <= 1e-5 * exact.max(1e-30),
                    "{x}^{n}: {fast} against {exact}"
                );
            }
        }
        assert_eq!(specular_power(0.5, 2.5), libm::powf(0.5, 2.5));
    }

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
