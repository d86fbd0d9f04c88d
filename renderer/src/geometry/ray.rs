//! A ray: origin and direction.

use glam::Vec3;

/// A ray o + t·d. World-space rays have a unit direction; object-space rays
/// keep the transformed (unnormalised) one so that t means the same thing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
}

impl Ray {
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Self { origin, dir }
    }

    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}
