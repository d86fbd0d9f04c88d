//! Leases on PostgreSQL: claiming the next task with `FOR UPDATE SKIP
//! LOCKED` (replicas leasing at once each take a different task and never
//! wait on each other), extending, giving back, failing, expiring.

use super::{PostgresStore, announce, transaction, u32_of};
use crate::store::{Lease, StoreError, WORKER_FAILURE_LIMIT, WorkerId};

/// The condition that makes a task's lease `$2` live (the task is `t`,
/// its job `j`).
pub(super) const LIVE: &str = "t.id = $1 AND t.epoch = $2 AND t.state = 'leased'
    AND j.id = t.job_id AND j.state IN ('queued', 'running')";

/// What one try at leasing found.
enum Attempt {
    Leased(Lease),
    Nothing,
    /// Another build started the job meanwhile: look again.
    Raced,
}

impl PostgresStore {
    pub(super) async fn lease(
        &self,
        worker: WorkerId<'_>,
        now: f64,
        seconds: f64,
    ) -> Result<Option<Lease>, StoreError> {
        // Each race excludes the job it lost, so a few tries always end.
        for _ in 0..16 {
            match self.try_lease(worker, now, seconds).await? {
                Attempt::Leased(lease) => return Ok(Some(lease)),
                Attempt::Nothing => return Ok(None),
                Attempt::Raced => {}
            }
        }
        Ok(None)
    }

    async fn try_lease(
        &self,
        worker: WorkerId<'_>,
        now: f64,
        seconds: f64,
    ) -> Result<Attempt, StoreError> {
        transaction!(self, |tx| {
            let expired = Self::expire_in(&tx, now).await?;
            announce(&tx, expired.saturating_sub(1)).await?;
            let pick = tx
                .prepare_cached(
                    "SELECT t.id, t.job_id, t.frame, f.time, t.x, t.y, t.w, t.h, t.epoch,
                        j.state, j.build
                     FROM tasks t JOIN jobs j ON j.id = t.job_id
                       JOIN frames f ON f.job_id = t.job_id AND f.frame = t.frame
                     WHERE t.state = 'queued' AND j.state IN ('queued', 'running')
                       AND (j.build IS NULL OR j.build = $3)
                       AND j.requires <@ $4::TEXT[]
                       AND (SELECT COUNT(*) FROM failures x WHERE x.job_id = t.job_id AND x.worker = $1) < $2
                     ORDER BY j.priority DESC, j.id ASC,
                       EXISTS (SELECT 1 FROM failures x WHERE x.task_id = t.id AND x.worker = $1) ASC,
                       t.rank ASC
                     LIMIT 1
                     FOR UPDATE OF t SKIP LOCKED",
                )
                .await?;
            let Some(row) = tx
                .query_opt(
                    &pick,
                    &[
                        &worker.name,
                        &WORKER_FAILURE_LIMIT,
                        &worker.build,
                        &worker.tags,
                    ],
                )
                .await?
            else {
                return Ok(Attempt::Nothing);
            };
            let lease = Lease {
                task: row.get(0),
                job: row.get(1),
                frame: u32_of(row.get(2)),
                time: row.get(3),
                rect: [4, 5, 6, 7].map(|i| u32_of(row.get(i))),
                epoch: row.get::<_, i64>(8) + 1,
            };
            let (job_state, build): (String, Option<String>) = (row.get(9), row.get(10));
            if job_state == "queued" || build.is_none() {
                // The job's first lease: it runs on this worker's build,
                // unless another build's worker got there first.
                let started = tx
                    .query_opt(
                        "UPDATE jobs SET state = CASE WHEN state = 'queued' THEN 'running' ELSE state END,
                            build = COALESCE(build, $2)
                         WHERE id = $1 AND state IN ('queued', 'running') RETURNING build",
                        &[&lease.job, &worker.build],
                    )
                    .await?;
                let build: Option<String> = started.and_then(|r| r.get(0));
                if build.as_deref() != Some(worker.build) {
                    return Ok(Attempt::Raced);
                }
            }
            let update = tx
                .prepare_cached(
                    "UPDATE tasks SET state = 'leased', epoch = $2, worker = $3, lease_expires = $4 WHERE id = $1",
                )
                .await?;
            tx.execute(
                &update,
                &[&lease.task, &lease.epoch, &worker.name, &(now + seconds)],
            )
            .await?;
            Attempt::Leased(lease)
        })
    }

    /// Returns expired leases to the queue inside `tx`; how many.
    async fn expire_in(
        tx: &deadpool_postgres::Transaction<'_>,
        now: f64,
    ) -> Result<usize, StoreError> {
        let expire = tx
            .prepare_cached(
                "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL
                 WHERE state = 'leased' AND lease_expires < $1",
            )
            .await?;
        Ok(tx.execute(&expire, &[&now]).await? as usize)
    }

    pub(super) async fn expire(&self, now: f64) -> Result<usize, StoreError> {
        transaction!(self, |tx| {
            let expired = Self::expire_in(&tx, now).await?;
            announce(&tx, expired).await?;
            expired
        })
    }

    pub(super) async fn heartbeat(
        &self,
        task: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<(), StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(&format!(
                "UPDATE tasks t SET lease_expires = $3 FROM jobs j WHERE {LIVE}"
            ))
            .await?;
        match client
            .execute(&statement, &[&task, &epoch, &(now + seconds)])
            .await?
        {
            0 => Err(StoreError::Stale { task, epoch }),
            _ => Ok(()),
        }
    }

    pub(super) async fn release(&self, task: i64, epoch: i64) -> Result<(), StoreError> {
        transaction!(self, |tx| {
            let released = tx
                .execute(
                    &format!(
                        "UPDATE tasks t SET state = 'queued', worker = NULL, lease_expires = NULL
                         FROM jobs j WHERE {LIVE}"
                    ),
                    &[&task, &epoch],
                )
                .await?;
            if released == 0 {
                return Err(StoreError::Stale { task, epoch });
            }
            announce(&tx, 1).await?;
        })
    }

    pub(super) async fn fail(
        &self,
        task: i64,
        epoch: i64,
        worker: &str,
        message: &str,
    ) -> Result<(), StoreError> {
        transaction!(self, |tx| {
            let row = tx
                .query_opt(
                    &format!(
                        "SELECT t.job_id, t.attempts + 1, j.max_attempts, t.frame
                         FROM tasks t, jobs j WHERE {LIVE} FOR UPDATE OF t"
                    ),
                    &[&task, &epoch],
                )
                .await?
                .ok_or(StoreError::Stale { task, epoch })?;
            let (job, attempts, max, frame): (i64, i64, i64, i64) =
                (row.get(0), row.get(1), row.get(2), row.get(3));
            tx.execute(
                "INSERT INTO failures (task_id, job_id, worker) VALUES ($1, $2, $3)",
                &[&task, &job, &worker],
            )
            .await?;
            let failed = attempts >= max;
            tx.execute(
                "UPDATE tasks SET state = $2, attempts = $3, last_error = $4, worker = NULL, lease_expires = NULL WHERE id = $1",
                &[&task, &if failed { "failed" } else { "queued" }, &attempts, &message],
            )
            .await?;
            if failed {
                tx.execute(
                    "UPDATE jobs SET state = 'failed', error = $2 WHERE id = $1",
                    &[
                        &job,
                        &format!("frame {frame} failed {attempts} times: {message}"),
                    ],
                )
                .await?;
            } else {
                announce(&tx, 1).await?;
            }
        })
    }
}
