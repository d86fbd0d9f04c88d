//! What the top-level BVH holds: analytic shapes and mesh instances, each
//! placed by its own transform.
//!
//! Rays are intersected in the primitive's object space (the transformed
//! ray keeps the world parameter t). A ray carries where it was spawned:
//! for an analytic shape the convex self-hit rule applies, for a mesh the
//! triangle it left is skipped (a ray never meets the plane it leaves).

use std::sync::Arc;

use glam::Vec3;

use crate::accel::Visit;
use crate::geometry::{Aabb, Ray, SelfHit, Shape, Transform};
use crate::mesh::{MeshHit, TriangleMesh};

/// The surface a primitive is made of.
#[derive(Debug, Clone)]
pub(crate) enum Geometry {
    Shape(Shape),
    Mesh {
        mesh: Arc<TriangleMesh>,
        /// Interpolate vertex normals (Phong shading) instead of flat faces.
        smooth: bool,
    },
}

/// One shape or mesh instance placed in the world.
#[derive(Debug, Clone)]
pub(crate) struct Primitive {
    pub geometry: Geometry,
    pub transform: Transform,
    pub material: u32,
}

/// Where a secondary ray was spawned: the primitive, the part of it (cube
/// face or mesh triangle slot), and whether it left along the outward
/// normal.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SpawnedFrom {
    pub prim: u32,
    pub part: u32,
    pub rule: SelfHit,
}

/// A ray's nearest crossing of one primitive.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PrimHit {
    pub t: f32,
    /// Cube face / cylinder part, or mesh triangle slot.
    pub part: u32,
    /// Barycentric weights for triangles (unused for shapes).
    pub b: [f32; 3],
}

/// A world-space surface point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Surface {
    pub p: Vec3,
    pub p_err: Vec3,
    /// Unit geometric normal, outward (by winding, for meshes).
    pub n: Vec3,
    /// Unit shading normal on the same side as `n`.
    pub shading_n: Vec3,
}

impl Primitive {
    /// World-space bounds.
    pub fn bounds(&self) -> Aabb {
        let object = match &self.geometry {
            Geometry::Shape(shape) => shape.object_bounds(),
            Geometry::Mesh { mesh, .. } => mesh.bounds(),
        };
        self.transform.bounds_to_world(object)
    }

    #[inline]
    fn object_ray(&self, ray: &Ray) -> (Vec3, Vec3) {
        let m = &self.transform.object_from_world;
        (m.transform_point3(ray.origin), m.transform_vector3(ray.dir))
    }

    /// The nearest crossing in (0, t_max); `from` is where the ray was
    /// spawned if that was on this primitive.
    #[inline]
    pub fn closest(&self, ray: &Ray, t_max: f32, from: Option<SpawnedFrom>) -> Option<PrimHit> {
        let (o, d) = self.object_ray(ray);
        match &self.geometry {
            Geometry::Shape(shape) => {
                let span = shape.span(o, d)?;
                let (t, face) = span.first_hit(t_max, from.map(|f| f.rule))?;
                Some(PrimHit {
                    t,
                    part: u32::from(face),
                    b: [0.0; 3],
                })
            }
            Geometry::Mesh { mesh, .. } => {
                let h = mesh.closest(o, d, t_max, from.map(|f| f.part))?;
                Some(PrimHit {
                    t: h.hit.t,
                    part: h.triangle,
                    b: h.hit.b,
                })
            }
        }
    }

    /// Multiplies `transmitted` by `clear` once per surface crossing on the
    /// segment (0, t_max); stops when nothing gets through.
    #[inline]
    pub fn attenuate(
        &self,
        ray: &Ray,
        t_max: f32,
        from: Option<SpawnedFrom>,
        clear: f32,
        transmitted: &mut f32,
    ) -> Visit {
        let (o, d) = self.object_ray(ray);
        match &self.geometry {
            Geometry::Shape(shape) => {
                let Some(span) = shape.span(o, d) else {
                    return Visit::Continue;
                };
                let crossings = span.crossings(t_max, from.map(|f| f.rule));
                if crossings > 0 {
                    *transmitted *= clear.powi(crossings as i32);
                }
            }
            Geometry::Mesh { mesh, .. } => {
                mesh.crossings(o, d, t_max, from.map(|f| f.part), || {
                    *transmitted *= clear;
                    if *transmitted == 0.0 {
                        Visit::Stop
                    } else {
                        Visit::Continue
                    }
                });
            }
        }
        if *transmitted == 0.0 {
            Visit::Stop
        } else {
            Visit::Continue
        }
    }

    /// The world-space surface at a hit found by [`Primitive::closest`].
    pub fn surface(&self, ray: &Ray, hit: &PrimHit) -> Surface {
        let (o, d) = self.object_ray(ray);
        let (p, p_err, n, shading_n) = match &self.geometry {
            Geometry::Shape(shape) => {
                let s = shape.surface(o, d, hit.t, hit.part as u8);
                (s.p, s.p_err, s.n, s.n)
            }
            Geometry::Mesh { mesh, smooth } => {
                let s = mesh.surface(&MeshHit {
                    triangle: hit.part,
                    hit: crate::geometry::TriangleHit { t: hit.t, b: hit.b },
                });
                let shading = if *smooth { s.shading_n } else { s.n };
                (s.p, s.p_err, s.n, shading)
            }
        };
        let (p, p_err) = self.transform.point_to_world(p, p_err);
        let n = self.transform.normal_to_world(n).unwrap_or(-ray.dir);
        let shading_n = self
            .transform
            .normal_to_world(shading_n)
            .filter(|s| s.dot(n) > 0.0)
            .unwrap_or(n);
        Surface {
            p,
            p_err,
            n,
            shading_n,
        }
    }
}
