//! Leases on PostgreSQL: claiming the next task with `FOR UPDATE SKIP
//! LOCKED` (replicas leasing at once each take a different task and never
//! wait on each other), extending, giving back, failing, expiring.

use super::attempts::close_attempt;
use super::{PostgresStore, announce, checks, transaction, u32_of};
use crate::store::{Lease, LeaseHolder, Leased, StoreError, WORKER_FAILURE_LIMIT, WorkerId};

/// The condition that makes a task's lease `$2` live (the task is `t`,
/// its job `j`). A paused job's leases stay live: they finish.
pub(super) const LIVE: &str = "t.id = $1 AND t.epoch = $2 AND t.state = 'leased'
    AND j.id = t.job_id AND j.state IN ('queued', 'running', 'paused')";

/// Leases the first queued task of job `$1` in preview rank for worker
/// `$2` until `$3` (recording `$4` as the lease's start), tasks it has
/// failed last, skipping tasks other
/// transactions hold: the first branch walks `tasks_by_state` in rank
/// order past the worker's failed tasks and stops at the first it can
/// lock; the second, run only when the first finds none, takes the first
/// it can lock whatever its failures. Cost: a few index probes, whatever
/// the queue's length. Answers the task, frame, frame time, rectangle and
/// new epoch, and opens the lease's attempt.
const PICK_IN_JOB: &str = "WITH pick AS (
        SELECT id FROM (
            SELECT * FROM (
                SELECT c.id FROM tasks c WHERE c.state = 'queued' AND c.job_id = $1
                  AND NOT EXISTS (SELECT 1 FROM failures x WHERE x.task_id = c.id AND x.worker = $2)
                ORDER BY c.rank LIMIT 1 FOR UPDATE SKIP LOCKED) fresh
            UNION ALL
            SELECT * FROM (
                SELECT c.id FROM tasks c WHERE c.state = 'queued' AND c.job_id = $1
                ORDER BY c.rank LIMIT 1 FOR UPDATE SKIP LOCKED) failed
            LIMIT 1) first),
    leased AS (
        UPDATE tasks t SET state = 'leased', epoch = t.epoch + 1, worker = $2, lease_expires = $3,
            leased_at = $4, leased_epoch = t.epoch + 1, lease_secret = $5
        FROM pick WHERE t.id = pick.id
        RETURNING t.id, t.job_id, t.frame,
            (SELECT f.time FROM frames f WHERE f.job_id = t.job_id AND f.frame = t.frame) AS time,
            t.x, t.y, t.w, t.h, t.epoch),
    opened AS (
        INSERT INTO attempts (task_id, epoch, job_id, frame, worker, started)
        SELECT id, epoch, job_id, frame, $2, $4 FROM leased ON CONFLICT DO NOTHING)
    SELECT id, frame, time, x, y, w, h, epoch FROM leased";

impl PostgresStore {
    /// The task's last lease: epoch, worker (the last one named), secret.
    pub(super) async fn lease_holder(&self, task: i64) -> Result<Option<LeaseHolder>, StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(
                "SELECT t.epoch, COALESCE(t.worker, a.worker, ''), t.lease_secret FROM tasks t
                 LEFT JOIN attempts a ON a.task_id = t.id AND a.epoch = t.epoch
                 WHERE t.id = $1",
            )
            .await?;
        Ok(client
            .query_opt(&statement, &[&task])
            .await?
            .map(|row| LeaseHolder {
                epoch: row.get(0),
                worker: row.get(1),
                secret: row.get(2),
            }))
    }
}

/// A job a worker may lease from.
struct Candidate {
    id: i64,
    state: String,
    build: Option<String>,
}

/// What one try at leasing found.
enum Attempt {
    Leased(Lease),
    Nothing,
    /// The worker was asked to drain, and this answer delivers it.
    Drain,
    /// Another build started the job meanwhile: look again.
    Raced,
    /// A check to render.
    Check(Lease),
    /// The worker is quarantined.
    Quarantined,
}

impl PostgresStore {
    pub(super) async fn lease(
        &self,
        worker: WorkerId<'_>,
        now: f64,
        seconds: f64,
    ) -> Result<Leased, StoreError> {
        // Each race excludes the job it lost, so a few tries always end.
        for _ in 0..16 {
            match self.try_lease(worker, now, seconds).await? {
                Attempt::Leased(lease) => return Ok(Leased::Task(lease)),
                Attempt::Nothing => return Ok(Leased::Nothing),
                Attempt::Drain => return Ok(Leased::Drain),
                Attempt::Check(lease) => return Ok(Leased::Check(lease)),
                Attempt::Quarantined => return Ok(Leased::Quarantined),
                Attempt::Raced => {}
            }
        }
        Ok(Leased::Nothing)
    }

