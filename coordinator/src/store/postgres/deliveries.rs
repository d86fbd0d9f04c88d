//! Deliveries of job ends and the farm's settings on PostgreSQL. A claim
//! is one statement that locks the due rows it takes with `SKIP LOCKED`,
//! so replicas claiming at once take different deliveries; a result is
//! recorded only while its replica still holds the claim.

use tokio_postgres::Row;

use super::PostgresStore;
use crate::store::StoreError;
use crate::store::delivery::{
    AttemptResult, DELIVERY_COLUMNS, Delivery, JobEnd, Next, WEBHOOK_SECRET,
};

/// Queues the end of job `$1` at `$2` for its URL, if it names one; its
/// frames counted by its `job_counts` rows.
const ENQUEUE: &str = "INSERT INTO deliveries (job_id, url, job_name, state, error, frames_done,
        frames_total, finished_at, next_attempt)
     SELECT id, notify, name, state, error,
        (SELECT COALESCE(SUM(frames_written), 0) FROM job_counts WHERE job_id = jobs.id),
        (SELECT COALESCE(SUM(frames), 0) FROM job_counts WHERE job_id = jobs.id), $2, $2
     FROM jobs WHERE id = $1 AND notify IS NOT NULL";

/// Queues the end of `job` (which the caller's transaction just ended),
/// due at once. The time is the wall clock's, not a caller's: it is what
/// receivers are told as `finished_at`, and the methods that end a job
/// take no clock.
pub(super) async fn enqueue(
    tx: &deadpool_postgres::Transaction<'_>,
    job: i64,
) -> Result<(), StoreError> {
    tx.execute(ENQUEUE, &[&job, &crate::state::now()]).await?;
    Ok(())
}

fn delivery_from_row(r: &Row) -> Delivery {
    Delivery {
        id: r.get(0),
        url: r.get(1),
        end: JobEnd {
            job: r.get(2),
            name: r.get(3),
            state: r.get(4),
            error: r.get(5),
            frames_done: r.get(6),
            frames_total: r.get(7),
            finished_at: r.get(8),
        },
        outcome: r.get(9),
        attempts: r.get(10),
        next_attempt: r.get(11),
        last_status: r.get(12),
        last_error: r.get(13),
        delivered_at: r.get(14),
    }
}

impl PostgresStore {
    pub(super) async fn webhook_secret(&self, candidate: &str) -> Result<String, StoreError> {
        self.retrying(|client| async move {
            client
                .execute(
                    "INSERT INTO settings (name, value) VALUES ($1, $2) ON CONFLICT (name) DO NOTHING",
                    &[&WEBHOOK_SECRET, &candidate],
                )
                .await?;
            Ok(client
                .query_one(
                    "SELECT value FROM settings WHERE name = $1",
                    &[&WEBHOOK_SECRET],
                )
                .await?
                .get(0))
        })
        .await
    }

    pub(super) async fn claim_deliveries(
        &self,
        replica: &str,
        now: f64,
        seconds: f64,
        limit: usize,
    ) -> Result<Vec<Delivery>, StoreError> {
        let sql = format!(
            "UPDATE deliveries SET claim_replica = $2, claim_expires = $3, attempts = attempts + 1
             WHERE id IN (SELECT id FROM deliveries
                          WHERE outcome = 'pending' AND next_attempt <= $1
                            AND (claim_expires IS NULL OR claim_expires < $1)
                          ORDER BY next_attempt, id LIMIT $4
                          FOR UPDATE SKIP LOCKED)
             RETURNING {DELIVERY_COLUMNS}"
        );
        let (sql, until, limit) = (&sql, now + seconds, limit as i64);
        self.retrying(|client| async move {
            Ok(client
                .query(sql, &[&now, &replica, &until, &limit])
                .await?
                .iter()
                .map(delivery_from_row)
                .collect())
        })
        .await
    }

    pub(super) async fn record_attempt(
        &self,
        id: i64,
        replica: &str,
        result: &AttemptResult,
    ) -> Result<bool, StoreError> {
        let delivered = matches!(result.next, Next::Delivered);
        self.retrying(|client| async move {
            let changed = client
                .execute(
                    "UPDATE deliveries SET outcome = $3, next_attempt = $4, last_status = $5,
                        last_error = $6,
                        delivered_at = CASE WHEN $7 THEN $8 ELSE delivered_at END,
                        claim_replica = NULL, claim_expires = NULL
                     WHERE id = $1 AND claim_replica = $2 AND outcome = 'pending'",
                    &[
                        &id,
                        &replica,
                        &result.next.outcome(),
                        &result.next.next_attempt(),
                        &result.status,
                        &result.error,
                        &delivered,
                        &result.now,
                    ],
                )
                .await?;
            Ok(changed > 0)
        })
        .await
    }

    pub(super) async fn deliveries(&self, job: i64) -> Result<Vec<Delivery>, StoreError> {
        let client = self.pool.get().await?;
        Ok(client
            .query(
                &format!("SELECT {DELIVERY_COLUMNS} FROM deliveries WHERE job_id = $1 ORDER BY id"),
                &[&job],
            )
            .await?
            .iter()
            .map(delivery_from_row)
            .collect())
    }
}
