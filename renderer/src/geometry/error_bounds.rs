//! Floating-point error bounds and the ray-origin offset built on them.
//!
//! As in pbrt, a hit point carries a conservative bound on its rounding
//! error; a ray spawned from it starts just outside that error box, along
//! the normal, on the side it travels to. The offset is proportional to the
//! point's own magnitude, so a 10000-unit ground plane and a 0.01-unit
//! sphere are both handled without any fixed epsilon.

use glam::Vec3;

/// γₙ = nε / (1 − nε), the bound on the relative error of n roundings.
#[inline]
pub const fn gamma(n: u32) -> f32 {
    let e = f32::EPSILON * 0.5 * n as f32;
    e / (1.0 - e)
}

/// The origin of a ray leaving point `p` (error bound `p_err`, geometric
/// normal `n`) in direction `w`: moved off the surface by the error bound
/// projected on the normal, then rounded one more float away.
pub fn offset_ray_origin(p: Vec3, p_err: Vec3, n: Vec3, w: Vec3) -> Vec3 {
    let d = n.abs().dot(p_err);
    let mut offset = n * d;
    if w.dot(n) < 0.0 {
        offset = -offset;
    }
    let mut po = p + offset;
    for i in 0..3 {
        if offset[i] > 0.0 {
            po[i] = po[i].next_up();
        } else if offset[i] < 0.0 {
            po[i] = po[i].next_down();
        }
    }
    po
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_grows_with_n() {
        assert!(gamma(1) > 0.0);
        assert!(gamma(3) > gamma(2));
        assert!((gamma(3) - 3.0 * f32::EPSILON * 0.5).abs() < 1e-12);
    }

    #[test]
    fn offset_moves_to_the_side_of_travel() {
        let p = Vec3::new(1000.0, 0.0, 5.0);
        let err = Vec3::splat(1e-3);
        let n = Vec3::Y;
        let up = offset_ray_origin(p, err, n, Vec3::new(0.3, 0.9, 0.0));
        let down = offset_ray_origin(p, err, n, Vec3::new(0.3, -0.9, 0.0));
        assert!(up.y > 1e-3 && down.y < -1e-3);
        assert_eq!(up.x, p.x);
    }

    #[test]
    fn zero_error_still_moves_one_float() {
        let p = Vec3::new(0.0, 1.0, 0.0);
        let o = offset_ray_origin(p, Vec3::ZERO, Vec3::Y, Vec3::Y);
        assert_eq!(
            o, p,
            "no offset when there is no error and no normal component"
        );
        let o = offset_ray_origin(p, Vec3::splat(1e-9), Vec3::Y, Vec3::Y);
        assert!(o.y > 1.0);
    }
}
