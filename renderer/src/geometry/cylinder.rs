//! The capped cylinder x² + z² ≤ 1, y in [-1, 1].
//!
//! The inside of the infinite cylinder intersected with the slab
//! −1 ≤ y ≤ 1. Faces: 0 the side, 1 the bottom cap, 2 the top cap.

use glam::{Vec2, Vec3};

use super::{Face, Span, SurfacePoint, gamma, point_on_ray};

const SIDE: Face = 0;
const BOTTOM: Face = 1;
const TOP: Face = 2;

pub(super) fn span(o: Vec3, d: Vec3) -> Option<Span> {
    let (mut t, mut face) = side_span(o, d)?;
    if !Span::clip_to_slab(o.y, d.y, (BOTTOM, TOP), &mut t, &mut face) {
        return None;
    }
    Span::checked(t, face)
}

/// Where the line is inside the infinite cylinder (2D circle test in xz,
/// in the same stable form as the sphere).
fn side_span(o: Vec3, d: Vec3) -> Option<([f32; 2], [Face; 2])> {
    let (o2, d2) = (Vec2::new(o.x, o.z), Vec2::new(d.x, d.z));
    let a = d2.length_squared();
    if a == 0.0 {
        // Parallel to the axis: inside everywhere or nowhere.
        return (o2.length_squared() <= 1.0)
            .then_some(([f32::NEG_INFINITY, f32::INFINITY], [SIDE, SIDE]));
    }
    let b = o2.dot(d2);
    let foot = o2 - d2 * (b / a);
    let h2 = 1.0 - foot.length_squared();
    if !(h2 >= 0.0) {
        return None;
    }
    let q = -(b + b.signum() * (a * h2).sqrt());
    if q == 0.0 {
        return None;
    }
    let c = o2.length_squared() - 1.0;
    let (r0, r1) = (q / a, c / q);
    let t = if r0 <= r1 { [r0, r1] } else { [r1, r0] };
    Some((t, [SIDE, SIDE]))
}

pub(super) fn surface(o: Vec3, d: Vec3, t: f32, face: Face) -> SurfacePoint {
    let (mut p, mut p_err) = point_on_ray(o, d, t);
    match face {
        SIDE => {
            let r = Vec2::new(p.x, p.z).length();
            p.x /= r;
            p.z /= r;
            p_err.x = gamma(5) * p.x.abs();
            p_err.z = gamma(5) * p.z.abs();
            SurfacePoint {
                p,
                p_err,
                n: Vec3::new(p.x, 0.0, p.z),
            }
        }
        _ => {
            let side = if face == TOP { 1.0 } else { -1.0 };
            p.y = side;
            p_err.y = 0.0;
            SurfacePoint {
                p,
                p_err,
                n: Vec3::new(0.0, side, 0.0),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn side_hit() {
        let s = span(Vec3::new(0.0, 0.5, 5.0), Vec3::NEG_Z).unwrap();
        assert_eq!(s.t, [4.0, 6.0]);
        assert_eq!(s.face, [SIDE, SIDE]);
    }

    #[test]
    fn cap_hit_from_above() {
        let o = Vec3::new(0.2, 5.0, 0.1);
        let s = span(o, Vec3::NEG_Y).unwrap();
        assert_eq!(s.t, [4.0, 6.0]);
        assert_eq!(s.face, [TOP, BOTTOM]);
        let p = surface(o, Vec3::NEG_Y, s.t[0], s.face[0]);
        assert_eq!(p.n, Vec3::Y);
    }

    #[test]
    fn misses_above_and_beside() {
        assert!(span(Vec3::new(0.0, 1.5, 5.0), Vec3::NEG_Z).is_none());
        assert!(span(Vec3::new(1.5, 5.0, 0.0), Vec3::NEG_Y).is_none());
    }

    #[test]
    fn origin_inside() {
        let s = span(Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0)).unwrap();
        assert_eq!(s.t, [-1.0, 1.0]);
    }

    #[test]
    fn oblique_through_cap_and_side() {
        let o = Vec3::new(0.0, 3.0, 0.0);
        let d = Vec3::new(1.0, -2.0, 0.0);
        let s = span(o, d).unwrap();
        assert_eq!(s.face[0], TOP);
        assert_eq!(s.t[0], 1.0);
        assert_eq!(s.face[1], SIDE);
        assert_eq!(s.t[1], 1.0, "leaves through the rim at x = 1, y = 1");
    }

    #[test]
    fn side_point_is_on_the_cylinder() {
        let o = Vec3::new(0.3, 0.2, 4.0);
        let d = Vec3::new(-0.05, 0.01, -1.0);
        let s = span(o, d).unwrap();
        let p = surface(o, d, s.t[0], s.face[0]);
        assert!((Vec2::new(p.p.x, p.p.z).length() - 1.0).abs() < 1e-6);
    }
}
