//! The square [-1, 1]² in the plane y = 0, outward normal +y.

use glam::Vec3;

use super::{Span, SurfacePoint, point_on_ray};

pub(super) fn span(o: Vec3, d: Vec3) -> Option<Span> {
    if d.y == 0.0 {
        return None;
    }
    let t = -o.y / d.y;
    let p = o + d * t;
    if !(p.x.abs() <= 1.0 && p.z.abs() <= 1.0) {
        return None;
    }
    Some(Span {
        t: [t, t],
        face: [0, 0],
    })
}

pub(super) fn surface(o: Vec3, d: Vec3, t: f32) -> SurfacePoint {
    let (mut p, mut p_err) = point_on_ray(o, d, t);
    p.y = 0.0;
    p_err.y = 0.0;
    SurfacePoint {
        p,
        p_err,
        n: Vec3::Y,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hit_from_either_side() {
        let s = span(Vec3::new(0.5, 2.0, 0.0), Vec3::NEG_Y).unwrap();
        assert_eq!(s.t, [2.0, 2.0]);
        let s = span(Vec3::new(0.5, -2.0, 0.0), Vec3::Y).unwrap();
        assert_eq!(s.t, [2.0, 2.0]);
    }

    #[test]
    fn miss_outside_square_and_parallel() {
        assert!(span(Vec3::new(1.5, 2.0, 0.0), Vec3::NEG_Y).is_none());
        assert!(span(Vec3::new(0.0, 2.0, 0.0), Vec3::X).is_none());
    }

    #[test]
    fn surface_is_exactly_on_plane() {
        let o = Vec3::new(0.1, 3.0, 0.2);
        let d = Vec3::new(0.1, -1.0, 0.05).normalize();
        let s = span(o, d).unwrap();
        let p = surface(o, d, s.t[0]);
        assert_eq!(p.p.y, 0.0);
        assert_eq!(p.p_err.y, 0.0);
    }
}
