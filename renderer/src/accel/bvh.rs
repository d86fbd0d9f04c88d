//! A bounding volume hierarchy over anything with bounds.
//!
//! Built top-down with binned surface-area-heuristic splits, stored as one
//! flat array of 32-byte nodes in depth-first order (a node's left child is
//! the next node; the right child's index is stored), and traversed
//! front-to-back with a fixed stack. The primitives themselves stay with the
//! caller: the BVH only reorders indices and calls back with them, so the
//! same code serves scene primitives now and triangles later.

use glam::Vec3;

use crate::geometry::Aabb;

/// Number of SAH bins per axis.
const BINS: usize = 16;
/// Leaves never hold more than this many primitives unless they all share
/// one centroid.
const MAX_LEAF: usize = 4;
/// Relative cost of a node traversal step against one primitive test.
const TRAVERSAL_COST: f32 = 0.5;
/// Traversal stack depth; the build caps tree depth below it.
const STACK: usize = 64;

#[derive(Debug, Clone, Copy)]
#[repr(C)]
struct Node {
    min: [f32; 3],
    /// Leaf: first index into `order`; interior: index of the right child.
    offset: u32,
    max: [f32; 3],
    /// Leaf: number of primitives (> 0); interior: 0.
    count: u16,
    /// Interior: split axis, to visit the nearer child first.
    axis: u16,
}

/// What a closure tells the any-hit traversal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Visit {
    Continue,
    Stop,
}

/// The hierarchy: nodes plus primitive indices in leaf order.
#[derive(Debug, Clone, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

struct BuildItem {
    bounds: Aabb,
    centroid: Vec3,
    index: u32,
}

