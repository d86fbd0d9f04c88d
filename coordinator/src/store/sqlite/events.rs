//! The event log on SQLite: one writer, so ids (`AUTOINCREMENT`) are
//! visible in the order they are given.

use rusqlite::{OptionalExtension, TransactionBehavior, params};

use super::SqliteQueue;
use crate::store::events::PRUNED_THROUGH;
use crate::store::{Event, EventPage, EventWindow, NewEvent, StoreError};

impl SqliteQueue {
    pub fn publish(&mut self, events: &[NewEvent], now: f64) -> Result<(), StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        {
            let mut insert =
                tx.prepare_cached("INSERT INTO events (at, kind, data) VALUES (?1, ?2, ?3)")?;
            for e in events {
                insert.execute(params![now, e.kind, e.data])?;
            }
        }
        tx.commit()?;
        Ok(())
    }

    pub fn events_after(&self, after: i64, limit: usize) -> Result<EventPage, StoreError> {
        let mut q = self.db.prepare_cached(
            "SELECT id, at, kind, data FROM events WHERE id > ?1 ORDER BY id LIMIT ?2",
        )?;
        let events = q
            .query_map(params![after, limit as i64], |r| {
                Ok(Event {
                    id: r.get(0)?,
                    at: r.get(1)?,
                    kind: r.get(2)?,
                    data: r.get(3)?,
                })
            })?
            .collect::<Result<Vec<_>, _>>()?;
        // Read after the events: a prune in between shows as a gap.
        let gap = self.pruned_through()? > after;
        Ok(EventPage { events, gap })
    }

    pub fn last_event(&self) -> Result<i64, StoreError> {
        let newest: Option<i64> = self
            .db
            .query_row("SELECT MAX(id) FROM events", [], |r| r.get(0))?;
        Ok(newest.unwrap_or(0).max(self.pruned_through()?))
    }

    fn pruned_through(&self) -> Result<i64, StoreError> {
        let value: Option<String> = self
            .db
            .query_row(
                "SELECT value FROM settings WHERE name = ?1",
                params![PRUNED_THROUGH],
                |r| r.get(0),
            )
            .optional()?;
        Ok(value.and_then(|v| v.parse().ok()).unwrap_or(0))
    }

    pub fn prune_live(&mut self, window: EventWindow, now: f64) -> Result<(), StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let cutoff: Option<i64> = tx.query_row(
            "SELECT MAX(id) FROM events
             WHERE at < ?1 OR id <= (SELECT MAX(id) FROM events) - ?2",
            params![now - window.seconds, window.rows],
            |r| r.get(0),
        )?;
        if let Some(cutoff) = cutoff {
            tx.execute("DELETE FROM events WHERE id <= ?1", params![cutoff])?;
            tx.execute(
                "INSERT INTO settings (name, value) VALUES (?1, ?2)
                 ON CONFLICT (name) DO UPDATE SET value = excluded.value
                 WHERE CAST(settings.value AS INTEGER) < CAST(excluded.value AS INTEGER)",
                params![PRUNED_THROUGH, cutoff.to_string()],
            )?;
        }
        tx.execute("DELETE FROM sessions WHERE expires <= ?1", params![now])?;
        tx.commit()?;
        Ok(())
    }
}
