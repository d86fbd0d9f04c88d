//! The event log on PostgreSQL. Ids come from a sequence, and a sequence
//! alone would let id 8 commit after id 9, so that a reader past 9 never
//! sees 8. Every publish therefore takes one transaction-level advisory
//! lock before its insert: ids are drawn and committed in lock order.
//! The same statement announces the new events on [`EVENTS_CHANNEL`],
//! which every replica's LISTEN connection turns into a wake-up of its
//! streams. Publishing is one statement a batch; each replica batches.

use super::PostgresStore;
use crate::store::events::PRUNED_THROUGH;
use crate::store::{Event, EventPage, EventWindow, NewEvent, StoreError};

/// The channel new events are announced on.
pub(super) const EVENTS_CHANNEL: &str = "dusk_events";

/// The advisory lock publishes take ("dusk" "ev").
const PUBLISH_LOCK: i64 = 0x6475_736b_6576;

/// Appends `$3` kinds and `$4` data (arrays of one length) at `$2`, under
/// lock `$1`, and announces them.
const PUBLISH: &str = "WITH locked AS (SELECT pg_advisory_xact_lock($1)),
    added AS (
        INSERT INTO events (at, kind, data)
        SELECT $2, e.kind, e.data FROM locked,
            unnest($3::text[], $4::text[]) WITH ORDINALITY AS e(kind, data, n)
        ORDER BY e.n
        RETURNING id)
    SELECT pg_notify('dusk_events', MAX(id)::text) FROM added";

impl PostgresStore {
    pub(super) async fn publish(&self, events: &[NewEvent], now: f64) -> Result<(), StoreError> {
        if events.is_empty() {
            return Ok(());
        }
        let kinds: Vec<&str> = events.iter().map(|e| e.kind.as_str()).collect();
        let data: Vec<&str> = events.iter().map(|e| e.data.as_str()).collect();
        self.retrying(|client| {
            let (kinds, data) = (&kinds, &data);
            async move {
                let statement = client.prepare_cached(PUBLISH).await?;
                client
                    .query(&statement, &[&PUBLISH_LOCK, &now, kinds, data])
                    .await?;
                Ok(())
            }
        })
        .await
    }

    pub(super) async fn events_after(
        &self,
        after: i64,
        limit: usize,
    ) -> Result<EventPage, StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(
                "SELECT id, at, kind, data FROM events WHERE id > $1 ORDER BY id LIMIT $2",
            )
            .await?;
        let rows = client.query(&statement, &[&after, &(limit as i64)]).await?;
        let events = rows
            .iter()
            .map(|r| Event {
                id: r.get(0),
                at: r.get(1),
                kind: r.get(2),
                data: r.get(3),
            })
            .collect();
        // Read after the events: a prune in between shows as a gap.
        let gap = pruned_through(&client).await? > after;
        Ok(EventPage { events, gap })
    }

    pub(super) async fn last_event(&self) -> Result<i64, StoreError> {
        let client = self.pool.get().await?;
        let newest: Option<i64> = client
            .query_one("SELECT MAX(id) FROM events", &[])
            .await?
            .get(0);
        Ok(newest.unwrap_or(0).max(pruned_through(&client).await?))
    }

    pub(super) async fn prune_live(&self, window: EventWindow, now: f64) -> Result<(), StoreError> {
        self.retrying(|client| async move {
            client
                .execute(
                    "WITH cutoff AS (
                        SELECT MAX(id) AS id FROM events
                        WHERE at < $1 OR id <= (SELECT MAX(id) FROM events) - $2),
                    gone AS (
                        DELETE FROM events USING cutoff WHERE events.id <= cutoff.id)
                    INSERT INTO settings (name, value)
                    SELECT $3, cutoff.id::text FROM cutoff WHERE cutoff.id IS NOT NULL
                    ON CONFLICT (name) DO UPDATE SET value = excluded.value
                    WHERE settings.value::bigint < excluded.value::bigint",
                    &[&(now - window.seconds), &window.rows, &PRUNED_THROUGH],
                )
                .await?;
            client
                .execute("DELETE FROM sessions WHERE expires <= $1", &[&now])
                .await?;
            Ok(())
        })
        .await
    }
}

async fn pruned_through(client: &deadpool_postgres::Object) -> Result<i64, StoreError> {
    let row = client
        .query_opt(
            "SELECT value FROM settings WHERE name = $1",
            &[&PRUNED_THROUGH],
        )
        .await?;
    Ok(row
        .and_then(|r| r.get::<_, String>(0).parse().ok())
        .unwrap_or(0))
}
