//! Rays, bounds and the analytic shapes, each in its own object space.
//!
//! Every shape is convex and answers one question: over which interval of
//! the ray's parameter is the ray inside (or, for the plane, on) the shape?
//! The tracer picks hits from that interval, which also gives shadow rays
//! the number of surface crossings on a segment and lets a ray leaving a
//! surface skip that surface without any epsilon (see [`SelfHit`]).

mod aabb;
mod cube;
mod cylinder;
mod error_bounds;
mod plane;
mod ray;
mod sphere;
mod transform;
mod triangle;
mod triangle4;

pub use aabb::Aabb;
pub use error_bounds::{gamma, offset_ray_origin};
pub use ray::Ray;
pub use transform::Transform;
pub use triangle::{RayShear, TriangleHit};
pub use triangle4::{PACKET, PacketShear, TrianglePacket};

use glam::Vec3;

/// The analytic shapes, each in a canonical object space of half-size 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// Unit sphere at the origin.
    Sphere,
    /// The box [-1, 1]³.
    Cube,
    /// x² + z² ≤ 1, y in [-1, 1], with caps.
    Cylinder,
    /// The square [-1, 1]² at y = 0, outward normal +y.
    Plane,
}

/// Which part of a shape's surface a crossing lies on (cube face, cylinder
/// side or cap); shapes with one smooth surface use 0.
pub type Face = u8;

/// Where a ray (as a line, t unbounded) is inside a shape: it enters at
/// `t[0]` through `face[0]` and leaves at `t[1]` through `face[1]`. For the
/// plane both entries are the one crossing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    pub t: [f32; 2],
    pub face: [Face; 2],
}

/// A point on a surface in object space, with a bound on its rounding error
/// and the outward normal (not normalised).
#[derive(Debug, Clone, Copy)]
pub struct SurfacePoint {
    pub p: Vec3,
    pub p_err: Vec3,
    pub n: Vec3,
}

/// How a ray relates to the surface it was spawned from. Every shape is
/// convex, so a ray leaving its surface outward can never meet it again,
/// and one going inward meets it only where it leaves: no epsilon needed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SelfHit {
    /// Spawned away from the outward normal: only the exit crossing counts.
    Inward,
    /// Spawned along the outward normal (or from a plane): no crossing counts.
    Outward,
}

impl Shape {
    /// Bounds in object space.
    pub fn object_bounds(self) -> Aabb {
        match self {
            Shape::Plane => Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0)),
            _ => Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0)),
        }
    }

    /// The interval where the line o + t·d is inside the shape (object space).
    pub fn span(self, o: Vec3, d: Vec3) -> Option<Span> {
        match self {
            Shape::Sphere => sphere::span(o, d),
            Shape::Cube => cube::span(o, d),
            Shape::Cylinder => cylinder::span(o, d),
            Shape::Plane => plane::span(o, d),
        }
    }

    /// The surface point where o + t·d crosses `face`.
    pub fn surface(self, o: Vec3, d: Vec3, t: f32, face: Face) -> SurfacePoint {
        match self {
            Shape::Sphere => sphere::surface(o, d, t),
            Shape::Cube => cube::surface(o, d, t, face),
            Shape::Cylinder => cylinder::surface(o, d, t, face),
            Shape::Plane => plane::surface(o, d, t),
        }
    }
}

impl Span {
    /// The span of `t`/`face` if it is a non-empty finite interval.
    pub(crate) fn checked(t: [f32; 2], face: [Face; 2]) -> Option<Span> {
        // NaN (a degenerate ray) fails this too.
        (t[0] <= t[1] && t[0].is_finite() && t[1].is_finite()).then_some(Span { t, face })
    }

    /// Narrows the interval `t` (with its entry and exit faces) to where
    /// o + t·d lies in the slab −1 ≤ x ≤ 1 of one axis, whose faces are
    /// `low` (at −1) and `high` (at +1). False if the ray runs parallel to
    /// the slab outside it.
    pub(crate) fn clip_to_slab(
        o: f32,
        d: f32,
        (low, high): (Face, Face),
        t: &mut [f32; 2],
        face: &mut [Face; 2],
    ) -> bool {
        if d == 0.0 {
            return o.abs() <= 1.0;
        }
        let inv = 1.0 / d;
        let (mut near, mut far) = ((-1.0 - o) * inv, (1.0 - o) * inv);
        let (mut near_face, mut far_face) = (low, high);
        if near > far {
            std::mem::swap(&mut near, &mut far);
            std::mem::swap(&mut near_face, &mut far_face);
        }
        if near > t[0] {
            t[0] = near;
            face[0] = near_face;
        }
        if far < t[1] {
            t[1] = far;
            face[1] = far_face;
        }
        true
    }

    /// The nearest crossing in (0, t_max), honouring the spawn rule.
    pub fn first_hit(&self, t_max: f32, self_hit: Option<SelfHit>) -> Option<(f32, Face)> {
        let inside = |t: f32| t > 0.0 && t < t_max;
        match self_hit {
            Some(SelfHit::Outward) => None,
            Some(SelfHit::Inward) => inside(self.t[1]).then_some((self.t[1], self.face[1])),
            None if inside(self.t[0]) => Some((self.t[0], self.face[0])),
            None => inside(self.t[1]).then_some((self.t[1], self.face[1])),
        }
    }

    /// How many times the segment (0, t_max) crosses the surface.
    pub fn crossings(&self, t_max: f32, self_hit: Option<SelfHit>) -> u32 {
        let inside = |t: f32| t > 0.0 && t < t_max;
        let single = self.t[0] == self.t[1];
        match self_hit {
            Some(SelfHit::Outward) => 0,
            Some(SelfHit::Inward) => u32::from(inside(self.t[1]) && !single),
            None if single => u32::from(inside(self.t[0])),
            None => u32::from(inside(self.t[0])) + u32::from(inside(self.t[1])),
        }
    }
}

/// The point o + t·d and a bound on its rounding error (pbrt's
/// γ-arithmetic: three roundings per component for the multiply-add, plus
/// the error t already carries relative to its own magnitude).
pub(crate) fn point_on_ray(o: Vec3, d: Vec3, t: f32) -> (Vec3, Vec3) {
    let p = o + d * t;
    let err = gamma(4) * (o.abs() + (d * t).abs());
    (p, err)
}
