//! Leases: handing a task to a worker for a limited time, extending it,
//! giving it back, and recording a failed attempt.

use rusqlite::{OptionalExtension, TransactionBehavior, params};

use super::{SqliteQueue, attempts, checks};
use crate::store::{
    Lease, LeaseHolder, Leased, StoreError, TaskState, WORKER_FAILURE_LIMIT, WorkerId,
};

/// The job `?1` leases from next: runnable, of its build or none yet, with
/// every tag it requires among `?4`'s, failed by `?1` fewer than `?2`
/// times, with a queued task; the highest priority first, the oldest among
/// equals. A walk of `jobs_by_state` and an index probe a job, so its cost
/// follows the runnable jobs, not the tasks stored.
const NEXT_JOB: &str = "SELECT j.id FROM jobs j
     WHERE j.state IN ('queued', 'running')
       AND (j.build IS NULL OR j.build = ?3)
       AND NOT EXISTS (SELECT 1 FROM json_each(j.requires) r
                       WHERE r.value NOT IN (SELECT value FROM json_each(?4)))
       AND (SELECT COUNT(*) FROM failures x WHERE x.job_id = j.id AND x.worker = ?1) < ?2
       AND EXISTS (SELECT 1 FROM tasks c WHERE c.state = 'queued' AND c.job_id = j.id)
     ORDER BY j.priority DESC, j.id ASC
     LIMIT 1";

/// The first queued task of job `?1` in preview rank that worker `?2` has
/// not failed: `tasks_by_state` walked in rank order, stopping at the
/// first (no sort of the job's queue).
const FIRST_FRESH_TASK: &str = "SELECT t.id, t.frame, t.x, t.y, t.w, t.h, t.epoch FROM tasks t
     WHERE t.state = 'queued' AND t.job_id = ?1
       AND NOT EXISTS (SELECT 1 FROM failures x
                       WHERE x.job_id = ?1 AND x.worker = ?2 AND x.task_id = t.id)
     ORDER BY t.rank LIMIT 1";

/// The first queued task of job `?1` in preview rank, failed or not.
const FIRST_TASK: &str = "SELECT t.id, t.frame, t.x, t.y, t.w, t.h, t.epoch FROM tasks t
     WHERE t.state = 'queued' AND t.job_id = ?1
     ORDER BY t.rank LIMIT 1";

/// The task `worker` leases next, if any (see [`SqliteQueue::lease`]): the
/// best job's first task in rank that the worker has not failed, else its
/// first. Two or three index walks whatever the length of the queue (one
/// query ordering every queued task took 94 ms a lease on a 510-frame job
/// of 64 tiles a frame).
fn pick(tx: &rusqlite::Transaction<'_>, worker: WorkerId<'_>) -> Result<Option<Lease>, StoreError> {
    let job: Option<i64> = tx
        .query_row(
            NEXT_JOB,
            params![
                worker.name,
                WORKER_FAILURE_LIMIT,
                worker.build,
                super::tags_json(worker.tags)
            ],
            |r| r.get(0),
        )
        .optional()?;
    let Some(job) = job else {
        return Ok(None);
    };
    let task = |r: &rusqlite::Row<'_>| -> rusqlite::Result<(i64, u32, [u32; 4], i64)> {
        Ok((
            r.get(0)?,
            r.get(1)?,
            [r.get(2)?, r.get(3)?, r.get(4)?, r.get(5)?],
            r.get(6)?,
        ))
    };
    let found = match tx
        .query_row(FIRST_FRESH_TASK, params![job, worker.name], task)
        .optional()?
    {
        Some(found) => Some(found),
        None => tx.query_row(FIRST_TASK, params![job], task).optional()?,
    };
    let Some((id, frame, rect, epoch)) = found else {
        return Ok(None);
    };
    let time = tx.query_row(
        "SELECT time FROM frames WHERE job_id = ?1 AND frame = ?2",
        params![job, frame],
        |r| r.get(0),
    )?;
    Ok(Some(Lease {
        task: id,
        job,
        frame,
        time,
        rect,
        epoch: epoch + 1,
        secret: crate::store::model::lease_secret(),
    }))
}

impl SqliteQueue {
    /// The task's last lease: epoch, worker (the last one named), secret.
    pub fn lease_holder(&self, task: i64) -> Result<Option<LeaseHolder>, StoreError> {
        Ok(self
            .db
            .prepare_cached(
                "SELECT t.epoch, COALESCE(t.worker, a.worker, ''), t.lease_secret FROM tasks t
                 LEFT JOIN attempts a ON a.task_id = t.id AND a.epoch = t.epoch
                 WHERE t.id = ?1",
            )?
            .query_row(params![task], |r| {
                Ok(LeaseHolder {
                    epoch: r.get(0)?,
                    worker: r.get(1)?,
                    secret: r.get(2)?,
                })
            })
            .optional()?)
    }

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
        checks::expire(&tx, now)?;
        if checks::quarantined(&tx, worker.name)? {
            tx.commit()?;
            return Ok(Leased::Quarantined);
        }
        if let Some(check) = checks::lease(&tx, worker, now, seconds)? {
            tx.commit()?;
            return Ok(Leased::Check(check));
        }
        let next = pick(&tx, worker)?;
        if let Some(lease) = &next {
            tx.execute(
                "UPDATE tasks SET state = 'leased', epoch = ?2, worker = ?3, lease_expires = ?4,
                    leased_at = ?5, leased_epoch = ?2, lease_secret = ?6
                 WHERE id = ?1",
                params![
                    lease.task,
                    lease.epoch,
                    worker.name,
                    now + seconds,
                    now,
                    lease.secret
                ],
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The query plan's lines for `sql`, bound to placeholder values.
    fn plan(queue: &SqliteQueue, sql: &str, args: &[&dyn rusqlite::ToSql]) -> Vec<String> {
        let mut statement = queue
            .db
            .prepare(&format!("EXPLAIN QUERY PLAN {sql}"))
            .expect("plan");
        statement
            .query_map(args, |r| r.get::<_, String>(3))
            .expect("rows")
            .map(|r| r.expect("row"))
            .collect()
    }

    #[test]
    fn picking_a_task_walks_the_index_and_sorts_nothing() {
        // A lease's cost must not grow with the queue: the task queries
        // walk `tasks_by_state` in rank order and stop at the first row;
        // a sort ("TEMP B-TREE") would read every queued task of the job.
        let queue = SqliteQueue::in_memory().expect("store");
        let (job, worker): (&dyn rusqlite::ToSql, &dyn rusqlite::ToSql) = (&1i64, &"w");
        for (sql, args) in [
            (FIRST_FRESH_TASK, vec![job, worker]),
            (FIRST_TASK, vec![job]),
        ] {
            let text = plan(&queue, sql, &args).join("\n");
            assert!(
                text.contains("tasks_by_state (state=? AND job_id=?)"),
                "{text}"
            );
            assert!(!text.contains("TEMP B-TREE"), "{text}");
        }
        let args: [&dyn rusqlite::ToSql; 4] = [&"w", &3i64, &"build", &"[]"];
        let text = plan(&queue, NEXT_JOB, &args).join("\n");
        assert!(text.contains("jobs_by_state"), "{text}");
        assert!(
            !text.contains("SCAN c") && !text.contains("SCAN t"),
            "{text}"
        );
    }
}
