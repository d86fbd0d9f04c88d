//! Deliveries of job ends and the farm's settings on SQLite. One writer,
//! so a claim is one `UPDATE … RETURNING` with no row locks.

use rusqlite::{TransactionBehavior, params};

use super::SqliteQueue;
use crate::store::StoreError;
use crate::store::delivery::{AttemptResult, DELIVERY_COLUMNS, Delivery, JobEnd, WEBHOOK_SECRET};

/// Queues the end of job `?1` at `?2` for its URL, if it names one; its
/// frames counted by its `job_counts` row.
const ENQUEUE: &str = "INSERT INTO deliveries (job_id, url, job_name, state, error, frames_done,
        frames_total, finished_at, next_attempt)
     SELECT id, notify, name, state, error, IFNULL(c.frames_written, 0), IFNULL(c.frames, 0), ?2, ?2
     FROM jobs LEFT JOIN job_counts c ON c.job_id = jobs.id WHERE id = ?1 AND notify IS NOT NULL";

/// Queues the end of `job` (which the caller's transaction just ended),
/// due at once. The time is the wall clock's, not a caller's: it is what
/// receivers are told as `finished_at`, and the methods that end a job
/// take no clock.
pub(super) fn enqueue(tx: &rusqlite::Transaction<'_>, job: i64) -> Result<(), StoreError> {
    tx.execute(ENQUEUE, params![job, crate::state::now()])?;
    Ok(())
}

fn delivery_from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<Delivery> {
    Ok(Delivery {
        id: r.get(0)?,
        url: r.get(1)?,
        end: JobEnd {
            job: r.get(2)?,
            name: r.get(3)?,
            state: r.get(4)?,
            error: r.get(5)?,
            frames_done: r.get(6)?,
            frames_total: r.get(7)?,
            finished_at: r.get(8)?,
        },
        outcome: r.get(9)?,
        attempts: r.get(10)?,
        next_attempt: r.get(11)?,
        last_status: r.get(12)?,
        last_error: r.get(13)?,
        delivered_at: r.get(14)?,
    })
}

impl SqliteQueue {
    /// The farm's webhook secret: `candidate` if none was stored yet.
    pub fn webhook_secret(&mut self, candidate: &str) -> Result<String, StoreError> {
        self.db.execute(
            "INSERT INTO settings (name, value) VALUES (?1, ?2) ON CONFLICT (name) DO NOTHING",
            params![WEBHOOK_SECRET, candidate],
        )?;
        Ok(self.db.query_row(
            "SELECT value FROM settings WHERE name = ?1",
            params![WEBHOOK_SECRET],
            |r| r.get(0),
        )?)
    }

    /// Claims up to `limit` due deliveries for `replica` until
    /// `now + seconds`, counting an attempt of each.
    pub fn claim_deliveries(
        &mut self,
        replica: &str,
        now: f64,
        seconds: f64,
        limit: usize,
    ) -> Result<Vec<Delivery>, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let claimed = {
            let mut q = tx.prepare(&format!(
                "UPDATE deliveries SET claim_replica = ?2, claim_expires = ?3, attempts = attempts + 1
                 WHERE id IN (SELECT id FROM deliveries
                              WHERE outcome = 'pending' AND next_attempt <= ?1
                                AND (claim_expires IS NULL OR claim_expires < ?1)
                              ORDER BY next_attempt, id LIMIT ?4)
                 RETURNING {DELIVERY_COLUMNS}"
            ))?;
            let rows = q.query_map(
                params![now, replica, now + seconds, limit as i64],
                delivery_from_row,
            )?;
            rows.collect::<Result<Vec<_>, _>>()?
        };
        tx.commit()?;
        Ok(claimed)
    }

    /// Records an attempt of a delivery `replica` holds; whether it still
    /// held it (a lapsed claim taken over by another is left alone).
    pub fn record_attempt(
        &mut self,
        id: i64,
        replica: &str,
        result: &AttemptResult,
    ) -> Result<bool, StoreError> {
        let delivered = matches!(result.next, crate::store::delivery::Next::Delivered);
        let changed = self.db.execute(
            "UPDATE deliveries SET outcome = ?3, next_attempt = ?4, last_status = ?5,
                last_error = ?6, delivered_at = CASE WHEN ?7 THEN ?8 ELSE delivered_at END,
                claim_replica = NULL, claim_expires = NULL
             WHERE id = ?1 AND claim_replica = ?2 AND outcome = 'pending'",
            params![
                id,
                replica,
                result.next.outcome(),
                result.next.next_attempt(),
                result.status,
                result.error,
                delivered,
                result.now
            ],
        )?;
        Ok(changed > 0)
    }

    /// A job's deliveries, oldest first.
    pub fn deliveries(&self, job: i64) -> Result<Vec<Delivery>, StoreError> {
        let mut q = self.db.prepare(&format!(
            "SELECT {DELIVERY_COLUMNS} FROM deliveries WHERE job_id = ?1 ORDER BY id"
        ))?;
        let rows = q.query_map(params![job], delivery_from_row)?;
        Ok(rows.collect::<Result<_, _>>()?)
    }
}