    async fn try_lease(
        &self,
        worker: WorkerId<'_>,
        now: f64,
        seconds: f64,
    ) -> Result<Attempt, StoreError> {
        transaction!(self, |tx| {
            let (expired, drain, candidates) = Self::expire_and_list_jobs(&tx, worker, now).await?;
            if drain && worker.drains {
                // Every expired task is someone else's to take.
                announce(&tx, expired).await?;
                tx.execute(
                    "UPDATE workers SET drain_requested = NULL, drained = $2 WHERE name = $1",
                    &[&worker.name, &now],
                )
                .await?;
                Attempt::Drain
            } else if checks::quarantined(&tx, worker.name).await? {
                announce(&tx, expired).await?;
                Attempt::Quarantined
            } else {
                let lapsed = checks::expire(&tx, now).await?;
                if let Some(check) = checks::lease(&tx, worker, now, seconds).await? {
                    announce(&tx, expired + lapsed.saturating_sub(1)).await?;
                    Attempt::Check(check)
                } else {
                    announce(&tx, expired.saturating_sub(1)).await?;
                    match Self::pick(&tx, worker, &candidates, now, seconds).await? {
                        leased @ Attempt::Leased(_) => leased,
                        // Nothing, or a race lost: roll back.
                        other => return Ok(other),
                    }
                }
            }
        })
    }

    /// Leases the first task `worker` may take of the `candidates`' inside
    /// `tx`; the caller rolls back unless it is [`Attempt::Leased`].
    async fn pick(
        tx: &deadpool_postgres::Transaction<'_>,
        worker: WorkerId<'_>,
        candidates: &[Candidate],
        now: f64,
        seconds: f64,
    ) -> Result<Attempt, StoreError> {
        let pick = tx.prepare_cached(PICK_IN_JOB).await?;
        let secret = super::super::model::lease_secret();
        let mut leased = None;
        for candidate in candidates {
            let found = tx
                .query_opt(
                    &pick,
                    &[&candidate.id, &worker.name, &(now + seconds), &now, &secret],
                )
                .await?;
            if let Some(row) = found {
                leased = Some((candidate, row));
                break;
            }
        }
        let Some((job, row)) = leased else {
            return Ok(Attempt::Nothing);
        };
        let lease = Lease {
            task: row.get(0),
            job: job.id,
            frame: u32_of(row.get(1)),
            time: row.get(2),
            rect: [3, 4, 5, 6].map(|i| u32_of(row.get(i))),
            epoch: row.get(7),
            secret,
        };
        if job.state == "queued" || job.build.is_none() {
            // The job's first lease: it runs on this worker's build,
            // unless another build's worker got there first (then
            // the task's lease above rolls back with the rest).
            let started = tx
                    .query_opt(
                        "UPDATE jobs SET state = CASE WHEN state = 'queued' THEN 'running' ELSE state END,
                            build = COALESCE(build, $2), started = COALESCE(started, $3)
                         WHERE id = $1 AND state IN ('queued', 'running') RETURNING build",
                        &[&lease.job, &worker.build, &now],
                    )
                    .await?;
            let build: Option<String> = started.and_then(|r| r.get(0));
            if build.as_deref() != Some(worker.build) {
                return Ok(Attempt::Raced);
            }
        }
        Ok(Attempt::Leased(lease))
    }

