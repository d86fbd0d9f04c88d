//! Axis-aligned bounding boxes.

use glam::Vec3;

use super::gamma;

/// An axis-aligned box; empty when any `min` exceeds `max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    pub fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    pub fn union(self, other: Aabb) -> Aabb {
        Aabb::new(self.min.min(other.min), self.max.max(other.max))
    }

    pub fn grow(self, p: Vec3) -> Aabb {
        Aabb::new(self.min.min(p), self.max.max(p))
    }

    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    pub fn centroid(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    pub fn extent(&self) -> Vec3 {
        (self.max - self.min).max(Vec3::ZERO)
    }

    /// Surface area (0 for an empty box).
    pub fn area(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// The 8 corners.
    pub fn corners(&self) -> [Vec3; 8] {
        let (a, b) = (self.min, self.max);
        [
            Vec3::new(a.x, a.y, a.z),
            Vec3::new(b.x, a.y, a.z),
            Vec3::new(a.x, b.y, a.z),
            Vec3::new(b.x, b.y, a.z),
            Vec3::new(a.x, a.y, b.z),
            Vec3::new(b.x, a.y, b.z),
            Vec3::new(a.x, b.y, b.z),
            Vec3::new(b.x, b.y, b.z),
        ]
    }

    /// Slab test against o + t·d for t in [0, t_max], with `inv_d` = 1/d.
    /// The far distance is widened by 2γ₃ (pbrt) so that rounding never
    /// culls a box the ray grazes; a zero-thickness box (a plane) still hits.
    #[inline]
    pub fn hit(&self, o: Vec3, inv_d: Vec3, t_max: f32) -> bool {
        let t0 = (self.min - o) * inv_d;
        let t1 = (self.max - o) * inv_d;
        // min/max ignore the NaN of 0·∞ (origin on a slab, ray parallel).
        let near = t0.min(t1).max_element().max(0.0);
        let far = t0.max(t1).min_element().min(t_max) * (1.0 + 2.0 * gamma(3));
        near <= far
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hit_and_miss() {
        let b = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        let o = Vec3::new(0.0, 0.0, 5.0);
        let d = Vec3::new(0.0, 0.0, -1.0);
        assert!(b.hit(o, d.recip(), f32::INFINITY));
        assert!(!b.hit(o, d.recip(), 3.0), "box starts at t = 4");
        let d = Vec3::new(0.0, 1.0, 0.0);
        assert!(!b.hit(o, d.recip(), f32::INFINITY), "parallel, outside");
    }

    #[test]
    fn flat_box_is_hit() {
        let b = Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0));
        let o = Vec3::new(0.3, 2.0, 0.2);
        let d = Vec3::new(0.0, -1.0, 0.0);
        assert!(b.hit(o, d.recip(), f32::INFINITY));
    }

    #[test]
    fn origin_on_slab_with_parallel_ray() {
        let b = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        let o = Vec3::new(1.0, 0.0, 5.0);
        let d = Vec3::new(0.0, 0.0, -1.0);
        assert!(b.hit(o, d.recip(), f32::INFINITY));
    }

    #[test]
    fn empty_box_has_no_area() {
        assert!(Aabb::EMPTY.is_empty());
        assert_eq!(Aabb::EMPTY.area(), 0.0);
        let b = Aabb::EMPTY.grow(Vec3::ONE);
        assert!(!b.is_empty());
        assert_eq!(b.area(), 0.0);
    }
}
