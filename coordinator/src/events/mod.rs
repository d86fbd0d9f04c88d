//! The farm's live events, for the dashboard's stream (`GET /v1/events`).
//!
//! Route handlers and the sweep say what happened ([`Hub::publish`]); one
//! task per replica writes those events to the store's event log in
//! batches ([`hub`]), and one task reads the log as it grows, from every
//! replica's writes, and hands each event to this replica's streams
//! ([`stream`]). Ids come from the store, so a page that reconnects to
//! another replica with `Last-Event-ID` resumes exactly, and a gap the log
//! no longer covers becomes a `resync` event (the page reloads).
//!
//! Events say what changed, not the whole state: the REST routes stay the
//! truth, which a page loads first and on `resync`. An event is published
//! after the change it reports has committed; a replica that dies between
//! the two loses the events still in its batch (at most a fraction of a
//! second's), and a page then shows that change at its next reload.

pub mod hub;
pub mod stream;

use serde_json::{Value, json};

pub use hub::Hub;

use crate::store::{NewEvent, TileCost};

/// What an event is about: its SSE `event:` type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A job was submitted, changed, or ended.
    Job,
    /// A tile started rendering, was accepted, failed, or went back.
    Tile,
    /// A frame's image was stored.
    Frame,
    /// A worker appeared, was asked to drain, or drained.
    Worker,
    /// A task attempt ended other than `done` (a `done` tile event says
    /// that one); its log is the attempts route's.
    Log,
    /// The page must reload what it shows.
    Resync,
}

impl Kind {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Job => "job",
            Self::Tile => "tile",
            Self::Frame => "frame",
            Self::Worker => "worker",
            Self::Log => "log",
            Self::Resync => "resync",
        }
    }
}

fn event(kind: Kind, data: Value) -> NewEvent {
    NewEvent {
        kind: kind.as_str().to_string(),
        data: data.to_string(),
    }
}

/// A job was submitted, edited, paused, resumed, cancelled, retried,
/// requeued, deleted, or ended (`change`), leaving it in `state`.
pub fn job(job: i64, change: &str, state: Option<&str>) -> NewEvent {
    event(
        Kind::Job,
        json!({ "job": job, "change": change, "state": state }),
    )
}

/// Where a tile is: its job, frame, task, lease epoch and rectangle.
#[derive(Debug, Clone, Copy)]
pub struct TileAt {
    pub job: i64,
    pub frame: u32,
    pub task: i64,
    pub epoch: i64,
    pub rect: [u32; 4],
}

impl TileAt {
    fn json(&self) -> Value {
        json!({
            "job": self.job,
            "frame": self.frame,
            "task": self.task,
            "epoch": self.epoch,
            "rect": self.rect,
        })
    }
}

/// A tile's new state (`rendering`, `done`, `failed` or `pending`), by
/// `worker`, with what it cost when done.
pub fn tile(at: &TileAt, state: &str, worker: &str, cost: Option<TileCost>) -> NewEvent {
    let mut data = at.json();
    data["state"] = json!(state);
    data["worker"] = json!(worker);
    if let Some(c) = cost {
        data["wall_seconds"] = json!(c.wall_seconds);
        data["cpu_seconds"] = json!(c.cpu_seconds);
        data["rmse"] = json!(c.rmse);
    }
    event(Kind::Tile, data)
}

/// An attempt at a tile ended with `outcome` (and a failure's message).
pub fn log(at: &TileAt, worker: &str, outcome: &str, message: Option<&str>) -> NewEvent {
    let mut data = at.json();
    data["worker"] = json!(worker);
    data["outcome"] = json!(outcome);
    data["message"] = json!(message);
    event(Kind::Log, data)
}

/// Generation `generation` of a frame's image is stored.
pub fn frame(job: i64, frame: u32, generation: i64) -> NewEvent {
    event(
        Kind::Frame,
        json!({ "job": job, "frame": frame, "generation": generation, "state": "done" }),
    )
}

/// A worker was first seen (after a minute or more unheard), asked to
/// drain, or drained (`change`).
pub fn worker(name: &str, change: &str) -> NewEvent {
    event(Kind::Worker, json!({ "name": name, "change": change }))
}

/// The page must reload: `why` says what it missed.
pub fn resync(why: &str) -> NewEvent {
    event(Kind::Resync, json!({ "why": why }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(e: &NewEvent) -> Value {
        serde_json::from_str(&e.data).unwrap()
    }

    #[test]
    fn tile_events_carry_where_the_tile_is_and_what_it_cost() {
        let at = TileAt {
            job: 3,
            frame: 7,
            task: 40,
            epoch: 2,
            rect: [0, 64, 64, 32],
        };
        let done = tile(
            &at,
            "done",
            "w1",
            Some(TileCost {
                wall_seconds: 1.5,
                cpu_seconds: 2.5,
                rmse: Some(0.01),
            }),
        );
        assert_eq!(done.kind, "tile");
        let d = data(&done);
        assert_eq!(d["rect"], json!([0, 64, 64, 32]));
        assert_eq!(
            (&d["state"], &d["worker"], &d["rmse"]),
            (&json!("done"), &json!("w1"), &json!(0.01))
        );
        let rendering = data(&tile(&at, "rendering", "w1", None));
        assert!(rendering.get("wall_seconds").is_none());
        assert_eq!(data(&job(3, "paused", Some("paused")))["state"], "paused");
        assert_eq!(resync("x").kind, "resync");
    }
}
