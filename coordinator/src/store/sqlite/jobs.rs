//! Jobs: creating one with its frames and tasks, reading its state, and
//! the user's changes (priority, cancel, retry, delete).

use dusk_renderer::ErrorSums;
use rusqlite::{OptionalExtension, TransactionBehavior, params};

use super::{SqliteQueue, attempts};
use crate::order::preview_order;
use crate::store::{
    FrameRecord, JobRecord, NewJob, PendingFrame, StoreError, TaskCounts, TileSplit, Written,
};

/// A job's task counts and frames (total, written) from the columns of
/// [`JOB_SUMMARY`] that start at `first`.
fn counts_from_row(
    r: &rusqlite::Row<'_>,
    first: usize,
) -> rusqlite::Result<(TaskCounts, i64, i64)> {
    let tasks = TaskCounts {
        queued: r.get(first)?,
        leased: r.get(first + 1)?,
        done: r.get(first + 2)?,
        failed: r.get(first + 3)?,
        cancelled: r.get(first + 4)?,
    };
    Ok((tasks, r.get(first + 5)?, r.get(first + 6)?))
}

/// A frame's columns, and whether any of its tasks failed. That test walks
/// the job's failed tasks (`tasks_by_state`, usually none), not the
/// frame's tiles: left to itself SQLite picks `tasks_by_frame` and reads
/// every tile of every frame (14 ms for a 510-frame job of 64 tiles a
/// frame, against 2 ms).
pub(super) const FRAME_COLUMNS: &str = "frame, time, tiles_total, tiles_done, written, wall_seconds, cpu_seconds, variance, pixels, passes,
    generation, written_generation,
    EXISTS (SELECT 1 FROM tasks t INDEXED BY tasks_by_state
            WHERE t.state = 'failed' AND t.job_id = frames.job_id AND t.frame = frames.frame)";

/// A job's record (`?1` the job): its row and its counts' row (schema
/// 12, kept by triggers), each by its primary key, whatever the job's
/// size. The counts' row is left-joined: a job has one from its insert
/// on, but a missing one would read as zeros, not as no job.
const JOB_SUMMARY: &str =
    "SELECT id, name, priority, state, error, created, width, height, tile, build,
        requires, notify, submitted_by, started, ended,
        IFNULL(c.queued, 0), IFNULL(c.leased, 0), IFNULL(c.done, 0), IFNULL(c.failed, 0),
        IFNULL(c.cancelled, 0), IFNULL(c.frames, 0), IFNULL(c.frames_written, 0)
     FROM jobs LEFT JOIN job_counts c ON c.job_id = jobs.id WHERE id = ?1";

pub(super) fn frame_from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<FrameRecord> {
    let variance: String = r.get(7)?;
    Ok(FrameRecord {
        frame: r.get(0)?,
        time: r.get(1)?,
        tiles_total: r.get(2)?,
        tiles_done: r.get(3)?,
        written: r.get(4)?,
        wall_seconds: r.get(5)?,
        cpu_seconds: r.get(6)?,
        error: ErrorSums {
            variance: variance.parse().unwrap_or(0),
            pixels: r.get(8)?,
            passes: r.get(9)?,
        },
        generation: r.get(10)?,
        written_generation: r.get(11)?,
        failed: r.get(12)?,
    })
}

/// Ends job `?1` once no frame is left that can still be done: `done`
/// when every frame is written, else (frames requeued in a failed or
/// cancelled job are done, the rest still cannot be) `failed` if a task
/// failed, or `cancelled`.
const END_JOB: &str = "UPDATE jobs SET
        state = CASE WHEN NOT EXISTS (SELECT 1 FROM frames WHERE job_id = ?1 AND written = 0) THEN 'done'
            WHEN EXISTS (SELECT 1 FROM tasks WHERE job_id = ?1 AND state = 'failed') THEN 'failed'
            ELSE 'cancelled' END,
        error = CASE WHEN NOT EXISTS (SELECT 1 FROM frames WHERE job_id = ?1 AND written = 0) THEN NULL
            ELSE error END
    WHERE id = ?1 AND state IN ('queued', 'running', 'paused')
      AND NOT EXISTS (SELECT 1 FROM tasks WHERE job_id = ?1 AND state IN ('queued', 'leased'))
      AND NOT EXISTS (SELECT 1 FROM frames f WHERE f.job_id = ?1 AND f.written = 0
            AND NOT EXISTS (SELECT 1 FROM tasks t WHERE t.job_id = f.job_id AND t.frame = f.frame
                            AND t.state IN ('failed', 'cancelled')))";

