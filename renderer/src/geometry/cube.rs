//! The box [-1, 1]³ by the slab method.
//!
//! Faces are numbered 2·axis + (0 for the −1 side, 1 for the +1 side).

use glam::Vec3;

use super::{Face, Span, SurfacePoint, point_on_ray};

pub(super) fn span(o: Vec3, d: Vec3) -> Option<Span> {
    let mut t = [f32::NEG_INFINITY, f32::INFINITY];
    let mut face = [0u8; 2];
    for axis in 0..3 {
        let faces = (2 * axis as u8, 2 * axis as u8 + 1);
        if !Span::clip_to_slab(o[axis], d[axis], faces, &mut t, &mut face) {
            return None;
        }
    }
    Span::checked(t, face)
}

pub(super) fn surface(o: Vec3, d: Vec3, t: f32, face: Face) -> SurfacePoint {
    let (mut p, mut p_err) = point_on_ray(o, d, t);
    let axis = usize::from(face / 2);
    let side = if face.is_multiple_of(2) { -1.0 } else { 1.0 };
    // The face coordinate is known exactly.
    p[axis] = side;
    p_err[axis] = 0.0;
    let mut n = Vec3::ZERO;
    n[axis] = side;
    SurfacePoint { p, p_err, n }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hit_through_faces() {
        let s = span(Vec3::new(0.2, 0.3, 5.0), Vec3::NEG_Z).unwrap();
        assert_eq!(s.t, [4.0, 6.0]);
        assert_eq!(s.face, [5, 4], "enters +z, leaves −z");
        let p = surface(Vec3::new(0.2, 0.3, 5.0), Vec3::NEG_Z, 4.0, s.face[0]);
        assert_eq!(p.n, Vec3::Z);
        assert_eq!(p.p.z, 1.0);
    }

    #[test]
    fn miss_and_parallel() {
        assert!(span(Vec3::new(1.5, 0.0, 5.0), Vec3::NEG_Z).is_none());
        assert!(span(Vec3::new(0.0, 0.0, 5.0), Vec3::X).is_none());
    }

    #[test]
    fn origin_inside() {
        let s = span(Vec3::ZERO, Vec3::Y).unwrap();
        assert_eq!(s.t, [-1.0, 1.0]);
        assert_eq!(s.face[1], 3);
    }

    #[test]
    fn grazing_an_edge() {
        // Along the edge x = 1, y = 1: inside (closed box) over t in [4, 6].
        let s = span(Vec3::new(1.0, 1.0, 5.0), Vec3::NEG_Z).unwrap();
        assert_eq!(s.t, [4.0, 6.0]);
    }

    #[test]
    fn diagonal_entry_picks_latest_slab() {
        let o = Vec3::new(-3.0, 0.0, -2.5);
        let d = Vec3::new(1.0, 0.0, 1.0);
        let s = span(o, d).unwrap();
        assert_eq!(s.t[0], 2.0);
        assert_eq!(s.face[0], 0, "enters through −x");
    }
}
