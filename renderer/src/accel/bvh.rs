//! A bounding volume hierarchy over anything with bounds.
//!
//! Built top-down with binned surface-area-heuristic splits over all three
//! axes, stored as a flat array of 64-byte-aligned node *pairs*: the two
//! children of a node sit side by side in one cache line, so testing both
//! (to visit the nearer first) costs one memory fetch. Traversal keeps a
//! fixed stack and never opens a subtree that starts beyond the current
//! hit. The primitives themselves stay with the caller: the BVH only
//! reorders indices and calls back with them, so the same code serves scene
//! primitives and mesh triangles.

use glam::{Vec3, Vec3A};

use crate::geometry::{Aabb, gamma};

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
    /// Leaf: first index into `order`; interior: index of the children's pair.
    offset: u32,
    max: [f32; 3],
    /// Leaf: number of primitives (> 0); interior: 0.
    count: u32,
}

const EMPTY_NODE: Node = Node {
    min: [f32::INFINITY; 3],
    offset: 0,
    max: [f32::NEG_INFINITY; 3],
    count: 0,
};

/// Two sibling nodes in one cache line.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct NodePair([Node; 2]);

/// What a closure tells the any-hit traversal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Visit {
    Continue,
    Stop,
}

/// The hierarchy: node pairs (pair 0 holds the root in its first slot)
/// plus primitive indices in leaf order.
#[derive(Debug, Clone, Default)]
pub struct Bvh {
    pairs: Vec<NodePair>,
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
            bvh.pairs.reserve(items.len());
            bvh.pairs.push(NodePair([EMPTY_NODE; 2]));
            let root = bvh.build_node(&mut items, 0, 0);
            bvh.pairs[0].0[0] = root;
        }
        bvh.order = items.iter().map(|it| it.index).collect();
        bvh
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Nodes in the tree (the root's unused sibling slot included).
    pub fn node_count(&self) -> usize {
        2 * self.pairs.len()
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
        self.pairs.first().map_or(Aabb::EMPTY, |p| {
            Aabb::new(p.0[0].min.into(), p.0[0].max.into())
        })
    }

    fn node(&self, id: u32) -> &Node {
        &self.pairs[(id / 2) as usize].0[(id % 2) as usize]
    }

    /// Builds the subtree over `items` (whose first element sits at `start`
    /// in the final order) at `depth`, and returns its node.
    fn build_node(&mut self, items: &mut [BuildItem], start: usize, depth: usize) -> Node {
        let bounds = items.iter().fold(Aabb::EMPTY, |b, it| b.union(it.bounds));
        let leaf = Node {
            min: bounds.min.into(),
            offset: start as u32,
            max: bounds.max.into(),
            count: items.len() as u32,
        };
        // The depth cap keeps traversal within its stack; halving splits
        // reach it only past 2^60 primitives.
        if items.len() <= 1 || depth + 2 >= STACK {
            return leaf;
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
        let Some((_, mid)) = split else {
            return leaf;
        };
        let pair = self.pairs.len();
        self.pairs.push(NodePair([EMPTY_NODE; 2]));
        let (left, right) = items.split_at_mut(mid);
        let l = self.build_node(left, start, depth + 1);
        let r = self.build_node(right, start + mid, depth + 1);
        self.pairs[pair] = NodePair([l, r]);
        Node {
            offset: pair as u32,
            count: 0,
            ..leaf
        }
    }

    /// Closest-hit traversal over o + t·d, t in (0, t_max). `test(index,
    /// t_max)` intersects one primitive and returns its hit distance if it
    /// is closer than `t_max`; traversal then shrinks to that distance.
    /// Children are visited nearest first, and a subtree whose box starts
    /// beyond the current hit is never opened. Returns the final `t_max` if
    /// anything was hit.
    #[inline]
    pub fn closest<F>(&self, o: Vec3, d: Vec3, mut t_max: f32, mut test: F) -> Option<f32>
    where
        F: FnMut(u32, f32) -> Option<f32>,
    {
        let ray = BoxRay::new(o, d);
        let root = &self.pairs.first()?.0[0];
        ray.entry(root, t_max)?;
        let mut hit = false;
        let mut stack = [(0u32, 0.0f32); STACK];
        let mut top = 0usize;
        let mut node = root;
        loop {
            if node.count > 0 {
                let first = node.offset as usize;
                for &prim in &self.order[first..first + node.count as usize] {
                    if let Some(t) = test(prim, t_max) {
                        t_max = t;
                        hit = true;
                    }
                }
            } else {
                let pair = &self.pairs[node.offset as usize].0;
                let id = 2 * node.offset;
                match (ray.entry(&pair[0], t_max), ray.entry(&pair[1], t_max)) {
                    (Some(a), Some(b)) => {
                        let (near, far, t_far) = if a <= b { (0, 1, b) } else { (1, 0, a) };
                        stack[top] = (id + far, t_far);
                        top += 1;
                        node = &pair[near as usize];
                        continue;
                    }
                    (Some(_), None) => {
                        node = &pair[0];
                        continue;
                    }
                    (None, Some(_)) => {
                        node = &pair[1];
                        continue;
                    }
                    (None, None) => {}
                }
            }
            // Pop the nearest pending subtree that can still hold a closer hit.
            loop {
                if top == 0 {
                    return hit.then_some(t_max);
                }
                top -= 1;
                let (next, t_entry) = stack[top];
                if t_entry <= t_max {
                    node = self.node(next);
                    break;
                }
            }
        }
    }

    /// Visits every primitive whose box the segment (0, t_max) touches,
    /// until `visit` says stop. Returns true if it stopped early.
    #[inline]
    pub fn any<F>(&self, o: Vec3, d: Vec3, t_max: f32, mut visit: F) -> bool
    where
        F: FnMut(u32) -> Visit,
    {
        let ray = BoxRay::new(o, d);
        let Some(root) = self.pairs.first().map(|p| &p.0[0]) else {
            return false;
        };
        if ray.entry(root, t_max).is_none() {
            return false;
        }
        let mut stack = [0u32; STACK];
        let mut top = 0usize;
        let mut node = root;
        loop {
            if node.count > 0 {
                let first = node.offset as usize;
                for &prim in &self.order[first..first + node.count as usize] {
                    if visit(prim) == Visit::Stop {
                        return true;
                    }
                }
            } else {
                let pair = &self.pairs[node.offset as usize].0;
                let (a, b) = (ray.entry(&pair[0], t_max), ray.entry(&pair[1], t_max));
                match (a, b) {
                    (Some(_), Some(_)) => {
                        stack[top] = 2 * node.offset + 1;
                        top += 1;
                        node = &pair[0];
                        continue;
                    }
                    (Some(_), None) => {
                        node = &pair[0];
                        continue;
                    }
                    (None, Some(_)) => {
                        node = &pair[1];
                        continue;
                    }
                    (None, None) => {}
                }
            }
            if top == 0 {
                return false;
            }
            top -= 1;
            node = self.node(stack[top]);
        }
    }
}

/// A ray prepared for slab tests against nodes.
struct BoxRay {
    o: Vec3A,
    inv_d: Vec3A,
}

impl BoxRay {
    fn new(o: Vec3, d: Vec3) -> Self {
        // A zero direction component gets ±MAX instead of ±∞, so that an
        // origin exactly on a slab gives 0·MAX = 0 rather than 0·∞ = NaN.
        let inv = |c: f32| {
            if c == 0.0 {
                f32::MAX.copysign(c)
            } else {
                1.0 / c
            }
        };
        Self {
            o: o.into(),
            inv_d: Vec3A::new(inv(d.x), inv(d.y), inv(d.z)),
        }
    }

    /// Where the ray enters the node's box within [0, t_max], if it does.
    /// The exit distance is widened by 2γ₃ (pbrt) so that rounding never
    /// culls a box the ray grazes; zero-thickness boxes still hit.
    #[inline(always)]
    fn entry(&self, node: &Node, t_max: f32) -> Option<f32> {
        let t0 = (Vec3A::from(node.min) - self.o) * self.inv_d;
        let t1 = (Vec3A::from(node.max) - self.o) * self.inv_d;
        let near = t0.min(t1).max_element().max(0.0);
        let far = t0.max(t1).min_element().min(t_max) * (1.0 + 2.0 * gamma(3));
        (near <= far).then_some(near)
    }
}

/// The SAH-best split of `items` into a prefix and a suffix (the items are
/// partitioned in place), as (axis, prefix length), trying every axis;
/// `None` when a leaf is cheaper and small enough.
fn best_split(items: &mut [BuildItem], bounds: Aabb) -> Option<(usize, usize)> {
    let centroid_bounds = items.iter().fold(Aabb::EMPTY, |b, it| b.grow(it.centroid));
    let extent = centroid_bounds.extent();
    let mut best: Option<(f32, usize, usize)> = None; // (cost, axis, last left bin)
    for axis in 0..3 {
        if !(extent[axis] > 0.0) {
            continue;
        }
        let bin_of = binning(centroid_bounds, axis);
        let mut bin_bounds = [Aabb::EMPTY; BINS];
        let mut bin_counts = [0usize; BINS];
        for it in items.iter() {
            let b = bin_of(it.centroid[axis]);
            bin_bounds[b] = bin_bounds[b].union(it.bounds);
            bin_counts[b] += 1;
        }
        // Suffix areas and counts from the right, then sweep from the left.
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
        for b in 0..BINS - 1 {
            acc = acc.union(bin_bounds[b]);
            n += bin_counts[b];
            let (nl, nr) = (n, right_count[b + 1]);
            if nl == 0 || nr == 0 {
                continue;
            }
            let cost = acc.area() * nl as f32 + right_area[b + 1] * nr as f32;
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, b));
            }
        }
    }
    let (cost, axis, last_left) = best?;
    let parent_area = bounds.area().max(f32::MIN_POSITIVE);
    let split_cost = TRAVERSAL_COST + cost / parent_area;
    let leaf_cost = items.len() as f32;
    if !cost.is_finite() || (split_cost >= leaf_cost && items.len() <= MAX_LEAF) {
        return None;
    }
    let bin_of = binning(centroid_bounds, axis);
    let mid = partition(items, |it| bin_of(it.centroid[axis]) <= last_left);
    (mid > 0 && mid < items.len()).then_some((axis, mid))
}

/// Maps a centroid coordinate on `axis` to its SAH bin.
fn binning(centroid_bounds: Aabb, axis: usize) -> impl Fn(f32) -> usize {
    let lo = centroid_bounds.min[axis];
    let scale = BINS as f32 / centroid_bounds.extent()[axis];
    move |c: f32| (((c - lo) * scale) as usize).min(BINS - 1)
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
