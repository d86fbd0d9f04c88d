//! Four triangles against one ray at once: the watertight test of
//! [`RayShear`](super::RayShear), lane for lane, in 4-wide SIMD.
//!
//! Mesh leaves store their triangles in packets of four, structure of
//! arrays, so one packet is 160 contiguous bytes (with ids) and one test.
//! Every lane computes exactly what the scalar test computes, in the same
//! order (no fused operations), including the f64 recomputation of edge
//! functions that come out exactly zero, so a packet hits what four scalar
//! tests hit, and meshes stay watertight.

use bytemuck::{Pod, Zeroable};
use glam::{BVec4A, Vec3, Vec4};

use super::TriangleHit;
use super::triangle::{edge_functions_f64, shear_axes};

/// Up to four triangles: `v[corner][axis]` holds that coordinate of every
/// lane's triangle, `ids` each lane's caller-given id (a hit's id is then
/// in the memory its test just read). Unused lanes repeat a used one and
/// are masked out.
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
#[repr(C, align(16))]
pub struct TrianglePacket {
    v: [[Vec4; 3]; 3],
    ids: [u32; PACKET],
}

/// Lanes in a packet.
pub const PACKET: usize = 4;

impl TrianglePacket {
    /// Packs one to four triangles with their ids; missing lanes repeat
    /// the last one.
    pub fn new(triangles: &[([Vec3; 3], u32)]) -> Self {
        assert!(
            (1..=PACKET).contains(&triangles.len()),
            "a packet holds one to four triangles"
        );
        let last = triangles.len() - 1;
        let lane = |l: usize| triangles[l.min(last)].0;
        let v = std::array::from_fn(|corner| {
            std::array::from_fn(|axis| {
                Vec4::new(
                    lane(0)[corner][axis],
                    lane(1)[corner][axis],
                    lane(2)[corner][axis],
                    lane(3)[corner][axis],
                )
            })
        });
        Self {
            v,
            ids: std::array::from_fn(|l| triangles[l.min(last)].1),
        }
    }

    /// The id of lane `lane`'s triangle.
    pub fn id(&self, lane: usize) -> u32 {
        self.ids[lane]
    }

    /// The corners of lane `lane`'s triangle.
    pub fn corners(&self, lane: usize) -> [Vec3; 3] {
        self.v
            .map(|corner| Vec3::new(corner[0][lane], corner[1][lane], corner[2][lane]))
    }
}

/// The per-ray part of the packet test.
#[derive(Debug, Clone, Copy)]
pub struct PacketShear {
    origin: [Vec4; 3],
    axes: [usize; 3],
    sx: Vec4,
    sy: Vec4,
    sz: Vec4,
}

impl PacketShear {
    /// The shear for o + t·d (d need not be normalised, but non-zero).
    pub fn new(origin: Vec3, d: Vec3) -> Self {
        let axes = shear_axes(d);
        let [kx, ky, kz] = axes;
        Self {
            origin: origin.to_array().map(Vec4::splat),
            axes,
            sx: Vec4::splat(d[kx] / d[kz]),
            sy: Vec4::splat(d[ky] / d[kz]),
            sz: Vec4::splat(1.0 / d[kz]),
        }
    }

