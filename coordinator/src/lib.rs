//! The dusk render farm's coordinator.
//!
//! This crate holds the farm's durable state: jobs, their tasks (a frame,
//! or a tile of one), and the leases workers hold on tasks, in an embedded
//! SQLite database so that a crash loses nothing accepted. The HTTP service
//! around it (axum) is built on this queue.

pub mod order;
pub mod queue;

pub use queue::{Lease, NewJob, Queue, QueueError, TaskState, TileSplit};
