//! The event log the dashboard's live stream (`GET /v1/events`) replays
//! from: one row per event, with an id every replica agrees on, so a page
//! that reconnects to any replica with `Last-Event-ID` gets exactly the
//! events it missed, or is told to reload when they were pruned.
//!
//! Ids only grow and are visible in order: SQLite has one writer and
//! `AUTOINCREMENT`; on PostgreSQL events are inserted under one advisory
//! lock, so no id commits after a higher one and a reader that has seen id
//! N has seen every id below it. Pruning records the highest id it
//! deleted (`events_pruned_through` in `settings`), which is what tells a
//! replay whether its gap is still covered.

/// An event to append: its type (the SSE `event:` line) and its JSON.
#[derive(Debug, Clone, PartialEq)]
pub struct NewEvent {
    pub kind: String,
    pub data: String,
}

/// An event of the log.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub id: i64,
    pub at: f64,
    pub kind: String,
    pub data: String,
}

/// A read of the log after some id.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EventPage {
    /// The events after the id, oldest first (at most the limit asked).
    pub events: Vec<Event>,
    /// Whether events after the id were pruned before this read: the
    /// reader has missed events it can no longer get.
    pub gap: bool,
}

/// How much of the log is kept: events younger than `seconds`, and of
/// those at most the newest `rows`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventWindow {
    pub seconds: f64,
    pub rows: i64,
}

impl Default for EventWindow {
    /// An hour, at most 50,000 events (a few MB): a page closed over lunch
    /// reloads; one that lost its connection for minutes catches up.
    fn default() -> Self {
        Self {
            seconds: 3600.0,
            rows: 50_000,
        }
    }
}

/// The `settings` row that records the highest pruned id.
pub const PRUNED_THROUGH: &str = "events_pruned_through";