impl SqliteQueue {
    /// Queues a job's frames and tasks, preview-first. Returns the job id
    /// and whether it is new: a job with the same client token is returned
    /// instead of creating a second.
    pub fn create_job(&mut self, job: &NewJob) -> Result<(i64, bool), StoreError> {
        if job.frames.is_empty() {
            return Err(StoreError::EmptyJob(job.name.clone()));
        }
        let tiles = job.split.tiles(job.width, job.height);
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        if let Some(token) = &job.client_token {
            let existing: Option<i64> = tx
                .query_row(
                    "SELECT id FROM jobs WHERE client_token = ?1",
                    params![token],
                    |r| r.get(0),
                )
                .optional()?;
            if let Some(id) = existing {
                return Ok((id, false));
            }
        }
        tx.execute(
            "INSERT INTO jobs (name, priority, state, max_attempts, created, scene, width, height, tile, client_token, requires, notify, submitted_by, overrides)
             VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)",
            params![
                job.name,
                job.priority,
                job.max_attempts.max(1),
                job.created,
                job.scene,
                job.width,
                job.height,
                job.split.to_column(),
                job.client_token,
                super::tags_json(&job.requires),
                job.notify,
                job.submitted_by,
                job.overrides
            ],
        )?;
        let id = tx.last_insert_rowid();
        {
            let mut frame = tx.prepare(
                "INSERT INTO frames (job_id, frame, time, tiles_total) VALUES (?1, ?2, ?3, ?4)",
            )?;
            for (number, time) in &job.frames {
                frame.execute(params![id, number, time, tiles.len()])?;
            }
            let mut insert = tx.prepare(
                "INSERT INTO tasks (job_id, frame, x, y, w, h, rank, state) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, 'queued')",
            )?;
            let numbers: Vec<u32> = job.frames.iter().map(|(f, _)| *f).collect();
            let mut rank = 0i64;
            for number in preview_order(&numbers) {
                for [x, y, w, h] in &tiles {
                    insert.execute(params![id, number, x, y, w, h, rank])?;
                    rank += 1;
                }
            }
        }
        tx.commit()?;
        Ok((id, true))
    }

    /// A job's record.
    pub fn job(&self, job: i64) -> Result<JobRecord, StoreError> {
        self.db
            .prepare_cached(JOB_SUMMARY)?
            .query_row(params![job], |r| {
                let (tasks, frames_total, frames_done) = counts_from_row(r, 15)?;
                Ok(JobRecord {
                    id: r.get(0)?,
                    name: r.get(1)?,
                    priority: r.get(2)?,
                    state: r.get(3)?,
                    error: r.get(4)?,
                    created: r.get(5)?,
                    width: r.get(6)?,
                    height: r.get(7)?,
                    split: TileSplit::from_column(r.get(8)?),
                    build: r.get(9)?,
                    tasks,
                    frames_total,
                    frames_done,
                    requires: super::tags_of(&r.get::<_, String>(10)?),
                    notify: r.get(11)?,
                    submitted_by: r.get(12)?,
                    started: r.get(13)?,
                    ended: r.get(14)?,
                })
            })
            .optional()?
            .ok_or(StoreError::NoSuchJob(job))
    }

    /// Up to `limit` of a job's frames in frame order, after `after`.
    pub fn frames(
        &self,
        job: i64,
        after: Option<u32>,
        limit: usize,
    ) -> Result<Vec<FrameRecord>, StoreError> {
        let mut q = self.db.prepare_cached(&format!(
            "SELECT {} FROM frames WHERE job_id = ?1 AND frame > ?2 ORDER BY frame LIMIT ?3",
            FRAME_COLUMNS
        ))?;
        let after = after.map_or(-1, i64::from);
        let limit = i64::try_from(limit).unwrap_or(i64::MAX);
        let rows = q.query_map(params![job, after, limit], frame_from_row)?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// One frame of a job, if the job has it.
    pub fn frame(&self, job: i64, frame: u32) -> Result<Option<FrameRecord>, StoreError> {
        Ok(self
            .db
            .query_row(
                &format!(
                    "SELECT {} FROM frames WHERE job_id = ?1 AND frame = ?2",
                    FRAME_COLUMNS
                ),
                params![job, frame],
                frame_from_row,
            )
            .optional()?)
    }

    /// The effective scene JSON of a job.
    pub fn scene(&self, job: i64) -> Result<String, StoreError> {
        self.db
            .query_row("SELECT scene FROM jobs WHERE id = ?1", params![job], |r| {
                r.get(0)
            })
            .optional()?
            .ok_or(StoreError::NoSuchJob(job))
    }

    /// Changes a job's priority and/or name (also while it runs).
    pub fn update(
        &mut self,
        job: i64,
        priority: Option<i64>,
        name: Option<&str>,
    ) -> Result<(), StoreError> {
        let changed = self.db.execute(
            "UPDATE jobs SET priority = COALESCE(?2, priority), name = COALESCE(?3, name) WHERE id = ?1",
            params![job, priority, name],
        )?;
        match changed {
            0 => Err(StoreError::NoSuchJob(job)),
            _ => Ok(()),
        }
    }

    /// Cancels a job: its queued and leased tasks become `cancelled`,
    /// never handed out or accepted again (leases are fenced by bumping
    /// their epoch).
    pub fn cancel(&mut self, job: i64) -> Result<(), StoreError> {
        let tx = self.change_state(
            job,
            &["queued", "running", "paused"],
            "'cancelled'",
            "only a queued, running or paused job can be cancelled",
        )?;
        let now = crate::state::now();
        attempts::close_cancelled(&tx, job, now)?;
        super::dashboard::ended(&tx, job, now)?;
        tx.execute(
            "UPDATE tasks SET state = 'cancelled', worker = NULL, lease_expires = NULL,
                epoch = CASE WHEN state = 'leased' THEN epoch + 1 ELSE epoch END
             WHERE job_id = ?1 AND state IN ('queued', 'leased')",
            params![job],
        )?;
        super::deliveries::enqueue(&tx, job)?;
        tx.commit()?;
        Ok(())
    }

    /// Pauses a queued or running job: nothing more is leased from it,
    /// and its leased tasks finish.
    pub fn pause(&mut self, job: i64) -> Result<(), StoreError> {
        self.change_state(
            job,
            &["queued", "running"],
            "'paused'",
            "only a queued or running job can be paused",
        )?
        .commit()?;
        Ok(())
    }

    /// Resumes a paused job (`running`, or `queued` if no worker had
    /// started it); how many of its tasks are queued.
    pub fn resume(&mut self, job: i64) -> Result<usize, StoreError> {
        let tx = self.change_state(
            job,
            &["paused"],
            "CASE WHEN build IS NULL THEN 'queued' ELSE 'running' END",
            "only a paused job can be resumed",
        )?;
        let queued: i64 = tx.query_row(
            "SELECT IFNULL(SUM(queued), 0) FROM job_counts WHERE job_id = ?1",
            params![job],
            |r| r.get(0),
        )?;
        tx.commit()?;
        Ok(usize::try_from(queued).unwrap_or(0))
    }

    /// Sets job `job`'s state to the SQL expression `to` if it is one of
    /// `from`, in a write transaction (so nothing changes it between the
    /// check and the change) that it returns uncommitted; `WrongState`
    /// with `why` otherwise.
    fn change_state(
        &mut self,
        job: i64,
        from: &[&str],
        to: &str,
        why: &'static str,
    ) -> Result<rusqlite::Transaction<'_>, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let state: String = tx
            .query_row("SELECT state FROM jobs WHERE id = ?1", params![job], |r| {
                r.get(0)
            })
            .optional()?
            .ok_or(StoreError::NoSuchJob(job))?;
        if !from.contains(&state.as_str()) {
            return Err(StoreError::WrongState { job, state, why });
        }
        tx.execute(
            &format!("UPDATE jobs SET state = {to} WHERE id = ?1"),
            params![job],
        )?;
        Ok(tx)
    }

    /// Queues a failed or cancelled job's unfinished tasks again, with
    /// fresh attempt counts and no worker exclusions. Finished tiles stay.
    /// Returns how many tasks it queued.
    pub fn retry(&mut self, job: i64) -> Result<usize, StoreError> {
        let state = self.job_state(job)?;
        if state != "failed" && state != "cancelled" {
            return Err(StoreError::WrongState {
                job,
                state,
                why: "only a failed or cancelled job can be retried",
            });
        }
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let queued = tx.execute(
            "UPDATE tasks SET state = 'queued', attempts = 0, last_error = NULL, worker = NULL,
                lease_expires = NULL, epoch = epoch + 1
             WHERE job_id = ?1 AND state != 'done'",
            params![job],
        )?;
        tx.execute("DELETE FROM failures WHERE job_id = ?1", params![job])?;
        tx.execute(
            "UPDATE jobs SET state = 'running', error = NULL, ended = NULL WHERE id = ?1",
            params![job],
        )?;
        tx.commit()?;
        Ok(queued)
    }

    /// Deletes a job with its frames and tasks.
    /// Jobs that ended before `before`, the longest ended first.
    pub fn jobs_ended_before(&self, before: f64, limit: usize) -> Result<Vec<i64>, StoreError> {
        let mut q = self.db.prepare_cached(
            "SELECT id FROM jobs WHERE state IN ('done', 'failed', 'cancelled')
               AND ended IS NOT NULL AND ended < ?1 ORDER BY ended LIMIT ?2",
        )?;
        let limit = i64::try_from(limit).unwrap_or(i64::MAX);
        let rows = q.query_map(params![before, limit], |r| r.get(0))?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    pub fn delete(&mut self, job: i64) -> Result<(), StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        tx.execute("DELETE FROM failures WHERE job_id = ?1", params![job])?;
        let n = tx.execute("DELETE FROM jobs WHERE id = ?1", params![job])?;
        tx.commit()?;
        match n {
            0 => Err(StoreError::NoSuchJob(job)),
            _ => Ok(()),
        }
    }

    /// Claims for `replica` the frames whose tiles are all in, whose image
    /// is not stored, and whose assembly claim has lapsed.
    pub fn claim_pending_frames(
        &mut self,
        replica: &str,
        now: f64,
    ) -> Result<Vec<PendingFrame>, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let pending: Vec<PendingFrame> = {
            let mut q = tx.prepare(
                "SELECT f.job_id, f.frame, j.width, j.height, f.generation
                 FROM frames f JOIN jobs j ON j.id = f.job_id
                 WHERE f.written = 0 AND f.tiles_done = f.tiles_total
                   AND (f.assembly_expires IS NULL OR f.assembly_expires < ?1)
                 ORDER BY f.job_id, f.frame",
            )?;
            let rows = q.query_map(params![now], |r| {
                Ok(PendingFrame {
                    job: r.get(0)?,
                    frame: r.get(1)?,
                    size: (r.get(2)?, r.get(3)?),
                    generation: r.get(4)?,
                })
            })?;
            rows.collect::<Result<_, _>>()?
        };
        for p in &pending {
            tx.execute(
                "UPDATE frames SET assembly_replica = ?3, assembly_expires = ?4
                 WHERE job_id = ?1 AND frame = ?2",
                params![
                    p.job,
                    p.frame,
                    replica,
                    now + crate::store::ASSEMBLY_CLAIM_SECONDS
                ],
            )?;
        }
        tx.commit()?;
        Ok(pending)
    }

    /// Records that generation `generation` of a frame's image is stored
    /// (a generation a requeue has since replaced changes nothing); the
    /// job ends when no frame is left that can still be done.
    pub fn mark_written(
        &mut self,
        job: i64,
        frame: u32,
        generation: i64,
    ) -> Result<Written, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        // The wall clock's time, as a delivery's: this method takes none.
        let now = crate::state::now();
        let marked = tx.execute(
            "UPDATE frames SET written = 1, written_generation = ?3, assembly_expires = NULL,
                written_at = ?4, suspect = 0
             WHERE job_id = ?1 AND frame = ?2 AND generation = ?3",
            params![job, frame, generation, now],
        )? > 0;
        let job_ended = marked && tx.execute(END_JOB, params![job])? > 0;
        if job_ended {
            super::dashboard::ended(&tx, job, now)?;
            super::deliveries::enqueue(&tx, job)?;
        }
        tx.commit()?;
        Ok(Written { marked, job_ended })
    }

    /// Renders frames of a job again, in any state: each frame's tasks are
    /// queued afresh (live leases fenced, failures forgotten) under a new
    /// generation, and the job runs again (a paused job stays paused).
    /// Frames the job lacks are refused, naming the first.
    pub fn requeue(&mut self, job: i64, frames: &[u32], now: f64) -> Result<usize, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let state: String = tx
            .query_row("SELECT state FROM jobs WHERE id = ?1", params![job], |r| {
                r.get(0)
            })
            .optional()?
            .ok_or(StoreError::NoSuchJob(job))?;
        let mut queued = 0;
        for &frame in frames {
            queued += requeue_frame(&tx, job, frame, now)?;
        }
        if state != "paused" {
            run_again(&tx, job)?;
        }
        tx.commit()?;
        Ok(queued)
    }
}

