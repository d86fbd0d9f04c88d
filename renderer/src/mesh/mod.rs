//! Triangle meshes: loading, vertex normals, and their own BVH.
//!
//! A mesh lives in its object space with a BVH over its triangles; the
//! scene places it any number of times as instances (a transform and a
//! material each), so a file used by several nodes is loaded and indexed
//! once. Triangles are stored by BVH leaf, in depth-first leaf order for
//! locality, as SIMD packets of four ([`TrianglePacket`]): a leaf is one or
//! two packets, tested a packet at a time, and the BVH is built for that
//! (leaves of whole packets). A triangle's slot is 4·packet + lane; its
//! packet keeps the index it had in the file.

pub mod generate;
mod normals;
mod obj;

use glam::Vec3;

use crate::accel::{Bvh, LeafShape, TreeShape, Visit};
use crate::geometry::{Aabb, PACKET, PacketShear, TriangleHit, TrianglePacket, gamma};
use crate::memory::LargeArray;

pub use obj::{MeshError, parse_obj, read_obj};

/// Leaves of whole packets, at most two packets a leaf. An 8-wide node
/// test costs about what a packet test does; 1.0 gave 3% fewer node visits
/// than 0.5 on the 1M-triangle benchmark mesh.
const LEAVES: LeafShape = LeafShape {
    group: PACKET,
    max: 2 * PACKET,
    traversal: 1.0,
};

/// Stores each leaf's triangles as whole packets, leaves depth-first, and
/// renumbers the BVH's leaves by their first packet. Returns the packets
/// and, for each slot (4·packet + lane), its index into `triangles`.
fn pack_leaves(
    bvh: &mut Bvh,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    file_index: &[u32],
) -> (Vec<TrianglePacket>, Vec<u32>) {
    let order = bvh.leaf_order().to_vec();
    let (mut packets, mut slots) = (Vec::new(), Vec::new());
    bvh.map_leaves(|first, count| {
        let packet = packets.len() as u32;
        let leaf = &order[first as usize..(first + count) as usize];
        for chunk in leaf.chunks(PACKET) {
            let lanes: Vec<([Vec3; 3], u32)> = chunk
                .iter()
                .map(|&i| {
                    let corners = triangles[i as usize].map(|v| positions[v as usize]);
                    (corners, file_index[i as usize])
                })
                .collect();
            packets.push(TrianglePacket::new(&lanes));
            // Unused lanes repeat the chunk's last triangle, as the packet does.
            slots.extend((0..PACKET).map(|l| chunk[l.min(chunk.len() - 1)]));
        }
        packet
    });
    (packets, slots)
}

/// An indexed triangle mesh ready for ray queries.
#[derive(Debug, Clone)]
pub struct TriangleMesh {
    /// One unit normal per position (from the file, or computed).
    normals: Vec<Vec3>,
    /// Vertex indices by slot (a packet's unused lanes repeat a used one).
    triangles: Vec<[u32; 3]>,
    /// The corner positions, four triangles to a packet, so that a leaf
    /// test reads one contiguous run of memory (on huge pages when large).
    packets: LargeArray<TrianglePacket>,
    /// Triangles kept (slots in unused lanes not counted).
    triangle_count: usize,
    /// Leaves numbered by first packet, counted in triangles.
    bvh: Bvh,
    /// Triangles dropped at load because they had no area.
    pub degenerate_dropped: usize,
    /// Whether the normals came from the file.
    pub normals_from_file: bool,
}

/// A ray's hit on a mesh: triangle slot, distance, barycentrics.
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
        let mut bvh = Bvh::build_with(&bounds, LEAVES);
        let triangle_count = bvh.leaf_order().len();
        let (packets, slots) = pack_leaves(&mut bvh, &positions, &triangles, &file_index);
        Self {
            normals,
            triangles: slots.iter().map(|&i| triangles[i as usize]).collect(),
            packets: LargeArray::from(packets),
            triangle_count,
            bvh,
            degenerate_dropped,
            normals_from_file,
        }
    }

    pub fn triangle_count(&self) -> usize {
        self.triangle_count
    }

    /// SIMD packets the triangles are stored in (a measure of how full
    /// the leaves are: `triangle_count / (4 · packet_count)`).
    pub fn packet_count(&self) -> usize {
        self.packets.len()
    }

    /// The shape of the mesh's BVH.
    pub fn tree_shape(&self) -> TreeShape {
        self.bvh.shape()
    }

    pub fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }

    /// The file's index of the triangle stored at `slot`.
    pub fn file_triangle(&self, slot: u32) -> u32 {
        self.packets[slot as usize / PACKET].id(slot as usize % PACKET)
    }

    #[inline]
    fn vertices(&self, slot: u32) -> [Vec3; 3] {
        self.packets[slot as usize / PACKET].corners(slot as usize % PACKET)
    }

    /// A leaf's packets (from `first`, `count` triangles) as (packet, lanes
    /// in use), with the lane of slot `skip` left out.
    #[inline]
    fn leaf_packets(first: u32, count: u32, skip: Option<u32>) -> impl Iterator<Item = (u32, u32)> {
        (0..count.div_ceil(PACKET as u32)).map(move |k| {
            let packet = first + k;
            let used = (count - k * PACKET as u32).min(PACKET as u32);
            let mut lanes = (1u32 << used) - 1;
            if let Some(skip) = skip
                && skip / PACKET as u32 == packet
            {
                lanes &= !(1 << (skip % PACKET as u32));
            }
            (packet, lanes)
        })
    }

    /// The nearest hit along o + t·d in (0, t_max), skipping triangle slot
    /// `skip` (the one a ray was spawned from: a plane never meets a ray
    /// leaving it again).
    #[inline]
    pub fn closest(&self, o: Vec3, d: Vec3, t_max: f32, skip: Option<u32>) -> Option<MeshHit> {
        let shear = PacketShear::new(o, d);
        let packets: &[TrianglePacket] = &self.packets;
        let mut best = None;
        self.bvh
            .closest_leaf(o, d, t_max, |first, count, mut t_max| {
                let mut nearest = None;
                for (packet, lanes) in Self::leaf_packets(first, count, skip) {
                    if let Some((lane, hit)) =
                        shear.closest(&packets[packet as usize], t_max, lanes)
                    {
                        t_max = hit.t;
                        nearest = Some(hit.t);
                        best = Some(MeshHit {
                            triangle: packet * PACKET as u32 + lane as u32,
                            hit,
                        });
                    }
                }
                nearest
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
        let shear = PacketShear::new(o, d);
        let packets: &[TrianglePacket] = &self.packets;
        self.bvh.any_leaf(o, d, t_max, |first, count| {
            for (packet, lanes) in Self::leaf_packets(first, count, skip) {
                let crossed = shear.crossed(&packets[packet as usize], t_max, lanes);
                for _ in 0..crossed.count_ones() {
                    if crossing() == Visit::Stop {
                        return Visit::Stop;
                    }
                }
            }
            Visit::Continue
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
