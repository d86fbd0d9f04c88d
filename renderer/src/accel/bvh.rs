//! A bounding volume hierarchy over anything with bounds.
//!
//! Built top-down as a binary tree with binned surface-area-heuristic
//! splits over all three axes, then collapsed into an 8-wide tree by the
//! same heuristic, optimally (see `collapse`): each
//! node holds the boxes of up to eight children side by side (structure of
//! arrays in two halves of four, 256 bytes), so two independent 4-lane
//! SIMD slab tests check all eight and the tree is a third as deep as the
//! binary one. A ray's descent is a chain of dependent loads, each a cache
//! miss once the tree outgrows the cache, so fewer levels is what counts;
//! the four cache lines of one node are fetched together.
//! Traversal visits hit children nearest first from a fixed stack and never
//! opens a subtree that starts beyond the current hit. The primitives stay
//! with the caller: the BVH only reorders indices and calls back with them
//! (a primitive or a whole leaf at a time), so the same code serves scene
//! primitives and mesh triangles; [`LeafShape`] tells the build how the
//! caller tests a leaf (one at a time, or packets of four triangles).

mod collapse;

use arrayvec::ArrayVec;
use bytemuck::{Pod, Zeroable};
use glam::{Vec3, Vec4};

use crate::geometry::{Aabb, gamma};
use crate::memory::LargeArray;

/// Number of SAH bins per axis.
const BINS: usize = 16;
/// Leaves of one-at-a-time primitives (see [`LeafShape`]).
const SINGLE: LeafShape = LeafShape {
    group: 1,
    max: 4,
    traversal: 0.5,
};
/// Depth cap of the binary build tree.
const MAX_DEPTH: usize = 62;
/// Children per node of the traversal tree.
const WIDTH: usize = 8;
/// SIMD lanes of one slab test; a node is WIDTH / LANES halves.
const LANES: usize = 4;
const HALVES: usize = WIDTH / LANES;
/// Traversal stack: at most WIDTH − 1 entries pushed per level (it is
/// never initialised, so its size costs nothing per query).
const STACK: usize = (WIDTH - 1) * MAX_DEPTH + 1;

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

/// Two sibling nodes of the binary build tree.
#[derive(Debug, Clone, Copy)]
struct NodePair([Node; 2]);

/// A reference to a subtree: an interior wide node (`count` 0) or a leaf
/// of `count` primitives starting at `index` in the leaf order.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Child {
    index: u32,
    count: u32,
}

/// A node of the traversal tree: up to eight children's boxes, as
/// structure of arrays, and where each child leads.
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
#[repr(C, align(64))]
struct WideNode {
    /// `planes[half][axis][lane]` is the lower bound on `axis` of child
    /// `LANES·half + lane`, `planes[half][3 + axis][lane]` its upper bound,
    /// so a ray picks its near and far plane per axis once (by its
    /// direction's signs), not per node.
    planes: [[[f32; LANES]; 6]; HALVES],
    index: [u32; WIDTH],
    /// 0: interior node; else leaf size (unused slots: 0, and not in `used`).
    count: [u16; WIDTH],
    /// Bit k set: child slot k is in use.
    used: u32,
    /// To the 64-byte boundary (plain data has no hidden padding).
    _pad: [u32; 3],
}

impl WideNode {
    /// Where child slot `k` leads.
    #[inline(always)]
    fn child(&self, k: usize) -> Child {
        Child {
            index: self.index[k],
            count: u32::from(self.count[k]),
        }
    }

    /// The slots in use, first to last.
    fn used_slots(&self) -> impl DoubleEndedIterator<Item = usize> + '_ {
        (0..WIDTH).filter(|k| self.used & (1 << k) != 0)
    }

    const EMPTY: Self = {
        let lower = [f32::INFINITY; LANES];
        let upper = [f32::NEG_INFINITY; LANES];
        Self {
            planes: [[lower, lower, lower, upper, upper, upper]; HALVES],
            index: [0; WIDTH],
            count: [0; WIDTH],
            used: 0,
            _pad: [0; 3],
        }
    };
}