    /// The lanes (bit l for lane l) among `lanes` whose triangle the ray
    /// meets for t in (0, t_max), either side, with each lane's t·det and
    /// det (t = t_scaled / det).
    #[inline(always)]
    fn lanes_hit(&self, p: &TrianglePacket, t_max: f32, lanes: u32) -> (u32, Edges) {
        let [kx, ky, kz] = self.axes;
        let corner = |c: usize| {
            let k = |axis: usize| p.v[c][axis] - self.origin[axis];
            let z = k(kz);
            (k(kx) - self.sx * z, k(ky) - self.sy * z, z)
        };
        let (ax, ay, az) = corner(0);
        let (bx, by, bz) = corner(1);
        let (cx, cy, cz) = corner(2);
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        let zero = Vec4::ZERO;
        let exact_zero = (u.cmpeq(zero) | v.cmpeq(zero) | w.cmpeq(zero)).bitmask() & lanes;
        if exact_zero != 0 {
            let (mut ua, mut va, mut wa) = (u.to_array(), v.to_array(), w.to_array());
            for l in (0..PACKET).filter(|l| exact_zero & (1 << l) != 0) {
                [ua[l], va[l], wa[l]] =
                    edge_functions_f64([ax[l], ay[l], bx[l], by[l], cx[l], cy[l]]);
            }
            (u, v, w) = (Vec4::from(ua), Vec4::from(va), Vec4::from(wa));
        }
        let negative = u.cmplt(zero) | v.cmplt(zero) | w.cmplt(zero);
        let positive = u.cmpgt(zero) | v.cmpgt(zero) | w.cmpgt(zero);
        let det = u + v + w;
        let t_scaled = u * (self.sz * az) + v * (self.sz * bz) + w * (self.sz * cz);
        let limit = Vec4::splat(t_max) * det;
        let det_negative = det.cmplt(zero);
        let in_range = select_mask(
            det_negative,
            t_scaled.cmplt(zero) & t_scaled.cmpgt(limit),
            t_scaled.cmpgt(zero) & t_scaled.cmplt(limit),
        );
        let hit = !(negative & positive) & det.cmpne(zero) & in_range;
        (
            hit.bitmask() & lanes,
            Edges {
                u,
                v,
                w,
                det,
                t_scaled,
            },
        )
    }

    /// The nearest hit among `lanes` of the packet for t in (0, t_max), as
    /// (lane, hit); ties go to the lowest lane.
    #[inline]
    pub fn closest(
        &self,
        p: &TrianglePacket,
        t_max: f32,
        lanes: u32,
    ) -> Option<(usize, TriangleHit)> {
        let (mut mask, e) = self.lanes_hit(p, t_max, lanes);
        if mask == 0 {
            return None;
        }
        let (t_scaled, det) = (e.t_scaled.to_array(), e.det.to_array());
        let mut best: Option<(usize, f32, f32)> = None;
        while mask != 0 {
            let l = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            let inv = 1.0 / det[l];
            let t = t_scaled[l] * inv;
            if best.is_none_or(|(_, bt, _)| t < bt) {
                best = Some((l, t, inv));
            }
        }
        let (l, t, inv) = best?;
        Some((
            l,
            TriangleHit {
                t,
                b: [e.u[l] * inv, e.v[l] * inv, e.w[l] * inv],
            },
        ))
    }

    /// The lanes among `lanes` whose triangle the segment (0, t_max) crosses.
    #[inline]
    pub fn crossed(&self, p: &TrianglePacket, t_max: f32, lanes: u32) -> u32 {
        self.lanes_hit(p, t_max, lanes).0
    }
}

/// Per-lane results of the edge tests.
struct Edges {
    u: Vec4,
    v: Vec4,
    w: Vec4,
    det: Vec4,
    t_scaled: Vec4,
}

