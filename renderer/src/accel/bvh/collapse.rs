//! The SAH-optimal collapse of the binary build tree into the wide tree.
//!
//! Opening the largest child until a node has eight (the greedy way)
//! leaves the bottom of the tree sparse: on the 1M-triangle benchmark mesh
//! its nodes averaged 4.9 children, so rays met more, emptier nodes than
//! needed. Following Ylitie, Karras and Laine (2017, "Efficient incoherent
//! ray traversal on GPUs through compressed wide BVHs"), a dynamic program
//! over the binary tree finds, for each binary node and each i ≤ 8, the
//! cheapest way to stand for its subtree by at most i subtrees, each a
//! wide node or a leaf (a small enough binary subtree may become one
//! leaf), by the build's own surface area heuristic: area × traversal cost
//! for a wide node (weighted, see [`WIDE_NODE_WEIGHT`]), area × group
//! tests for a leaf. The wide tree is then read off the choices, top down.

use arrayvec::ArrayVec;

use super::{BinaryTree, Child, LANES, Node, WIDTH, WideNode};
use crate::geometry::Aabb;

/// What a wide node costs here, in the binary build's traversal steps.
/// A wide node tests eight boxes, not two, and its dispatch (how many
/// children were hit, in what order) is a run of hard-to-predict branches;
/// on the benchmark mesh weights 1, 2, 4 and 8 gave 6.1, 6.7, 6.8 and 6.7
/// children a node and, against the greedy collapse, 1.00/1.05,
/// 1.01/1.07, 1.02/1.08 and 1.04/1.03 times the primary/incoherent ray
/// rate (noise about ±3%).
const WIDE_NODE_WEIGHT: f32 = 4.0;

/// The cheapest ways to represent one binary node's subtree.
#[derive(Debug, Clone, Copy)]
struct Plan {
    /// `cost[i - 1]`: the cheapest with at most i roots.
    cost: [f32; WIDTH],
    /// For i ≥ 2 roots: how many of them the left child's subtree gives
    /// (0: the node itself is the one root).
    left: [u8; WIDTH],
    /// As one root: a leaf (else a wide node over up to eight roots).
    leaf: bool,
    /// As a wide node: how many of its roots come from the left child.
    wide_left: u8,
    /// The subtree's first slot in leaf order and its primitive count.
    start: u32,
    count: u32,
}

/// Binary nodes by id: the root is 0, side s of pair p is 1 + 2p + s, so
/// an interior node's children are `children(offset)`.
fn children(pair: u32) -> [usize; 2] {
    let first = 1 + 2 * pair as usize;
    [first, first + 1]
}

impl BinaryTree {
    /// The wide tree over the binary tree rooted at `root` (its nodes
    /// appended to `nodes`); returns the root's reference.
    pub(super) fn collapse(&self, root: &Node, nodes: &mut Vec<WideNode>) -> Child {
        let mut binary = vec![*root];
        binary.extend(self.pairs.iter().flat_map(|pair| pair.0));
        // A pair's children were built after it, so they have higher
        // ids: planning from the last id down sees children first.
        let mut plans: Vec<Plan> = Vec::with_capacity(binary.len());
        for id in (0..binary.len()).rev() {
            let plan = self.plan(&binary[id], |child| plans[binary.len() - 1 - child]);
            plans.push(plan);
        }
        plans.reverse();
        Collapse {
            binary: &binary,
            plans: &plans,
            nodes,
        }
        .emit(0)
    }

    /// The plan of `node`, given its children's plans by id.
    fn plan(&self, node: &Node, plan_of: impl Fn(usize) -> Plan) -> Plan {
        let area = Aabb::new(node.min.into(), node.max.into()).area();
        if node.count > 0 {
            return Plan {
                cost: [area * self.shape.cost(node.count as usize); WIDTH],
                left: [0; WIDTH],
                leaf: true,
                wide_left: 0,
                start: node.offset,
                count: node.count,
            };
        }
        let [l, r] = children(node.offset).map(plan_of);
        let count = l.count + r.count;
        // spread[i - 1]: the cheapest split of i ≥ 2 roots between the two
        // children, and the left child's share.
        let mut spread = [(f32::INFINITY, 0u8); WIDTH];
        for i in 2..=WIDTH {
            for k in 1..i {
                let cost = l.cost[k - 1] + r.cost[i - k - 1];
                if cost < spread[i - 1].0 {
                    spread[i - 1] = (cost, k as u8);
                }
            }
        }
        let as_wide = area * self.shape.traversal * WIDE_NODE_WEIGHT + spread[WIDTH - 1].0;
        let as_leaf = if count as usize <= self.shape.max {
            area * self.shape.cost(count as usize)
        } else {
            f32::INFINITY
        };
        let leaf = as_leaf <= as_wide;
        let single = as_leaf.min(as_wide);
        let mut plan = Plan {
            cost: [single; WIDTH],
            left: [0; WIDTH],
            leaf,
            wide_left: spread[WIDTH - 1].1,
            start: l.start,
            count,
        };
        for i in 2..=WIDTH {
            if spread[i - 1].0 < single {
                plan.cost[i - 1] = spread[i - 1].0;
                plan.left[i - 1] = spread[i - 1].1;
            }
        }
        plan
    }
}

/// Reading the wide tree off the plans.
struct Collapse<'a> {
    binary: &'a [Node],
    plans: &'a [Plan],
    nodes: &'a mut Vec<WideNode>,
}

impl Collapse<'_> {
    /// The reference for binary node `id` as one root.
    fn emit(&mut self, id: usize) -> Child {
        let plan = self.plans[id];
        if plan.leaf {
            return Child {
                index: plan.start,
                count: plan.count,
            };
        }
        let [l, r] = children(self.binary[id].offset);
        let mut roots = ArrayVec::<usize, WIDTH>::new();
        self.gather(l, usize::from(plan.wide_left), &mut roots);
        self.gather(r, WIDTH - usize::from(plan.wide_left), &mut roots);
        let slot = self.nodes.len();
        self.nodes.push(WideNode::EMPTY);
        for (k, &root) in roots.iter().enumerate() {
            let child = self.emit(root);
            let bounds = self.binary[root];
            let wide = &mut self.nodes[slot];
            let (half, lane) = (k / LANES, k % LANES);
            for axis in 0..3 {
                wide.planes[half][axis][lane] = bounds.min[axis];
                wide.planes[half][3 + axis][lane] = bounds.max[axis];
            }
            wide.index[k] = child.index;
            wide.count[k] = child.count as u16;
            wide.used |= 1 << k;
        }
        Child {
            index: slot as u32,
            count: 0,
        }
    }

    /// The roots that stand for binary node `id` in at most `i` pieces.
    fn gather(&self, id: usize, i: usize, roots: &mut ArrayVec<usize, WIDTH>) {
        let share = usize::from(self.plans[id].left[i - 1]);
        if share == 0 {
            roots.push(id);
            return;
        }
        let [l, r] = children(self.binary[id].offset);
        self.gather(l, share, roots);
        self.gather(r, i - share, roots);
    }
}