/// How leaves are tested, which sets what a leaf costs the SAH.
///
/// A caller that tests `group` primitives at once (a SIMD packet of
/// triangles) pays per started group, so the SAH rightly prefers leaves of
/// whole groups: fewer, fuller leaves and a shallower tree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeafShape {
    /// Primitives tested together.
    pub group: usize,
    /// Leaves never hold more than this many primitives unless they all
    /// share one centroid.
    pub max: usize,
    /// What a node step costs against one group test, for the SAH.
    pub traversal: f32,
}

impl LeafShape {
    /// The SAH cost of testing `n` primitives, in group tests.
    fn cost(self, n: usize) -> f32 {
        n.div_ceil(self.group) as f32
    }
}

/// Counts describing a built tree (see [`Bvh::shape`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TreeShape {
    pub nodes: usize,
    pub leaves: usize,
    /// Children over all nodes (nodes and leaves).
    pub children: usize,
    pub mean_depth: f64,
    pub max_depth: usize,
}

/// What a closure tells the any-hit traversal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Visit {
    Continue,
    Stop,
}

/// The hierarchy: wide nodes, the root reference and its bounds, plus
/// primitive indices in leaf order.
#[derive(Debug, Clone, Default)]
pub struct Bvh {
    /// On huge pages when large (see [`LargeArray`]).
    nodes: LargeArray<WideNode>,
    root: Option<Child>,
    root_bounds: Aabb,
    order: Vec<u32>,
}

/// The binary tree the build makes before collapsing it.
struct BinaryTree {
    shape: LeafShape,
    pairs: Vec<NodePair>,
}

impl Default for BinaryTree {
    fn default() -> Self {
        Self {
            shape: SINGLE,
            pairs: Vec::new(),
        }
    }
}

struct BuildItem {
    bounds: Aabb,
    centroid: Vec3,
    index: u32,
}

impl Bvh {
    /// Builds over the given primitive bounds, for primitives tested one at
    /// a time; empty boxes are left out.
    pub fn build(bounds: &[Aabb]) -> Self {
        Self::build_with(bounds, SINGLE)
    }