impl Bvh {
    /// Builds over the given primitive bounds; empty boxes are left out.
    pub fn build(bounds: &[Aabb]) -> Self {
        let mut items: Vec<BuildItem> = bounds
            .iter()
            .enumerate()
            .filter(|(_, b)| !b.is_empty())
            .map(|(i, b)| BuildItem {
                bounds: *b,
                centroid: b.centroid(),
                index: i as u32,
            })
            .collect();
        let mut bvh = Bvh::default();
        if !items.is_empty() {
            bvh.nodes.reserve(2 * items.len());
            bvh.build_node(&mut items, 0, 0);
        }
        bvh.order = items.iter().map(|it| it.index).collect();
        bvh
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Primitive indices in leaf order: leaf slots [offset, offset + count)
    /// hold these primitives.
    pub fn leaf_order(&self) -> &[u32] {
        &self.order
    }

    /// The same tree reporting leaf slots instead of primitive indices, for
    /// callers that have stored their primitives in [`Bvh::leaf_order`].
    pub fn with_identity_order(mut self) -> Self {
        for (slot, index) in self.order.iter_mut().enumerate() {
            *index = slot as u32;
        }
        self
    }

    /// Bounds of everything in the hierarchy.
    pub fn bounds(&self) -> Aabb {
        self.nodes
            .first()
            .map_or(Aabb::EMPTY, |n| Aabb::new(n.min.into(), n.max.into()))
    }

    /// Builds the subtree over `items` (whose first element sits at `start`
    /// in the final order) at `depth`, and returns its node index.
    fn build_node(&mut self, items: &mut [BuildItem], start: usize, depth: usize) -> usize {
        let bounds = items.iter().fold(Aabb::EMPTY, |b, it| b.union(it.bounds));
        let node_index = self.nodes.len();
        self.nodes.push(Node {
            min: bounds.min.into(),
            offset: start as u32,
            max: bounds.max.into(),
            count: items.len() as u16,
            axis: 0,
        });
        // The depth cap keeps traversal within its stack; halving splits
        // reach it only past 2^60 primitives.
        if items.len() <= 1 || depth + 2 >= STACK {
            return node_index;
        }
        let split = best_split(items, bounds).or_else(|| {
            // SAH found no useful split (or all centroids coincide): keep a
            // small leaf, split a big one evenly along the widest axis.
            (items.len() > MAX_LEAF).then(|| {
                let axis = bounds.extent().max_position();
                items.sort_by(|a, b| a.centroid[axis].total_cmp(&b.centroid[axis]));
                (axis, items.len() / 2)
            })
        });
        if let Some((axis, mid)) = split {
            let (left, right) = items.split_at_mut(mid);
            self.build_node(left, start, depth + 1);
            let right_index = self.build_node(right, start + mid, depth + 1);
            let node = &mut self.nodes[node_index];
            node.offset = right_index as u32;
            node.count = 0;
            node.axis = axis as u16;
        }
        node_index
    }

    /// Closest-hit traversal over o + t·d, t in (0, t_max). `test(index,
    /// t_max)` intersects one primitive and returns its hit distance if it
    /// is closer than `t_max`; traversal then shrinks to that distance.
    /// Returns the final `t_max` if anything was hit.
    #[inline]
    pub fn closest<F>(&self, o: Vec3, d: Vec3, mut t_max: f32, mut test: F) -> Option<f32>
    where
        F: FnMut(u32, f32) -> Option<f32>,
    {
        if self.nodes.is_empty() {
            return None;
        }
        let inv_d = d.recip();
        let dir_neg = [d.x < 0.0, d.y < 0.0, d.z < 0.0];
        let mut hit = false;
        let mut stack = [0u32; STACK];
        let mut top = 0usize;
        let mut i = 0usize;
        loop {
            let node = &self.nodes[i];
            if node_hit(node, o, inv_d, t_max) {
                if node.count > 0 {
                    let first = node.offset as usize;
                    for &prim in &self.order[first..first + node.count as usize] {
                        if let Some(t) = test(prim, t_max) {
                            t_max = t;
                            hit = true;
                        }
                    }
                } else {
                    let (near, far) = if dir_neg[node.axis as usize] {
                        (node.offset as usize, i + 1)
                    } else {
                        (i + 1, node.offset as usize)
                    };
                    stack[top] = far as u32;
                    top += 1;
                    i = near;
                    continue;
                }
            }
            if top == 0 {
                break;
            }
            top -= 1;
            i = stack[top] as usize;
        }
        hit.then_some(t_max)
    }

    /// Visits every primitive whose box the segment (0, t_max) touches,
    /// until `visit` says stop. Returns true if it stopped early.
    #[inline]
    pub fn any<F>(&self, o: Vec3, d: Vec3, t_max: f32, mut visit: F) -> bool
    where
        F: FnMut(u32) -> Visit,
    {
        if self.nodes.is_empty() {
            return false;
        }
        let inv_d = d.recip();
        let mut stack = [0u32; STACK];
        let mut top = 0usize;
        let mut i = 0usize;
        loop {
            let node = &self.nodes[i];
            if node_hit(node, o, inv_d, t_max) {
                if node.count > 0 {
                    let first = node.offset as usize;
                    for &prim in &self.order[first..first + node.count as usize] {
                        if visit(prim) == Visit::Stop {
                            return true;
                        }
                    }
                } else {
                    stack[top] = node.offset;
                    top += 1;
                    i += 1;
                    continue;
                }
            }
            if top == 0 {
                return false;
            }
            top -= 1;
            i = stack[top] as usize;
        }
    }
}

#[inline]
fn node_hit(node: &Node, o: Vec3, inv_d: Vec3, t_max: f32) -> bool {
    Aabb::new(node.min.into(), node.max.into()).hit(o, inv_d, t_max)
}

/// The SAH-best split of `items` into a prefix and a suffix (the items are
/// partitioned in place), as (axis, prefix length); `None` when a leaf is
/// cheaper and small enough.
fn best_split(items: &mut [BuildItem], bounds: Aabb) -> Option<(usize, usize)> {
    let centroid_bounds = items.iter().fold(Aabb::EMPTY, |b, it| b.grow(it.centroid));
    let extent = centroid_bounds.extent();
    let axis = extent.max_position();
    if !(extent[axis] > 0.0) {
        return None;
    }
    let lo = centroid_bounds.min[axis];
    let scale = BINS as f32 / extent[axis];
    let bin_of = |c: f32| (((c - lo) * scale) as usize).min(BINS - 1);

    let mut bin_bounds = [Aabb::EMPTY; BINS];
    let mut bin_counts = [0usize; BINS];
    for it in items.iter() {
        let b = bin_of(it.centroid[axis]);
        bin_bounds[b] = bin_bounds[b].union(it.bounds);
        bin_counts[b] += 1;
    }
    // Sweep from the right to get suffix areas, then from the left.
    let mut right_area = [0.0f32; BINS];
    let mut right_count = [0usize; BINS];
    let (mut acc, mut n) = (Aabb::EMPTY, 0);
    for b in (1..BINS).rev() {
        acc = acc.union(bin_bounds[b]);
        n += bin_counts[b];
        right_area[b] = acc.area();
        right_count[b] = n;
    }
    let (mut acc, mut n) = (Aabb::EMPTY, 0);
    let mut best = (f32::INFINITY, 0usize);
    for b in 0..BINS - 1 {
        acc = acc.union(bin_bounds[b]);
        n += bin_counts[b];
        let (nl, nr) = (n, right_count[b + 1]);
        if nl == 0 || nr == 0 {
            continue;
        }
        let cost = acc.area() * nl as f32 + right_area[b + 1] * nr as f32;
        if cost < best.0 {
            best = (cost, b);
        }
    }
    let parent_area = bounds.area().max(f32::MIN_POSITIVE);
    let split_cost = TRAVERSAL_COST + best.0 / parent_area;
    let leaf_cost = items.len() as f32;
    if !best.0.is_finite() || (split_cost >= leaf_cost && items.len() <= MAX_LEAF) {
        return None;
    }
    let mid = partition(items, |it| bin_of(it.centroid[axis]) <= best.1);
    (mid > 0 && mid < items.len()).then_some((axis, mid))
}

/// Moves the items satisfying `pred` to the front; returns how many.
fn partition<T>(items: &mut [T], pred: impl Fn(&T) -> bool) -> usize {
    let mut first = 0;
    for i in 0..items.len() {
        if pred(&items[i]) {
            items.swap(first, i);
            first += 1;
        }
    }
    first
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit boxes on a jittered grid, as a stand-in for primitives.
    fn boxes(n: usize) -> Vec<Aabb> {
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 40) as f32) / (1u64 << 24) as f32
        };
        (0..n)
            .map(|_| {
                let c = Vec3::new(next() * 100.0, next() * 100.0, next() * 100.0);
                let h = Vec3::splat(0.2 + next());
                Aabb::new(c - h, c + h)
            })
            .collect()
    }

    fn ray_box_t(b: &Aabb, o: Vec3, d: Vec3) -> Option<f32> {
        let inv = d.recip();
        let t0 = (b.min - o) * inv;
        let t1 = (b.max - o) * inv;
        let near = t0.min(t1).max_element().max(0.0);
        let far = t0.max(t1).min_element();
        (near <= far).then_some(near)
    }

    #[test]
    fn closest_matches_brute_force() {
        let prims = boxes(500);
        let bvh = Bvh::build(&prims);
        let mut state = 99u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 40) as f32) / (1u64 << 24) as f32 - 0.5
        };
        for _ in 0..2000 {
            let o = Vec3::new(50.0, 50.0, 50.0) + Vec3::new(next(), next(), next()) * 150.0;
            let d = Vec3::new(next(), next(), next()).normalize();
            let brute = prims
                .iter()
                .enumerate()
                .filter_map(|(i, b)| ray_box_t(b, o, d).map(|t| (t, i)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let mut best = None;
            let t = bvh.closest(o, d, f32::INFINITY, |i, t_max| {
                let t = ray_box_t(&prims[i as usize], o, d)?;
                (t < t_max).then(|| {
                    best = Some(i as usize);
                    t
                })
            });
            assert_eq!(t, brute.map(|b| b.0));
            if let Some((_, i)) = brute {
                assert_eq!(best, Some(i));
            }
        }
    }

    #[test]
    fn any_visits_until_stopped() {
        let prims = boxes(200);
        let bvh = Bvh::build(&prims);
        let o = prims[0].centroid() - Vec3::new(200.0, 0.0, 0.0);
        let mut seen = 0;
        let stopped = bvh.any(o, Vec3::X, f32::INFINITY, |_| {
            seen += 1;
            Visit::Stop
        });
        assert!(stopped && seen == 1);
    }

    #[test]
    fn every_primitive_is_in_a_leaf_once() {
        let prims = boxes(1000);
        let bvh = Bvh::build(&prims);
        let mut order = bvh.order.clone();
        order.sort_unstable();
        assert_eq!(order, (0..1000).collect::<Vec<u32>>());
    }

    #[test]
    fn identical_boxes_still_build() {
        let prims = vec![Aabb::new(Vec3::ZERO, Vec3::ONE); 100];
        let bvh = Bvh::build(&prims);
        assert_eq!(bvh.order.len(), 100);
        let mut hits = 0;
        bvh.any(Vec3::new(0.5, 0.5, -1.0), Vec3::Z, f32::INFINITY, |_| {
            hits += 1;
            Visit::Continue
        });
        assert_eq!(hits, 100);
    }

    #[test]
    fn empty_input_and_empty_boxes() {
        let bvh = Bvh::build(&[]);
        assert!(bvh.is_empty());
        assert!(
            bvh.closest(Vec3::ZERO, Vec3::X, 1.0, |_, _| Some(0.5))
                .is_none()
        );
        let bvh = Bvh::build(&[Aabb::EMPTY, Aabb::new(Vec3::ZERO, Vec3::ONE)]);
        assert_eq!(bvh.order, vec![1]);
    }
}
