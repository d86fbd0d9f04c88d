//! The dusk render farm's coordinator.
//!
//! It holds the farm's durable state — jobs, their frames and tasks (a
//! frame, or a tile of one), the leases workers hold — in an embedded
//! SQLite database plus files in a data folder, so that a crash at any
//! moment loses nothing accepted ([`queue`], [`storage`]). Around it an
//! axum service ([`routes`], documented in `coordinator/API.md`) takes
//! jobs from clients, hands tasks to workers, checks and assembles the
//! tiles they upload ([`accept`], [`assembly`]) and serves the frames.

pub mod accept;
pub mod assembly;
pub mod auth;
pub mod error;
pub mod metrics;
pub mod order;
pub mod queue;
pub mod routes;
pub mod server;
pub mod state;
pub mod storage;
pub mod submit;

pub use queue::{Lease, NewJob, Queue, QueueError, TaskState, TileSplit};
