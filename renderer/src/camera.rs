//! The camera: pixel positions (and lens positions) to primary rays.
//!
//! A pinhole by default. With `blurAmount` > 0 it is a thin lens (seed
//! section 5): the image plane sits at `focalDistance`, and ray origins lie
//! on a square patch of side blurAmount·focalDistance centred on the eye,
//! perpendicular to the view direction, each ray aimed at the point where
//! the pinhole ray meets the focal plane. Points on that plane stay sharp;
//! nearer and farther ones blur.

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
    /// Unit right and up, for lens offsets.
    right_unit: Vec3,
    up_unit: Vec3,
    focal_distance: f32,
    /// Half the side of the lens patch; 0 for a pinhole.
    lens_half: f32,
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
            right_unit: right,
            up_unit: up,
            focal_distance: desc.focal_distance,
            lens_half: 0.5 * desc.blur_amount * desc.focal_distance,
        }
    }

    /// The eye's position.
    pub fn position(&self) -> Vec3 {
        self.pos
    }

    /// Whether the camera has a lens (depth of field) rather than a pinhole.
    pub fn has_lens(&self) -> bool {
        self.lens_half > 0.0
    }

    /// The ray through image position (px, py) from lens position (lu, lv)
    /// in [−1, 1]² (the patch's corners at ±1).
    pub fn lens_ray(&self, px: f32, py: f32, lu: f32, lv: f32) -> Ray {
        let pinhole = self.ray(px, py);
        let focus = self.pos + pinhole.dir * (self.focal_distance / pinhole.dir.dot(self.forward));
        let origin = self.pos + (lu * self.right_unit + lv * self.up_unit) * self.lens_half;
        Ray::new(origin, (focus - origin).normalize())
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
// Tests compute expected values with std's functions; pixels never do.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    #[test]
    fn lens_rays_meet_at_the_focal_plane() {
        let desc = scene::Camera {
            focal_distance: 7.0,
            blur_amount: 0.2,
            ..Default::default()
        };
        let c = Camera::new(&desc, 100, 100);
        assert!(c.has_lens());
        let focus = |lu: f32, lv: f32| {
            let r = c.lens_ray(30.0, 60.0, lu, lv);
            // Where the ray crosses z = pos.z − 7 (the focal plane).
            r.at((desc.pos[2] - 7.0 - r.origin.z) / r.dir.z)
        };
        let a = focus(-1.0, -1.0);
        for (u, v) in [(1.0, 1.0), (0.3, -0.8), (0.0, 0.0)] {
            assert!(
                (focus(u, v) - a).length() < 1e-4,
                "all lens positions focus together"
            );
        }
        let corner = c.lens_ray(30.0, 60.0, 1.0, 1.0).origin - Vec3::from(desc.pos);
        assert!(
            (corner.x - 0.7).abs() < 1e-6 && (corner.y - 0.7).abs() < 1e-6,
            "patch side 0.2·7"
        );
    }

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