    /// Returns expired leases to the queue and lists the jobs `worker`
    /// may lease from that have a queued task, best first, in one
    /// statement: how many leases expired, whether the worker is asked to
    /// drain, and the jobs. (The statement
    /// reads the tables as they were before its own changes, so a job
    /// whose only free tasks have just expired is found through
    /// `expired`; the picks that follow see those tasks queued.)
    async fn expire_and_list_jobs(
        tx: &deadpool_postgres::Transaction<'_>,
        worker: WorkerId<'_>,
        now: f64,
    ) -> Result<(usize, bool, Vec<Candidate>), StoreError> {
        let list = tx
            .prepare_cached(
                "WITH expired AS (
                    UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL
                    WHERE state = 'leased' AND lease_expires < $1 RETURNING id, epoch, job_id),
                 lapsed AS (
                    UPDATE attempts a SET outcome = 'lapsed', ended = $1 FROM expired e
                    WHERE a.task_id = e.id AND a.epoch = e.epoch AND a.outcome IS NULL),
                 candidates AS (
                    SELECT j.id, j.state, j.build FROM jobs j
                    WHERE j.state IN ('queued', 'running')
                      AND (j.build IS NULL OR j.build = $2)
                      AND j.requires <@ $3::TEXT[]
                      AND (SELECT COUNT(*) FROM failures x WHERE x.job_id = j.id AND x.worker = $4) < $5
                      AND (EXISTS (SELECT 1 FROM tasks c WHERE c.state = 'queued' AND c.job_id = j.id)
                        OR EXISTS (SELECT 1 FROM expired e WHERE e.job_id = j.id))
                    ORDER BY j.priority DESC, j.id ASC)
                 SELECT (SELECT COUNT(*) FROM expired),
                    ARRAY(SELECT id FROM candidates), ARRAY(SELECT state FROM candidates),
                    ARRAY(SELECT build FROM candidates),
                    EXISTS (SELECT 1 FROM workers w
                            WHERE w.name = $4 AND w.drain_requested IS NOT NULL)",
            )
            .await?;
        let row = tx
            .query_one(
                &list,
                &[
                    &now,
                    &worker.build,
                    &worker.tags,
                    &worker.name,
                    &WORKER_FAILURE_LIMIT,
                ],
            )
            .await?;
        let expired = usize::try_from(row.get::<_, i64>(0)).unwrap_or(0);
        let drain: bool = row.get(4);
        let (ids, states, builds): (Vec<i64>, Vec<String>, Vec<Option<String>>) =
            (row.get(1), row.get(2), row.get(3));
        let candidates = ids
            .into_iter()
            .zip(states)
            .zip(builds)
            .map(|((id, state), build)| Candidate { id, state, build })
            .collect();
        Ok((expired, drain, candidates))
    }

    /// Returns expired leases to the queue inside `tx`; how many.
    async fn expire_in(
        tx: &deadpool_postgres::Transaction<'_>,
        now: f64,
    ) -> Result<usize, StoreError> {
        let expire = tx
            .prepare_cached(
                "WITH expired AS (
                    UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL
                    WHERE state = 'leased' AND lease_expires < $1 RETURNING id, epoch),
                 lapsed AS (
                    UPDATE attempts a SET outcome = 'lapsed', ended = $1 FROM expired e
                    WHERE a.task_id = e.id AND a.epoch = e.epoch AND a.outcome IS NULL)
                 SELECT COUNT(*) FROM expired",
            )
            .await?;
        let expired: i64 = tx.query_one(&expire, &[&now]).await?.get(0);
        Ok(usize::try_from(expired).unwrap_or(0))
    }

    pub(super) async fn expire(&self, now: f64) -> Result<usize, StoreError> {
        transaction!(self, |tx| {
            let expired = Self::expire_in(&tx, now).await? + checks::expire(&tx, now).await?;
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
    ) -> Result<bool, StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(&format!(
                "UPDATE tasks t SET lease_expires = $3 FROM jobs j WHERE {LIVE}
                 RETURNING EXISTS (SELECT 1 FROM workers w
                                   WHERE w.name = t.worker AND w.drain_requested IS NOT NULL)"
            ))
            .await?;
        match client
            .query_opt(&statement, &[&task, &epoch, &(now + seconds)])
            .await?
        {
            None => Err(StoreError::Stale { task, epoch }),
            Some(row) => Ok(row.get(0)),
        }
    }

    pub(super) async fn release(&self, task: i64, epoch: i64, now: f64) -> Result<(), StoreError> {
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
            close_attempt(&tx, (task, epoch), "released", now, (None, None)).await?;
            announce(&tx, 1).await?;
        })
    }

    pub(super) async fn fail(
        &self,
        task: i64,
        epoch: i64,
        worker: &str,
        (message, log): (&str, Option<&str>),
        now: f64,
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
            close_attempt(&tx, (task, epoch), "failed", now, (Some(message), log)).await?;
            tx.execute(
                "INSERT INTO failures (task_id, job_id, worker) VALUES ($1, $2, $3)",
                &[&task, &job, &worker],
            )
            .await?;
            tx.execute(
                "UPDATE workers SET failures = failures + 1 WHERE name = $1",
                &[&worker],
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
                    "UPDATE jobs SET state = 'failed', error = $2, ended = $3 WHERE id = $1",
                    &[
                        &job,
                        &format!("frame {frame} failed {attempts} times: {message}"),
                        &now,
                    ],
                )
                .await?;
                super::deliveries::enqueue(&tx, job).await?;
            } else {
                announce(&tx, 1).await?;
            }
        })
    }
}
