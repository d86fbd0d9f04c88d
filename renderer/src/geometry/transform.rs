//! Affine transforms between a primitive's object space and the world.
//!
//! Named destination-from-source as in pbrt: `world_from_object` takes
//! object-space points to the world. Matrices are composed and inverted in
//! f64 and stored in f32; a matrix that does not invert to finite f32 values
//! (a zero or denormal-tiny scale) is reported, not used.

use glam::{Affine3A, DAffine3, Mat3, Vec3};

use super::{Aabb, gamma};

/// A primitive's placement, with everything a ray query needs precomputed.
#[derive(Debug, Clone, Copy)]
pub struct Transform {
    pub world_from_object: Affine3A,
    pub object_from_world: Affine3A,
    /// Inverse transpose of the linear part: takes object normals to world.
    pub normal_to_world: Mat3,
    /// Element-wise absolute linear part and translation, for error bounds.
    abs_linear: Mat3,
    abs_translation: Vec3,
}

impl Transform {
    /// Builds the transform from an f64 matrix; `None` if it is not
    /// invertible in f32.
    pub fn new(m: DAffine3) -> Option<Self> {
        let det = m.matrix3.determinant();
        if !(det.is_finite() && det.abs() > 1e-300) {
            return None;
        }
        let inv = m.inverse();
        let world_from_object =
            Affine3A::from_mat3_translation(m.matrix3.as_mat3(), m.translation.as_vec3());
        let object_from_world =
            Affine3A::from_mat3_translation(inv.matrix3.as_mat3(), inv.translation.as_vec3());
        let normal_to_world = inv.matrix3.transpose().as_mat3();
        let all_finite = world_from_object.is_finite()
            && object_from_world.is_finite()
            && normal_to_world.is_finite();
        if !all_finite {
            return None;
        }
        let l = Mat3::from(world_from_object.matrix3);
        let abs_linear = Mat3::from_cols(l.x_axis.abs(), l.y_axis.abs(), l.z_axis.abs());
        Some(Self {
            world_from_object,
            object_from_world,
            normal_to_world,
            abs_linear,
            abs_translation: Vec3::from(world_from_object.translation).abs(),
        })
    }

    /// A world point and its error bound from an object point and its bound
    /// (pbrt's Transform::operator()(Point3fi)).
    pub fn point_to_world(&self, p: Vec3, p_err: Vec3) -> (Vec3, Vec3) {
        let pw = self.world_from_object.transform_point3(p);
        let g3 = gamma(3);
        let err = (g3 + 1.0) * (self.abs_linear * p_err)
            + g3 * (self.abs_linear * p.abs() + self.abs_translation);
        (pw, err)
    }

    /// A unit world normal from an object normal; `None` if degenerate.
    pub fn normal_to_world(&self, n: Vec3) -> Option<Vec3> {
        (self.normal_to_world * n).try_normalize()
    }

    /// World bounds of an object-space box (all 8 corners transformed).
    pub fn bounds_to_world(&self, b: Aabb) -> Aabb {
        b.corners().iter().fold(Aabb::EMPTY, |acc, c| {
            acc.grow(self.world_from_object.transform_point3(*c))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn singular_matrices_are_refused() {
        let zero = DAffine3::from_scale(DVec3::new(1.0, 0.0, 1.0));
        assert!(Transform::new(zero).is_none());
        let tiny = DAffine3::from_scale(DVec3::splat(1e-45));
        assert!(Transform::new(tiny).is_none(), "inverse overflows f32");
        let small = DAffine3::from_scale(DVec3::splat(1e-6));
        assert!(Transform::new(small).is_some());
    }

    #[test]
    fn normals_use_inverse_transpose() {
        // Squash y by 10: the 45° normal of a sphere becomes steeper.
        let t = Transform::new(DAffine3::from_scale(DVec3::new(1.0, 0.1, 1.0))).unwrap();
        let n = t.normal_to_world(Vec3::new(1.0, 1.0, 0.0)).unwrap();
        let tangent_obj = Vec3::new(-1.0, 1.0, 0.0);
        let tangent_world = t.world_from_object.transform_vector3(tangent_obj);
        assert!(
            n.dot(tangent_world).abs() < 1e-6,
            "normal stays perpendicular"
        );
    }

    #[test]
    fn error_bound_covers_translation() {
        let t = Transform::new(DAffine3::from_translation(DVec3::new(1e4, 0.0, 0.0))).unwrap();
        let (p, err) = t.point_to_world(Vec3::new(0.5, 0.0, 0.0), Vec3::ZERO);
        assert_eq!(p.x, 10000.5);
        assert!(err.x >= 1e4 * gamma(3));
    }
}
