//! The dusk render farm's coordinator.
//!
//! It holds the farm's durable state — jobs, their frames and tasks (a
//! frame, or a tile of one), the leases workers hold — in a store
//! ([`store`]: embedded SQLite, or PostgreSQL shared by several replicas)
//! and its assets, tiles and frames as objects ([`objects`]: the data
//! folder, or an S3 bucket), so that a crash at any moment loses nothing
//! accepted. Around them an axum service ([`routes`], documented in
//! `coordinator/API.md`) takes jobs from clients, hands tasks to workers,
//! checks and assembles the tiles they upload ([`accept`], [`assembly`],
//! [`pixels`]) in the job's format ([`formats`]), serves the frames and
//! their thumbnails ([`thumbnail`]), and notifies a job's end
//! ([`notify`]). [`migrate`] moves an embedded farm onto the
//! shared services. It also serves the web dashboard ([`web`]), signed in
//! by [`session`], with a live stream of the farm's [`events`].

pub mod accept;
pub mod assembly;
pub mod auth;
pub mod disk;
pub mod error;
pub mod events;
pub mod formats;
pub mod fuzzing;
pub mod lease_waits;
pub mod metrics;
pub mod migrate;
pub mod notify;
pub mod objects;
pub mod order;
pub mod pixels;
pub mod plan;
pub mod private;
pub mod retention;
pub mod routes;
pub mod server;
pub mod session;
pub mod spool;
pub mod state;
pub mod store;
pub mod submit;
pub mod thumbnail;
pub mod verify;
pub mod web;

pub use store::{Lease, NewJob, Store, StoreError, TaskState, TileSplit};
