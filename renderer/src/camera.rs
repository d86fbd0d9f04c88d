//! The pinhole camera: pixel positions to primary rays.

use glam::Vec3;

use crate::geometry::Ray;
use crate::scene;

/// A camera with an orthonormal frame, ready to make rays.
#[derive(Debug, Clone, Copy)]
pub struct Camera {
    pos: Vec3,
    forward: Vec3,
    /// Right and up, pre-scaled by the half-extents of the image plane at
    /// distance 1.
    right: Vec3,
    up: Vec3,
    inv_width: f32,
    inv_height: f32,
}

impl Camera {
    /// The camera of a validated scene, for an image of the given size.
    pub fn new(desc: &scene::Camera, width: u32, height: u32) -> Self {
        let pos = Vec3::from(desc.pos);
        let dir = match (desc.dir, desc.look_at) {
            (Some(d), _) => Vec3::from(d),
            (None, Some(target)) => Vec3::from(target) - pos,
            (None, None) => Vec3::NEG_Z,
        };
        // Validation guarantees a usable, non-parallel dir and up.
        let forward = dir.normalize();
        let right = forward.cross(Vec3::from(desc.up)).normalize();
        let up = right.cross(forward);
        let half_height = libm::tanf(desc.fov.to_radians() * 0.5);
        let half_width = half_height * width as f32 / height as f32;
        Self {
            pos,
            forward,
            right: right * half_width,
            up: up * half_height,
            inv_width: 1.0 / width as f32,
            inv_height: 1.0 / height as f32,
        }
    }

    /// The ray through image position (px, py), in pixels from the top-left
    /// corner (pixel (x, y) covers [x, x+1) × [y, y+1)).
    pub fn ray(&self, px: f32, py: f32) -> Ray {
        let u = 2.0 * px * self.inv_width - 1.0;
        let v = 1.0 - 2.0 * py * self.inv_height;
        let dir = (self.forward + u * self.right + v * self.up).normalize();
        Ray::new(self.pos, dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(fov: f32) -> Camera {
        let desc = scene::Camera {
            fov,
            ..Default::default()
        };
        Camera::new(&desc, 200, 100)
    }

    #[test]
    fn centre_ray_looks_forward() {
        let r = camera(60.0).ray(100.0, 50.0);
        assert!((r.dir - Vec3::NEG_Z).length() < 1e-6);
    }

    #[test]
    fn vertical_fov_is_respected() {
        let r = camera(60.0).ray(100.0, 0.0);
        let angle = r.dir.dot(Vec3::NEG_Z).acos().to_degrees();
        assert!((angle - 30.0).abs() < 1e-3, "{angle}");
        assert!(r.dir.y > 0.0, "top of the image looks up");
    }

    #[test]
    fn right_of_image_is_camera_right() {
        let r = camera(60.0).ray(200.0, 50.0);
        assert!(r.dir.x > 0.0);
    }

    #[test]
    fn near_180_degrees_is_finite() {
        let c = camera(179.999);
        for (x, y) in [(0.0, 0.0), (200.0, 100.0), (100.0, 50.0)] {
            let r = c.ray(x, y);
            assert!(r.dir.is_finite() && (r.dir.length() - 1.0).abs() < 1e-5);
        }
    }
}
