//! Acceleration structures for ray queries.

mod bvh;

pub use bvh::{Bvh, LeafShape, TreeShape, Visit};