    /// Builds with leaves shaped for `shape`; empty boxes are left out.
    pub fn build_with(bounds: &[Aabb], shape: LeafShape) -> Self {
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
            let mut tree = BinaryTree {
                shape,
                ..BinaryTree::default()
            };
            tree.pairs.reserve(items.len());
            let root = tree.build_node(&mut items, 0, 0);
            bvh.root_bounds = Aabb::new(root.min.into(), root.max.into());
            let mut nodes = Vec::with_capacity(tree.pairs.len() / 2 + 1);
            bvh.root = Some(tree.collapse(&root, &mut nodes));
            bvh.nodes = LargeArray::from(nodes);
        }
        bvh.order = items.iter().map(|it| it.index).collect();
        bvh
    }

    pub fn is_empty(&self) -> bool {
        self.root.is_none()
    }

    /// Wide nodes in the tree.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Shape of the tree: wide nodes, leaves, children per node, and the
    /// mean and deepest leaf depth (in wide nodes above it).
    pub fn shape(&self) -> TreeShape {
        let mut shape = TreeShape::default();
        let Some(root) = self.root else {
            return shape;
        };
        let mut pending = vec![(root, 0usize)];
        let mut depth_sum = 0;
        while let Some((child, depth)) = pending.pop() {
            if child.count > 0 {
                shape.leaves += 1;
                depth_sum += depth;
                shape.max_depth = shape.max_depth.max(depth);
                continue;
            }
            let node = &self.nodes[child.index as usize];
            shape.nodes += 1;
            for k in node.used_slots() {
                shape.children += 1;
                pending.push((node.child(k), depth + 1));
            }
        }
        shape.mean_depth = depth_sum as f64 / shape.leaves.max(1) as f64;
        shape
    }

    /// Primitive indices in leaf order: leaf slots [offset, offset + count)
    /// hold these primitives.
    pub fn leaf_order(&self) -> &[u32] {
        &self.order
    }

    /// Renumbers every leaf's first slot by `f(first, count)`, for callers
    /// that store a leaf's primitives in their own layout (packets); the
    /// leaf callbacks of [`Bvh::closest_leaf`] and [`Bvh::any_leaf`] then
    /// get the new numbers. Leaves are visited in depth-first order.
    pub fn map_leaves(&mut self, mut f: impl FnMut(u32, u32) -> u32) {
        let Some(root) = self.root else {
            return;
        };
        if root.count > 0 {
            self.root = Some(Child {
                index: f(root.index, root.count),
                count: root.count,
            });
            return;
        }
        let mut pending = vec![root.index as usize];
        while let Some(n) = pending.pop() {
            let node = &mut self.nodes[n];
            for k in node.used_slots().collect::<ArrayVec<usize, WIDTH>>() {
                if node.count[k] > 0 {
                    node.index[k] = f(node.index[k], u32::from(node.count[k]));
                }
            }
            // Interior children last-first onto the stack, so the first is
            // renumbered first.
            let interior = node.used_slots().rev().map(|k| node.child(k));
            pending.extend(interior.filter(|c| c.count == 0).map(|c| c.index as usize));
        }
    }

    /// The primitive indices of a leaf.
    #[inline]
    fn leaf(&self, leaf: Child) -> impl Iterator<Item = u32> + '_ {
        (leaf.index..leaf.index + leaf.count).map(move |slot| self.order[slot as usize])
    }

    /// Bounds of everything in the hierarchy.
    pub fn bounds(&self) -> Aabb {
        if self.root.is_some() {
            self.root_bounds
        } else {
            Aabb::EMPTY
        }
    }

    /// Closest-hit traversal over o + t·d, t in (0, t_max). `test(index,
    /// t_max)` intersects one primitive and returns its hit distance if it
    /// is closer than `t_max`; traversal then shrinks to that distance.
    /// Children are visited nearest first, and a subtree whose box starts
    /// beyond the current hit is never opened. Returns the final `t_max` if
    /// anything was hit.
    #[inline]
    pub fn closest<F>(&self, o: Vec3, d: Vec3, t_max: f32, mut test: F) -> Option<f32>
    where
        F: FnMut(u32, f32) -> Option<f32>,
    {
        self.closest_leaf(o, d, t_max, |first, count, mut t_max| {
            let mut hit = None;
            for prim in self.leaf(Child {
                index: first,
                count,
            }) {
                if let Some(t) = test(prim, t_max) {
                    t_max = t;
                    hit = Some(t);
                }
            }
            hit
        })
    }

    /// [`Bvh::closest`] with the leaf left to the caller: `test(first,
    /// count, t_max)` tests the leaf's primitives (slots `first..first +
    /// count`, or as renumbered by [`Bvh::map_leaves`]) and returns the
    /// nearest hit closer than `t_max`.
    #[inline]
    pub fn closest_leaf<F>(&self, o: Vec3, d: Vec3, mut t_max: f32, mut test: F) -> Option<f32>
    where
        F: FnMut(u32, u32, f32) -> Option<f32>,
    {
        let mut current = self.root?;
        let ray = BoxRay::new(o, d);
        if !ray.hits_box(&self.root_bounds, t_max) {
            return None;
        }
        let nodes: &[WideNode] = &self.nodes;
        let mut hit = false;
        // Pending subtrees with their entry distances, nearest on top.
        let mut stack: ArrayVec<(Child, f32), STACK> = ArrayVec::new();
        loop {
            if current.count > 0 {
                if let Some(t) = test(current.index, current.count, t_max) {
                    t_max = t;
                    hit = true;
                }
            } else {
                let node = &nodes[current.index as usize];
                let (near, mask) = ray.entries(node, t_max);
                // Unused slots hold inverted boxes, which no ray meets.
                let mut bits = mask;
                let child = |k: usize| node.child(k);
                match bits.count_ones() {
                    0 => {}
                    1 => {
                        // The common case for coherent rays: no sorting.
                        current = child(bits.trailing_zeros() as usize);
                        continue;
                    }
                    2 => {
                        let a = bits.trailing_zeros() as usize;
                        let b = (bits & (bits - 1)).trailing_zeros() as usize;
                        let (first, second) = if near[a] <= near[b] { (a, b) } else { (b, a) };
                        stack.push((child(second), near[second]));
                        current = child(first);
                        continue;
                    }
                    _ => {
                        // Three or more: insertion sort of (entry, slot) by
                        // entry (stable: ties keep slot order), in a plain
                        // array so that no shift is a memmove call; push all
                        // but the nearest, farthest first.
                        let mut order = [(0.0f32, 0usize); WIDTH];
                        let mut n = 0;
                        while bits != 0 {
                            let k = bits.trailing_zeros() as usize;
                            bits &= bits - 1;
                            let mut at = n;
                            while at > 0 && order[at - 1].0 > near[k] {
                                order[at] = order[at - 1];
                                at -= 1;
                            }
                            order[at] = (near[k], k);
                            n += 1;
                        }
                        for &(entry, k) in order[1..n].iter().rev() {
                            stack.push((child(k), entry));
                        }
                        current = child(order[0].1);
                        continue;
                    }
                }
            }
            // Pop the nearest pending subtree that can still hold a closer hit.
            loop {
                match stack.pop() {
                    None => return hit.then_some(t_max),
                    Some((next, entry)) if entry <= t_max => {
                        current = next;
                        break;
                    }
                    Some(_) => {}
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
        self.any_leaf(o, d, t_max, |first, count| {
            for prim in self.leaf(Child {
                index: first,
                count,
            }) {
                if visit(prim) == Visit::Stop {
                    return Visit::Stop;
                }
            }
            Visit::Continue
        })
    }

    /// [`Bvh::any`] with the leaf left to the caller: `visit(first, count)`
    /// as for [`Bvh::closest_leaf`].
    #[inline]
    pub fn any_leaf<F>(&self, o: Vec3, d: Vec3, t_max: f32, mut visit: F) -> bool
    where
        F: FnMut(u32, u32) -> Visit,
    {
        let Some(mut current) = self.root else {
            return false;
        };
        let ray = BoxRay::new(o, d);
        if !ray.hits_box(&self.root_bounds, t_max) {
            return false;
        }
        let nodes: &[WideNode] = &self.nodes;
        let mut stack: ArrayVec<Child, STACK> = ArrayVec::new();
        loop {
            if current.count > 0 {
                if visit(current.index, current.count) == Visit::Stop {
                    return true;
                }
            } else {
                let node = &nodes[current.index as usize];
                let (_, mut bits) = ray.entries(node, t_max);
                while bits != 0 {
                    let k = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    stack.push(node.child(k));
                }
            }
            match stack.pop() {
                Some(next) => current = next,
                None => return false,
            }
        }
    }
}

impl BinaryTree {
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
        if items.len() <= 1 || depth >= MAX_DEPTH {
            return leaf;
        }
        let split = best_split(items, bounds, self.shape).or_else(|| {
            // SAH found no useful split (or all centroids coincide): keep a
            // small leaf, split a big one evenly along the widest axis.
            (items.len() > self.shape.max).then(|| {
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
}

/// A ray prepared for slab tests against nodes.
///
/// Per axis the ray meets a box's lower plane first when it runs towards
/// +axis and its upper plane first otherwise, so `near[axis]` and
/// `far[axis]` index [`WideNode::planes`] and no per-node min/max sorts
/// the two distances. pbrt widens the exit distance by 2γ₃ so that
/// rounding never culls a box the ray grazes; here the widening is folded
/// into the far planes' reciprocal (`inv_far`, by 4γ₃, which also covers
/// that product's own rounding), which takes a multiply off every node
/// test's dependency chain.
struct BoxRay {
    o: [Vec4; 3],
    inv_d: [Vec4; 3],
    inv_far: [Vec4; 3],
    near: [usize; 3],
    far: [usize; 3],
}

/// How much the exit distances are widened (see [`BoxRay`]).
fn far_widening() -> f32 {
    1.0 + 4.0 * gamma(3)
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
        let inv = [inv(d.x), inv(d.y), inv(d.z)];
        // By the reciprocal's sign, so that −0 picks like a negative.
        let backwards = |axis: usize| inv[axis].is_sign_negative();
        let near = [0, 1, 2].map(|a| if backwards(a) { 3 + a } else { a });
        let far = [0, 1, 2].map(|a| if backwards(a) { a } else { 3 + a });
        Self {
            o: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            inv_d: inv.map(Vec4::splat),
            // Widening ±MAX overflows to ±∞ on purpose: see `entries`.
            inv_far: inv.map(|i| Vec4::splat(i * far_widening())),
            near,
            far,
        }
    }

    /// Entry distances of the ray into the node's eight boxes within
    /// [0, t_max], and a bit mask of the boxes it meets (zero-thickness
    /// boxes included).
    #[inline(always)]
    fn entries(&self, node: &WideNode, t_max: f32) -> ([f32; WIDTH], u32) {
        let far_limit = Vec4::splat(t_max * far_widening());
        let mut entry = [0.0; WIDTH];
        let mut mask = 0;
        for (half, planes) in node.planes.iter().enumerate() {
            let t_near = |a: usize| (Vec4::from(planes[self.near[a]]) - self.o[a]) * self.inv_d[a];
            let t_far = |a: usize| (Vec4::from(planes[self.far[a]]) - self.o[a]) * self.inv_far[a];
            // Balanced trees of max/min: two steps of latency, not three.
            // A ray parallel to an axis (inverse ±MAX, widened to ±∞) whose
            // origin lies exactly on a child's plane gets 0·∞ = NaN for
            // that exit distance. SSE's min returns its second operand when
            // either is NaN, and `far_limit` is never NaN, so in this order
            // a NaN never survives to the comparison: it drops that axis
            // (and perhaps its partner) from the exit, which can only
            // admit the box. That is right for a ray running along the
            // box's face, which must reach primitives on it.
            let near = t_near(0).max(t_near(1)).max(t_near(2).max(Vec4::ZERO));
            let far = t_far(0).min(t_far(1)).min(t_far(2).min(far_limit));
            entry[half * LANES..(half + 1) * LANES].copy_from_slice(&near.to_array());
            mask |= near.cmple(far).bitmask() << (half * LANES);
        }
        (entry, mask)
    }

    /// Whether the ray meets `b` within [0, t_max].
    fn hits_box(&self, b: &Aabb, t_max: f32) -> bool {
        let o = Vec3::new(self.o[0].x, self.o[1].x, self.o[2].x);
        let inv = Vec3::new(self.inv_d[0].x, self.inv_d[1].x, self.inv_d[2].x);
        let t0 = (b.min - o) * inv;
        let t1 = (b.max - o) * inv;
        let near = t0.min(t1).max_element().max(0.0);
        let far = t0.max(t1).min_element().min(t_max) * (1.0 + 2.0 * gamma(3));
        near <= far
    }
}

/// The SAH-best split of `items` into a prefix and a suffix (the items are
/// partitioned in place), as (axis, prefix length), trying every axis;
/// `None` when a leaf is cheaper and small enough.
fn best_split(items: &mut [BuildItem], bounds: Aabb, shape: LeafShape) -> Option<(usize, usize)> {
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
            let cost = acc.area() * shape.cost(nl) + right_area[b + 1] * shape.cost(nr);
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, b));
            }
        }
    }
    let (cost, axis, last_left) = best?;
    let parent_area = bounds.area().max(f32::MIN_POSITIVE);
    let split_cost = shape.traversal + cost / parent_area;
    let leaf_cost = shape.cost(items.len());
    if !cost.is_finite() || (split_cost >= leaf_cost && items.len() <= shape.max) {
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

    /// Leaves shaped like a mesh's: packets of four, at most two.
    const PACKET_LEAVES: LeafShape = LeafShape {
        group: 4,
        max: 8,
        traversal: 1.0,
    };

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
    fn grouped_leaves_are_fuller_and_renumbered() {
        let prims = boxes(2000);
        let shape = PACKET_LEAVES;
        let mut bvh = Bvh::build_with(&prims, shape);
        let order = bvh.order.clone();
        let mut leaves = Vec::new();
        // Renumber leaves 0, 1, 2, … in visiting order, as packets would be.
        bvh.map_leaves(|first, count| {
            assert!(count as usize <= shape.max);
            leaves.push((first, count));
            leaves.len() as u32 - 1
        });
        let mut covered: Vec<u32> = leaves
            .iter()
            .flat_map(|&(first, count)| order[first as usize..(first + count) as usize].to_vec())
            .collect();
        covered.sort_unstable();
        assert_eq!(
            covered,
            (0..2000).collect::<Vec<u32>>(),
            "each primitive once"
        );
        let mut single = Bvh::build(&prims);
        let mut single_leaves = 0;
        single.map_leaves(|first, _| {
            single_leaves += 1;
            first
        });
        assert!(
            leaves.len() < single_leaves,
            "grouped tests make fuller leaves: {} against {single_leaves}",
            leaves.len()
        );
        // Every leaf a ray reaches comes back under its new number.
        let o = prims[0].centroid() - Vec3::new(200.0, 0.0, 0.0);
        let mut seen = Vec::new();
        bvh.any_leaf(o, Vec3::X, f32::INFINITY, |leaf, count| {
            assert_eq!(leaves[leaf as usize].1, count);
            seen.push(leaf);
            Visit::Continue
        });
        assert!(!seen.is_empty());
    }

    /// Whether o + t·d, t ≥ 0, touches the closed box `b`, with zero
    /// direction components handled exactly (no 0·∞).
    fn touches(b: &Aabb, o: Vec3, d: Vec3) -> bool {
        let (mut near, mut far) = (0.0f32, f32::INFINITY);
        for a in 0..3 {
            if d[a] == 0.0 {
                if o[a] < b.min[a] || o[a] > b.max[a] {
                    return false;
                }
            } else {
                let (t0, t1) = ((b.min[a] - o[a]) / d[a], (b.max[a] - o[a]) / d[a]);
                near = near.max(t0.min(t1));
                far = far.min(t0.max(t1));
            }
        }
        near <= far
    }

    #[test]
    fn unused_slots_are_never_entered() {
        // Three boxes, a leaf each: one node with five unused (inverted)
        // slots. Rays along the axes, with +0 and −0 components and
        // origins on the boxes' planes, must reach every box brute force
        // says they touch (a box merely grazed along a face may be
        // admitted too: that is only conservative), each once, and never
        // anything through an unused slot.
        let prims = vec![
            Aabb::new(Vec3::ZERO, Vec3::ONE),
            Aabb::new(Vec3::new(2.0, 0.0, 0.0), Vec3::new(3.0, 1.0, 1.0)),
            Aabb::new(Vec3::new(0.0, 2.0, 0.0), Vec3::new(1.0, 3.0, 1.0)),
        ];
        let one_each = LeafShape {
            group: 1,
            max: 1,
            traversal: 0.5,
        };
        let bvh = Bvh::build_with(&prims, one_each);
        assert_eq!(bvh.node_count(), 1);
        for o in [
            Vec3::splat(-1.0),
            Vec3::ZERO,
            Vec3::new(0.5, 0.5, -1.0),
            Vec3::splat(4.0),
        ] {
            for d in [
                Vec3::X,
                -Vec3::X,
                Vec3::Y,
                Vec3::new(-0.0, 1.0, -0.0),
                -Vec3::Z,
                Vec3::ONE,
            ] {
                let mut seen = Vec::new();
                bvh.any(o, d, f32::INFINITY, |i| {
                    seen.push(i);
                    Visit::Continue
                });
                seen.sort_unstable();
                let before = seen.len();
                seen.dedup();
                assert_eq!(seen.len(), before, "a box twice: o {o} d {d}");
                for i in (0..3).filter(|&i| touches(&prims[i as usize], o, d)) {
                    assert!(seen.contains(&i), "box {i} missed: o {o} d {d}");
                }
                let axis_parallel = (0..3).any(|a| d[a] == 0.0);
                if !axis_parallel {
                    let expected: Vec<u32> = (0..3)
                        .filter(|&i| touches(&prims[i as usize], o, d))
                        .collect();
                    assert_eq!(seen, expected, "o {o} d {d}");
                }
            }
        }
    }

    #[test]
    fn collapsed_nodes_are_nearly_full() {
        let prims = boxes(5000);
        let shape = PACKET_LEAVES;
        let tree = Bvh::build_with(&prims, shape).shape();
        let fill = tree.children as f64 / tree.nodes as f64;
        assert!(fill > 6.0, "{fill:.2} children a node: {tree:?}");
        let levels = (tree.leaves as f64).log(WIDTH as f64).ceil() as usize;
        assert!(tree.max_depth <= levels + 2, "{tree:?}");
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
