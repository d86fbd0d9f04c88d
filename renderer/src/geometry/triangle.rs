//! Watertight ray-triangle intersection.
//!
//! Woop, Benthin and Wald, "Watertight Ray/Triangle Intersection", JCGT
//! 2013 (also pbrt-v4's `IntersectTriangle`): the ray is sheared so that it
//! runs along +z through the origin, and the three 2D edge functions of the
//! projected triangle are evaluated. Two triangles sharing an edge compute
//! that edge's function from the same two sheared vertices, so a ray
//! through a shared edge or vertex hits at least one of them: closed meshes
//! do not leak. Edge functions that come out exactly zero are recomputed in
//! f64, as the paper recommends.

use glam::Vec3;

/// The per-ray part of the test, computed once per ray and mesh.
#[derive(Debug, Clone, Copy)]
pub struct RayShear {
    origin: Vec3,
    /// Which of the six axis permutations (kx, ky, kz) the ray uses; the
    /// test is compiled once per permutation so that picking components is
    /// free.
    perm: u8,
    sx: f32,
    sy: f32,
    sz: f32,
}

/// Where a ray meets a triangle: distance and barycentric weights of
/// (v0, v1, v2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangleHit {
    pub t: f32,
    pub b: [f32; 3],
}

impl RayShear {
    /// The shear for o + t·d (d need not be normalised, but non-zero).
    pub fn new(origin: Vec3, d: Vec3) -> Self {
        let [kx, ky, kz] = shear_axes(d);
        let perm = match (kx, ky, kz) {
            (1, 2, 0) => 0,
            (2, 1, 0) => 1,
            (2, 0, 1) => 2,
            (0, 2, 1) => 3,
            (0, 1, 2) => 4,
            _ => 5, // (1, 0, 2)
        };
        Self {
            origin,
            perm,
            sx: d[kx] / d[kz],
            sy: d[ky] / d[kz],
            sz: 1.0 / d[kz],
        }
    }

    /// The hit with triangle (v0, v1, v2) for t in (0, t_max), either side.
    #[inline]
    pub fn intersect(&self, v0: Vec3, v1: Vec3, v2: Vec3, t_max: f32) -> Option<TriangleHit> {
        match self.perm {
            0 => self.intersect_in::<1, 2, 0>(v0, v1, v2, t_max),
            1 => self.intersect_in::<2, 1, 0>(v0, v1, v2, t_max),
            2 => self.intersect_in::<2, 0, 1>(v0, v1, v2, t_max),
            3 => self.intersect_in::<0, 2, 1>(v0, v1, v2, t_max),
            4 => self.intersect_in::<0, 1, 2>(v0, v1, v2, t_max),
            _ => self.intersect_in::<1, 0, 2>(v0, v1, v2, t_max),
        }
    }

    #[inline(always)]
    fn intersect_in<const KX: usize, const KY: usize, const KZ: usize>(
        &self,
        v0: Vec3,
        v1: Vec3,
        v2: Vec3,
        t_max: f32,
    ) -> Option<TriangleHit> {
        let (kx, ky, kz) = (KX, KY, KZ);
        let a = (v0 - self.origin).to_array();
        let b = (v1 - self.origin).to_array();
        let c = (v2 - self.origin).to_array();
        let ax = a[kx] - self.sx * a[kz];
        let ay = a[ky] - self.sy * a[kz];
        let bx = b[kx] - self.sx * b[kz];
        let by = b[ky] - self.sy * b[kz];
        let cx = c[kx] - self.sx * c[kz];
        let cy = c[ky] - self.sy * c[kz];
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            [u, v, w] = edge_functions_f64([ax, ay, bx, by, cx, cy]);
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let az = self.sz * a[kz];
        let bz = self.sz * b[kz];
        let cz = self.sz * c[kz];
        let t_scaled = u * az + v * bz + w * cz;
        // t = t_scaled / det must lie in (0, t_max), without dividing yet.
        let in_range = if det < 0.0 {
            t_scaled < 0.0 && t_scaled > t_max * det
        } else {
            t_scaled > 0.0 && t_scaled < t_max * det
        };
        if !in_range {
            return None;
        }
        let inv = 1.0 / det;
        Some(TriangleHit {
            t: t_scaled * inv,
            b: [u * inv, v * inv, w * inv],
        })
    }
}