/// Starts generation N+1 of a frame inside `tx`: its tasks queued afresh
/// (live leases fenced, failures and attempt counts forgotten, open
/// attempts closed as `cancelled`); how many tasks were queued.
/// [`StoreError::NoSuchFrame`] if the job lacks it.
pub(super) fn requeue_frame(
    tx: &rusqlite::Transaction<'_>,
    job: i64,
    frame: u32,
    now: f64,
) -> Result<usize, StoreError> {
    let found = tx.execute(
        "UPDATE frames SET generation = generation + 1, tiles_done = 0, wall_seconds = 0,
            cpu_seconds = 0, variance = '0', pixels = 0, passes = 0, written = 0,
            assembly_replica = NULL, assembly_expires = NULL, written_at = NULL
         WHERE job_id = ?1 AND frame = ?2",
        params![job, frame],
    )?;
    if found == 0 {
        return Err(StoreError::NoSuchFrame { job, frame });
    }
    tx.execute(
        "UPDATE attempts SET outcome = 'cancelled', ended = ?3, message = 'the frame was requeued'
         WHERE job_id = ?1 AND frame = ?2 AND outcome IS NULL",
        params![job, frame, now],
    )?;
    tx.execute(
        "DELETE FROM failures WHERE task_id IN (SELECT id FROM tasks WHERE job_id = ?1 AND frame = ?2)",
        params![job, frame],
    )?;
    Ok(tx.execute(
        "UPDATE tasks SET state = 'queued', attempts = 0, last_error = NULL, worker = NULL,
            lease_expires = NULL, epoch = epoch + 1
         WHERE job_id = ?1 AND frame = ?2",
        params![job, frame],
    )?)
}

