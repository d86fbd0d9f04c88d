//! Leases: handing a task to a worker for a limited time, extending it,
//! giving it back, and recording a failed attempt.

use rusqlite::{OptionalExtension, TransactionBehavior, params};

use super::{SqliteQueue, attempts};
use crate::store::{Lease, Leased, StoreError, TaskState, WORKER_FAILURE_LIMIT, WorkerId};

impl SqliteQueue {
    /// Leases the next task for `worker` for `seconds`: the highest-priority
    /// job first (oldest among equals), then the task's preview rank; tasks
    /// this worker has failed go last, jobs it has failed too often and
    /// jobs started by another renderer build are skipped; a worker asked
    /// to drain that obeys drain answers gets one instead.
    pub fn lease(
        &mut self,
        worker: WorkerId<'_>,
        now: f64,
        seconds: f64,
    ) -> Result<Leased, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        attempts::close_lapsed(&tx, now)?;
        tx.execute(
            "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL
             WHERE state = 'leased' AND lease_expires < ?1",
            params![now],
        )?;
        if worker.drains {
            let delivered = tx.execute(
                "UPDATE workers SET drain_requested = NULL, drained = ?2
                 WHERE name = ?1 AND drain_requested IS NOT NULL",
                params![worker.name, now],
            )?;
            if delivered > 0 {
                tx.commit()?;
                return Ok(Leased::Drain);
            }
        }
        let next = tx
            .query_row(
                "SELECT t.id, t.job_id, t.frame, f.time, t.x, t.y, t.w, t.h, t.epoch
                 FROM tasks t JOIN jobs j ON j.id = t.job_id
                   JOIN frames f ON f.job_id = t.job_id AND f.frame = t.frame
                 WHERE t.state = 'queued' AND j.state IN ('queued', 'running')
                   AND (j.build IS NULL OR j.build = ?3)
                   AND NOT EXISTS (SELECT 1 FROM json_each(j.requires) r
                                   WHERE r.value NOT IN (SELECT value FROM json_each(?4)))
                   AND (SELECT COUNT(*) FROM failures x WHERE x.job_id = t.job_id AND x.worker = ?1) < ?2
                 ORDER BY j.priority DESC, j.id ASC,
                   EXISTS (SELECT 1 FROM failures x WHERE x.task_id = t.id AND x.worker = ?1) ASC,
                   t.rank ASC
                 LIMIT 1",
                params![
                    worker.name,
                    WORKER_FAILURE_LIMIT,
                    worker.build,
                    super::tags_json(worker.tags)
                ],
                |r| {
                    Ok(Lease {
                        task: r.get(0)?,
                        job: r.get(1)?,
                        frame: r.get(2)?,
                        time: r.get(3)?,
                        rect: [r.get(4)?, r.get(5)?, r.get(6)?, r.get(7)?],
                        epoch: r.get::<_, i64>(8)? + 1,
                    })
                },
            )
            .optional()?;
        if let Some(lease) = next {
            tx.execute(
                "UPDATE tasks SET state = 'leased', epoch = ?2, worker = ?3, lease_expires = ?4,
                    leased_at = ?5, leased_epoch = ?2
                 WHERE id = ?1",
                params![lease.task, lease.epoch, worker.name, now + seconds, now],
            )?;
            attempts::open(
                &tx,
                (lease.task, lease.epoch),
                (lease.job, lease.frame),
                worker.name,
                now,
            )?;
            tx.execute(
                "UPDATE jobs SET state = CASE state WHEN 'queued' THEN 'running' ELSE state END,
                    build = COALESCE(build, ?2), started = COALESCE(started, ?3)
                 WHERE id = ?1",
                params![lease.job, worker.build, now],
            )?;
        }
        tx.commit()?;
        Ok(next.map_or(Leased::Nothing, Leased::Task))
    }

    /// Checks that `epoch` is the task's live lease (and its job still
    /// runnable); returns its job.
    pub(super) fn live(
        tx: &rusqlite::Transaction<'_>,
        task: i64,
        epoch: i64,
    ) -> Result<i64, StoreError> {
        tx.query_row(
            "SELECT t.job_id FROM tasks t JOIN jobs j ON j.id = t.job_id
             WHERE t.id = ?1 AND t.epoch = ?2 AND t.state = 'leased'
               AND j.state IN ('queued', 'running', 'paused')",
            params![task, epoch],
            |r| r.get(0),
        )
        .optional()?
        .ok_or(StoreError::Stale { task, epoch })
    }

    /// Extends a live lease to `now + seconds`; whether its worker is
    /// asked to drain.
    pub fn heartbeat(
        &mut self,
        task: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<bool, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        Self::live(&tx, task, epoch)?;
        tx.execute(
            "UPDATE tasks SET lease_expires = ?2 WHERE id = ?1",
            params![task, now + seconds],
        )?;
        let drain = tx
            .query_row(
                "SELECT w.drain_requested IS NOT NULL FROM tasks t JOIN workers w ON w.name = t.worker
                 WHERE t.id = ?1",
                params![task],
                |r| r.get(0),
            )
            .optional()?
            .unwrap_or(false);
        tx.commit()?;
        Ok(drain)
    }

    /// Gives a live lease back without counting a failure.
    pub fn release(&mut self, task: i64, epoch: i64, now: f64) -> Result<(), StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        Self::live(&tx, task, epoch)?;
        attempts::close(&tx, (task, epoch), "released", now, (None, None))?;
        tx.execute(
            "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL WHERE id = ?1",
            params![task],
        )?;
        tx.commit()?;
        Ok(())
    }

    /// Records a failed attempt; the task is queued again, or after
    /// `max_attempts` it fails and so does its job, with `message`.
    pub fn fail(
        &mut self,
        task: i64,
        epoch: i64,
        worker: &str,
        (message, log): (&str, Option<&str>),
        now: f64,
    ) -> Result<(), StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let job = Self::live(&tx, task, epoch)?;
        attempts::close(&tx, (task, epoch), "failed", now, (Some(message), log))?;
        tx.execute(
            "INSERT INTO failures (task_id, job_id, worker) VALUES (?1, ?2, ?3)",
            params![task, job, worker],
        )?;
        tx.execute(
            "UPDATE workers SET failures = failures + 1 WHERE name = ?1",
            params![worker],
        )?;
        let (attempts, max, frame): (i64, i64, u32) = tx.query_row(
            "SELECT t.attempts + 1, j.max_attempts, t.frame FROM tasks t JOIN jobs j ON j.id = t.job_id WHERE t.id = ?1",
            params![task],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )?;
        let state = if attempts >= max {
            TaskState::Failed
        } else {
            TaskState::Queued
        };
        tx.execute(
            "UPDATE tasks SET state = ?2, attempts = ?3, last_error = ?4, worker = NULL, lease_expires = NULL WHERE id = ?1",
            params![task, state.as_str(), attempts, message],
        )?;
        if state == TaskState::Failed {
            tx.execute(
                "UPDATE jobs SET state = 'failed', error = ?2 WHERE id = ?1",
                params![
                    job,
                    format!("frame {frame} failed {attempts} times: {message}")
                ],
            )?;
            super::dashboard::ended(&tx, job, now)?;
            super::deliveries::enqueue(&tx, job)?;
        }
        tx.commit()?;
        Ok(())
    }
}
