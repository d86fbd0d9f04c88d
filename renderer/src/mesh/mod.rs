//! Triangle meshes: loading, vertex normals, and their own BVH.
//!
//! A mesh lives in its object space with a BVH over its triangles; the
//! scene places it any number of times as instances (a transform and a
//! material each), so a file used by several nodes is loaded and indexed
//! once. Triangles are stored in BVH leaf order for locality, each with the
//! index it had in the file.

pub mod generate;
mod normals;
mod obj;

use glam::Vec3;

use crate::accel::{Bvh, Visit};
use crate::geometry::{Aabb, RayShear, TriangleHit, gamma};

pub use obj::{MeshError, parse_obj};

/// An indexed triangle mesh ready for ray queries.
#[derive(Debug, Clone)]
pub struct TriangleMesh {
    /// One unit normal per position (from the file, or computed).
    normals: Vec<Vec3>,
    /// Vertex indices, in BVH leaf order.
    triangles: Vec<[u32; 3]>,
    /// The same triangles' corner positions, stored inline so that a leaf
    /// test reads one contiguous run of memory.
    corners: Vec<[Vec3; 3]>,
    /// For each stored triangle, its index among the file's triangles.
    file_index: Vec<u32>,
    bvh: Bvh,
    /// Triangles dropped at load because they had no area.
    pub degenerate_dropped: usize,
    /// Whether the normals came from the file.
    pub normals_from_file: bool,
}

/// A ray's hit on a mesh: stored triangle slot, distance, barycentrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshHit {
    pub triangle: u32,
    pub hit: TriangleHit,
}

/// A point on a mesh in object space.
#[derive(Debug, Clone, Copy)]
pub struct MeshSurface {
    pub p: Vec3,
    pub p_err: Vec3,
    /// Geometric normal, by the triangle's winding (counter-clockwise seen
    /// from outside), not normalised.
    pub n: Vec3,
    /// Interpolated vertex normal, not normalised (may be zero).
    pub shading_n: Vec3,
}

impl TriangleMesh {
    /// Builds the mesh from positions, optional per-vertex normals and
    /// triangles (indices already checked to be in range). Triangles with
    /// zero area are dropped and counted.
    pub fn new(positions: Vec<Vec3>, normals: Option<Vec<Vec3>>, triangles: Vec<[u32; 3]>) -> Self {
        let before = triangles.len();
        let (triangles, file_index): (Vec<[u32; 3]>, Vec<u32>) = triangles
            .into_iter()
            .zip(0u32..)
            .filter(|(t, _)| {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                (b - a).cross(c - a).length_squared() > 0.0
            })
            .unzip();
        let degenerate_dropped = before - triangles.len();
        let normals_from_file = normals.is_some();
        let normals = normals.map_or_else(
            || normals::angle_weighted(&positions, &triangles),
            |n| n.into_iter().map(|v| v.normalize_or_zero()).collect(),
        );
        let bounds: Vec<Aabb> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                Aabb::new(a.min(b).min(c), a.max(b).max(c))
            })
            .collect();
        let bvh = Bvh::build(&bounds);
        // Store triangles in leaf order so leaves read contiguous memory.
        let order = bvh.leaf_order().to_vec();
        let triangles: Vec<[u32; 3]> = order.iter().map(|&i| triangles[i as usize]).collect();
        let file_index: Vec<u32> = order.iter().map(|&i| file_index[i as usize]).collect();
        let bvh = bvh.with_identity_order();
        let corners = triangles
            .iter()
            .map(|t| t.map(|i| positions[i as usize]))
            .collect();
        Self {
            corners,
            normals,
            triangles,
            file_index,
            bvh,
            degenerate_dropped,
            normals_from_file,
        }
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    pub fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }

    /// The file's index of the triangle stored at `slot`.
    pub fn file_triangle(&self, slot: u32) -> u32 {
        self.file_index[slot as usize]
    }

    #[inline]
    fn vertices(&self, slot: u32) -> [Vec3; 3] {
        self.corners[slot as usize]
    }

    /// The nearest hit along o + t·d in (0, t_max), skipping triangle slot
    /// `skip` (the one a ray was spawned from: a plane never meets a ray
    /// leaving it again).
    #[inline]
    pub fn closest(&self, o: Vec3, d: Vec3, t_max: f32, skip: Option<u32>) -> Option<MeshHit> {
        let shear = RayShear::new(o, d);
        let mut best = None;
        self.bvh.closest(o, d, t_max, |slot, t_max| {
            if Some(slot) == skip {
                return None;
            }
            let [a, b, c] = self.vertices(slot);
            let hit = shear.intersect(a, b, c, t_max)?;
            best = Some(MeshHit {
                triangle: slot,
                hit,
            });
            Some(hit.t)
        })?;
        best
    }

    /// Calls `crossing` for every triangle the segment (0, t_max) crosses
    /// (but `skip`) until it returns [`Visit::Stop`]; true if stopped.
    #[inline]
    pub fn crossings(
        &self,
        o: Vec3,
        d: Vec3,
        t_max: f32,
        skip: Option<u32>,
        mut crossing: impl FnMut() -> Visit,
    ) -> bool {
        let shear = RayShear::new(o, d);
        self.bvh.any(o, d, t_max, |slot| {
            if Some(slot) == skip {
                return Visit::Continue;
            }
            let [a, b, c] = self.vertices(slot);
            match shear.intersect(a, b, c, t_max) {
                Some(_) => crossing(),
                None => Visit::Continue,
            }
        })
    }

    /// The surface point of a hit, with pbrt's bound on the barycentric
    /// interpolation's rounding error.
    pub fn surface(&self, hit: &MeshHit) -> MeshSurface {
        let [b0, b1, b2] = hit.hit.b;
        let [a, b, c] = self.vertices(hit.triangle);
        let p = a * b0 + b * b1 + c * b2;
        let p_err = gamma(7) * ((a * b0).abs() + (b * b1).abs() + (c * b2).abs());
        let [na, nb, nc] = self.triangles[hit.triangle as usize].map(|i| self.normals[i as usize]);
        MeshSurface {
            p,
            p_err,
            n: (b - a).cross(c - a),
            shading_n: na * b0 + nb * b1 + nc * b2,
        }
    }
}

#[cfg(test)]
mod tests;