/// The axes (kx, ky, kz) of the sheared space: z along the direction's
/// largest component, x and y keeping the winding.
pub(super) fn shear_axes(d: Vec3) -> [usize; 3] {
    let kz = d.abs().max_position();
    let mut kx = (kz + 1) % 3;
    let mut ky = (kx + 1) % 3;
    // Keep the winding: swapping x and y when looking down −z.
    if d[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    [kx, ky, kz]
}

/// The three edge functions of a sheared triangle (ax, ay, bx, by, cx,
/// cy) in f64, for when some came out exactly zero in f32.
pub(super) fn edge_functions_f64(sheared: [f32; 6]) -> [f32; 3] {
    let [ax, ay, bx, by, cx, cy] = sheared.map(f64::from);
    [
        (cx * by - cy * bx) as f32,
        (ax * cy - ay * cx) as f32,
        (bx * ay - by * ax) as f32,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    const V0: Vec3 = Vec3::new(0.0, 0.0, 0.0);
    const V1: Vec3 = Vec3::new(1.0, 0.0, 0.0);
    const V2: Vec3 = Vec3::new(0.0, 1.0, 0.0);

    fn hit(o: Vec3, d: Vec3) -> Option<TriangleHit> {
        RayShear::new(o, d).intersect(V0, V1, V2, f32::INFINITY)
    }

    #[test]
    fn hits_inside_with_barycentrics() {
        let h = hit(Vec3::new(0.25, 0.5, 2.0), Vec3::NEG_Z).unwrap();
        assert!((h.t - 2.0).abs() < 1e-6);
        let [b0, b1, b2] = h.b;
        assert!((b0 - 0.25).abs() < 1e-6 && (b1 - 0.25).abs() < 1e-6 && (b2 - 0.5).abs() < 1e-6);
        let p = V0 * b0 + V1 * b1 + V2 * b2;
        assert!((p - Vec3::new(0.25, 0.5, 0.0)).length() < 1e-6);
    }

    #[test]
    fn both_sides_and_any_direction_scale() {
        assert!(hit(Vec3::new(0.2, 0.2, -3.0), Vec3::Z).is_some());
        let h = hit(Vec3::new(0.2, 0.2, 3.0), Vec3::new(0.0, 0.0, -2.0)).unwrap();
        assert!((h.t - 1.5).abs() < 1e-6);
    }

    #[test]
    fn misses_outside_behind_and_beyond() {
        assert!(hit(Vec3::new(0.8, 0.8, 2.0), Vec3::NEG_Z).is_none());
        assert!(
            hit(Vec3::new(0.2, 0.2, 2.0), Vec3::Z).is_none(),
            "behind the origin"
        );
        let s = RayShear::new(Vec3::new(0.2, 0.2, 2.0), Vec3::NEG_Z);
        assert!(s.intersect(V0, V1, V2, 1.5).is_none(), "beyond t_max");
        assert!(hit(Vec3::new(0.2, 0.2, 2.0), Vec3::X).is_none(), "parallel");
    }

    #[test]
    fn shared_edge_and_vertex_are_hit_by_one_side_at_least() {
        // Two triangles sharing the diagonal of the unit square.
        let (a, b, c, d) = (V0, V1, Vec3::new(1.0, 1.0, 0.0), V2);
        for k in 1..100 {
            let s = k as f32 / 100.0;
            // Aimed at (s, s, 0) on the shared diagonal.
            let o = Vec3::new(s - 0.013, s + 0.007, 1.0);
            let shear = RayShear::new(o, Vec3::new(0.013, -0.007, -1.0));
            let first = shear.intersect(a, b, c, f32::INFINITY);
            let second = shear.intersect(a, c, d, f32::INFINITY);
            assert!(
                first.is_some() || second.is_some(),
                "ray at {s} slipped through"
            );
        }
    }

    #[test]
    fn degenerate_triangle_never_hits() {
        let s = RayShear::new(Vec3::new(0.5, 0.0, 1.0), Vec3::NEG_Z);
        assert!(
            s.intersect(V0, V1, Vec3::new(2.0, 0.0, 0.0), f32::INFINITY)
                .is_none()
        );
    }
}
