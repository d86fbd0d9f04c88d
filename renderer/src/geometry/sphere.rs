//! The unit sphere at the origin.
//!
//! The quadratic is solved in the form of Ray Tracing Gems ch. 7: the
//! discriminant from the squared distance between the centre and the line
//! (no b² − ac cancellation for far-away rays), the two roots from
//! q = −(b + sign(b)·√disc) so neither root subtracts nearly equal numbers.

use glam::Vec3;

use super::{Span, SurfacePoint, gamma, point_on_ray};

pub(super) fn span(o: Vec3, d: Vec3) -> Option<Span> {
    let a = d.length_squared();
    let b = o.dot(d);
    let foot = o - d * (b / a);
    let h2 = 1.0 - foot.length_squared();
    // Written so that NaN (a degenerate ray) misses.
    if !(h2 >= 0.0) {
        return None;
    }
    let disc = a * h2;
    let q = -(b + b.signum() * disc.sqrt());
    if q == 0.0 {
        return None;
    }
    let c = o.length_squared() - 1.0;
    let (r0, r1) = (q / a, c / q);
    let (t0, t1) = if r0 <= r1 { (r0, r1) } else { (r1, r0) };
    Some(Span {
        t: [t0, t1],
        face: [0, 0],
    })
}

pub(super) fn surface(o: Vec3, d: Vec3, t: f32) -> SurfacePoint {
    let (p, _) = point_on_ray(o, d, t);
    // Re-project onto the surface: the error is then a few roundings of |p|.
    let p = p / p.length();
    SurfacePoint {
        p,
        p_err: gamma(5) * p.abs(),
        n: p,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hit_from_outside() {
        let s = span(Vec3::new(0.0, 0.0, 5.0), Vec3::NEG_Z).unwrap();
        assert_eq!(s.t, [4.0, 6.0]);
    }

    #[test]
    fn miss() {
        assert!(span(Vec3::new(0.0, 1.5, 5.0), Vec3::NEG_Z).is_none());
        assert!(span(Vec3::new(0.0, 0.0, 5.0), Vec3::Z).is_some_and(|s| s.t[1] < 0.0));
    }

    #[test]
    fn origin_inside() {
        let s = span(Vec3::ZERO, Vec3::X).unwrap();
        assert_eq!(s.t, [-1.0, 1.0]);
    }

    #[test]
    fn grazing_ray_touches_once() {
        let s = span(Vec3::new(0.0, 1.0, 5.0), Vec3::NEG_Z).unwrap();
        assert_eq!(s.t[0], s.t[1]);
        assert!((s.t[0] - 5.0).abs() < 1e-6);
    }

    #[test]
    fn unnormalised_direction_keeps_parameter() {
        let s = span(Vec3::new(0.0, 0.0, 5.0), Vec3::new(0.0, 0.0, -2.0)).unwrap();
        assert_eq!(s.t, [2.0, 3.0]);
    }

    #[test]
    fn far_away_ray_is_accurate() {
        // b² − ac would lose every digit here; the stable form keeps them.
        let s = span(Vec3::new(0.0, 0.5, 1e6), Vec3::NEG_Z).unwrap();
        let half_chord = (1.0f32 - 0.25).sqrt();
        assert!(((s.t[1] - s.t[0]) * 0.5 - half_chord).abs() < 0.1);
    }

    #[test]
    fn surface_point_is_on_sphere() {
        let o = Vec3::new(0.3, 0.2, 4.0);
        let d = Vec3::new(-0.05, 0.01, -1.0);
        let s = span(o, d).unwrap();
        let sp = surface(o, d, s.t[0]);
        assert!((sp.p.length() - 1.0).abs() < 1e-6);
        assert!(sp.n.dot(d) < 0.0, "entry normal faces the ray");
    }
}