/// Makes a job with requeued frames runnable again inside `tx` (`running`
/// if a worker had started it, else `queued`); the caller leaves a paused
/// job paused.
pub(super) fn run_again(tx: &rusqlite::Transaction<'_>, job: i64) -> Result<(), StoreError> {
    tx.execute(
        "UPDATE jobs SET state = CASE WHEN build IS NULL THEN 'queued' ELSE 'running' END,
            ended = NULL
         WHERE id = ?1",
        params![job],
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The query plan of `sql` with `?1` = 1, one line a step.
    fn plan(queue: &SqliteQueue, sql: &str) -> String {
        let mut plan = queue
            .db
            .prepare(&format!("EXPLAIN QUERY PLAN {sql}"))
            .expect("plan");
        let text: Vec<String> = plan
            .query_map(params![1i64], |r| r.get::<_, String>(3))
            .expect("rows")
            .map(|r| r.expect("row"))
            .collect();
        text.join("\n")
    }

    #[test]
    fn a_jobs_status_reads_indexes_in_ranges_and_sorts_nothing() {
        // GET /v1/jobs/{id}, polled by every waiting client: its counts
        // and its frames' failed flags must not read every tile.
        let queue = SqliteQueue::in_memory().expect("store");
        let frames = plan(
            &queue,
            &format!("SELECT {FRAME_COLUMNS} FROM frames WHERE job_id = ?1 ORDER BY frame"),
        );
        assert!(
            frames.contains("tasks_by_state (state=? AND job_id=?)"),
            "{frames}"
        );
        assert!(
            !frames.contains("tasks_by_frame") && !frames.contains("TEMP B-TREE"),
            "{frames}"
        );
        // The summary reads two rows by their keys, no task or frame.
        let summary = plan(&queue, JOB_SUMMARY);
        assert!(
            summary.contains("SEARCH jobs USING INTEGER PRIMARY KEY")
                && summary.contains("SEARCH c USING INTEGER PRIMARY KEY"),
            "{summary}"
        );
        assert!(
            !summary.contains("tasks") && !summary.contains("frames"),
            "{summary}"
        );
    }
}