/// `a` where `m` is set, else `b`, for masks.
#[inline(always)]
fn select_mask(m: BVec4A, a: BVec4A, b: BVec4A) -> BVec4A {
    (m & a) | (!m & b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::RayShear;
    use crate::sampler::SampleKey;

    /// Uniform numbers in [−1, 1), deterministic per seed.
    fn signed_uniform(seed: u64) -> impl FnMut() -> f32 {
        let mut rng = SampleKey::pixel(seed, 0.0, 0, 0).rng();
        move || rng.next_f32() * 2.0 - 1.0
    }

    /// A deterministic scatter of triangles around the origin, some large,
    /// some tiny, some without area.
    fn triangles(n: usize) -> Vec<[Vec3; 3]> {
        let mut next = signed_uniform(7);
        (0..n)
            .map(|i| {
                let c = Vec3::new(next(), next(), next());
                let s = if i % 3 == 0 { 0.05 } else { 0.6 };
                let mut t = [c, c, c].map(|p| p + s * Vec3::new(next(), next(), next()));
                if i % 7 == 0 {
                    t[2] = t[0] + (t[1] - t[0]) * 0.5; // degenerate: no area
                }
                t
            })
            .collect()
    }

    #[test]
    fn every_lane_hits_exactly_what_the_scalar_test_hits() {
        let tris = triangles(64);
        let packets: Vec<TrianglePacket> = tris
            .chunks(PACKET)
            .map(|c| TrianglePacket::new(&c.iter().map(|&t| (t, 0)).collect::<Vec<_>>()))
            .collect();
        let mut next = signed_uniform(99);
        let mut hits = 0;
        for _ in 0..4000 {
            let o = Vec3::new(next(), next(), next()) * 2.0;
            let d = Vec3::new(next(), next(), next());
            if d.length_squared() < 1e-6 {
                continue;
            }
            let (scalar, packet) = (RayShear::new(o, d), PacketShear::new(o, d));
            for t_max in [f32::INFINITY, 1.0] {
                for (p, chunk) in packets.iter().zip(tris.chunks(PACKET)) {
                    let crossed = packet.crossed(p, t_max, 0b1111);
                    for (l, t) in chunk.iter().enumerate() {
                        let want = scalar.intersect(t[0], t[1], t[2], t_max);
                        assert_eq!(crossed & (1 << l) != 0, want.is_some(), "lane {l}");
                        if let Some(h) = want {
                            hits += 1;
                            let (lane, got) = packet.closest(p, t_max, 1 << l).unwrap();
                            assert_eq!((lane, got), (l, h), "bit for bit");
                        }
                    }
                }
            }
        }
        assert!(hits > 500, "the rays hit something ({hits})");
    }

    #[test]
    fn edges_and_vertices_take_the_scalar_f64_path_too() {
        // A fan of four triangles around the origin; rays straight down
        // through their shared edges and vertex give exactly zero edge
        // functions in f32.
        let (o, x, y) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let tris = [[o, x, y], [o, y, -x], [o, -x, -y], [o, -y, x]];
        let p = TrianglePacket::new(&tris.map(|t| (t, 0)));
        for target in [
            Vec3::ZERO,
            Vec3::new(0.5, 0.0, 0.0),
            Vec3::new(0.0, 0.25, 0.0),
            Vec3::new(-0.75, 0.0, 0.0),
            Vec3::new(0.0, -0.5, 0.0),
            Vec3::new(0.5, 0.5, 0.0),
        ] {
            let origin = target + Vec3::Z;
            let (scalar, packet) = (
                RayShear::new(origin, Vec3::NEG_Z),
                PacketShear::new(origin, Vec3::NEG_Z),
            );
            let crossed = packet.crossed(&p, f32::INFINITY, 0b1111);
            assert_ne!(crossed, 0, "{target} slipped through");
            for (l, t) in tris.iter().enumerate() {
                let want = scalar.intersect(t[0], t[1], t[2], f32::INFINITY);
                assert_eq!(crossed & (1 << l) != 0, want.is_some(), "{target} lane {l}");
            }
        }
    }

    #[test]
    fn closest_picks_the_nearest_lane_and_respects_the_mask() {
        let at = |z: f32| {
            [
                Vec3::new(-1.0, -1.0, z),
                Vec3::new(1.0, -1.0, z),
                Vec3::new(0.0, 1.0, z),
            ]
        };
        let p = TrianglePacket::new(&[(at(-5.0), 0), (at(-2.0), 1), (at(-3.0), 2), (at(-2.0), 3)]);
        let s = PacketShear::new(Vec3::ZERO, Vec3::NEG_Z);
        let (lane, hit) = s.closest(&p, f32::INFINITY, 0b1111).unwrap();
        assert_eq!(lane, 1, "ties go to the lowest lane");
        assert!((hit.t - 2.0).abs() < 1e-6);
        assert_eq!(s.closest(&p, f32::INFINITY, 0b0101).unwrap().0, 2);
        assert!(s.closest(&p, 1.5, 0b1111).is_none(), "all beyond t_max");
        assert_eq!(s.crossed(&p, 4.0, 0b1111), 0b1110);
    }

    #[test]
    fn short_packets_repeat_their_last_triangle() {
        let t = [Vec3::X, Vec3::Y, Vec3::Z];
        let p = TrianglePacket::new(&[(t, 7)]);
        for lane in 0..PACKET {
            assert_eq!((p.corners(lane), p.id(lane)), (t, 7));
        }
    }
}
