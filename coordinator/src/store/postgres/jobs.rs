//! Jobs on PostgreSQL: creating one with its frames and tasks (array
//! inserts, so a million-task job is a few statements), reading, and the
//! user's changes.

use dusk_renderer::ErrorSums;
use tokio_postgres::Row;

use super::attempts::CLOSE_CANCELLED;
use super::{PostgresStore, announce, transaction, u32_of};
use crate::order::preview_order;
use crate::store::{FrameRecord, JobRecord, NewJob, StoreError, TaskCounts, TileSplit, Written};

/// Rows a single insert statement carries.
const CHUNK: usize = 20_000;

/// A job's columns, its counts last: the sums of its 9 `job_counts`
/// rows (schema 13, kept by triggers), read by primary key whatever the
/// job's size, as one array (tasks queued, leased, done, failed,
/// cancelled; frames, frames written).
pub(super) const JOB_COLUMNS: &str =
    "id, name, priority, state, error, created, width, height, tile, build, requires, notify,
    submitted_by, started, ended,
    (SELECT ARRAY[SUM(queued), SUM(leased), SUM(done), SUM(failed), SUM(cancelled), SUM(frames),
        SUM(frames_written)]::BIGINT[] FROM job_counts WHERE job_id = jobs.id)";

pub(super) fn job_from_row(r: &Row) -> JobRecord {
    // A job without counts' rows (it has 8 from its insert on) reads as
    // zeros, not as no job.
    let counts: Vec<Option<i64>> = r.get(15);
    let n = |i: usize| counts.get(i).copied().flatten().unwrap_or(0);
    JobRecord {
        id: r.get(0),
        name: r.get(1),
        priority: r.get(2),
        state: r.get(3),
        error: r.get(4),
        created: r.get(5),
        width: u32_of(r.get(6)),
        height: u32_of(r.get(7)),
        split: TileSplit::from_column(u32_of(r.get(8))),
        build: r.get(9),
        tasks: TaskCounts {
            queued: n(0),
            leased: n(1),
            done: n(2),
            failed: n(3),
            cancelled: n(4),
        },
        frames_total: n(5),
        frames_done: n(6),
        requires: r.get(10),
        notify: r.get(11),
        submitted_by: r.get(12),
        started: r.get(13),
        ended: r.get(14),
    }
}

pub(super) const FRAME_COLUMNS: &str = "frame, time, tiles_total, tiles_done, written, wall_seconds, cpu_seconds, variance, pixels, passes,
    generation, written_generation,
    EXISTS (SELECT 1 FROM tasks t WHERE t.job_id = frames.job_id AND t.frame = frames.frame AND t.state = 'failed')";

pub(super) fn frame_from_row(r: &Row) -> FrameRecord {
    let variance: String = r.get(7);
    FrameRecord {
        frame: u32_of(r.get(0)),
        time: r.get(1),
        tiles_total: u32_of(r.get(2)),
        tiles_done: u32_of(r.get(3)),
        written: r.get(4),
        wall_seconds: r.get(5),
        cpu_seconds: r.get(6),
        error: ErrorSums {
            variance: variance.parse().unwrap_or(0),
            pixels: u64::try_from(r.get::<_, i64>(8)).unwrap_or(0),
            passes: u32_of(r.get(9)),
        },
        generation: r.get(10),
        written_generation: r.get(11),
        failed: r.get(12),
    }
}

/// A cancelled job's unfinished tasks (`$1`) become `cancelled`, out of
/// the lease query's path; leased ones are fenced by a new epoch.
const CANCEL_TASKS: &str =
    "UPDATE tasks SET state = 'cancelled', worker = NULL, lease_expires = NULL,
        epoch = CASE WHEN state = 'leased' THEN epoch + 1 ELSE epoch END
     WHERE job_id = $1 AND state IN ('queued', 'leased')";

/// A paused job `$1` runs again: `running` if a worker started it (its
/// build is pinned), else `queued`.
pub(super) const RESUME: &str =
    "UPDATE jobs SET state = CASE WHEN build IS NULL THEN 'queued' ELSE 'running' END,
    ended = NULL WHERE id = $1";

/// Ends job `$1` once no frame is left that can still be done: `done`
/// when every frame is written, else (frames requeued in a failed or
/// cancelled job are done, the rest still cannot be) `failed` if a task
/// failed, or `cancelled`.
const END_JOB: &str = "UPDATE jobs SET
        state = CASE WHEN NOT EXISTS (SELECT 1 FROM frames WHERE job_id = $1 AND NOT written) THEN 'done'
            WHEN EXISTS (SELECT 1 FROM tasks WHERE job_id = $1 AND state = 'failed') THEN 'failed'
            ELSE 'cancelled' END,
        error = CASE WHEN NOT EXISTS (SELECT 1 FROM frames WHERE job_id = $1 AND NOT written) THEN NULL
            ELSE error END
    WHERE id = $1 AND state IN ('queued', 'running', 'paused')
      AND NOT EXISTS (SELECT 1 FROM tasks WHERE job_id = $1 AND state IN ('queued', 'leased'))
      AND NOT EXISTS (SELECT 1 FROM frames f WHERE f.job_id = $1 AND NOT f.written
            AND NOT EXISTS (SELECT 1 FROM tasks t WHERE t.job_id = f.job_id AND t.frame = f.frame
                            AND t.state IN ('failed', 'cancelled')))";

impl PostgresStore {
    pub(super) async fn create_job(&self, job: &NewJob) -> Result<(i64, bool), StoreError> {
        if job.frames.is_empty() {
            return Err(StoreError::EmptyJob(job.name.clone()));
        }
        let tiles = job.split.tiles(job.width, job.height);
        let numbers: Vec<u32> = job.frames.iter().map(|(f, _)| *f).collect();
        let order = preview_order(&numbers);
        transaction!(self, |tx| {
            if let Some(token) = &job.client_token
                && let Some(row) = tx
                    .query_opt("SELECT id FROM jobs WHERE client_token = $1", &[token])
                    .await?
            {
                return Ok((row.get(0), false));
            }
            let id: i64 = tx
                .query_one(
                    "INSERT INTO jobs (name, priority, state, max_attempts, created, scene, width, height, tile, client_token, requires, notify, submitted_by, overrides)
                     VALUES ($1, $2, 'queued', $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13) RETURNING id",
                    &[
                        &job.name,
                        &job.priority,
                        &job.max_attempts.max(1),
                        &job.created,
                        &job.scene,
                        &i64::from(job.width),
                        &i64::from(job.height),
                        &i64::from(job.split.to_column()),
                        &job.client_token,
                        &job.requires,
                        &job.notify,
                        &job.submitted_by,
                        &job.overrides,
                    ],
                )
                .await?
                .get(0);
            for chunk in job.frames.chunks(CHUNK) {
                let frames: Vec<i64> = chunk.iter().map(|(f, _)| i64::from(*f)).collect();
                let times: Vec<f64> = chunk.iter().map(|(_, t)| *t).collect();
                tx.execute(
                    "INSERT INTO frames (job_id, frame, time, tiles_total)
                     SELECT $1, f, t, $4 FROM UNNEST($2::BIGINT[], $3::FLOAT8[]) AS u(f, t)",
                    &[&id, &frames, &times, &(tiles.len() as i64)],
                )
                .await?;
            }
            let mut rows: Vec<[i64; 6]> = Vec::with_capacity(order.len() * tiles.len());
            for number in &order {
                for [x, y, w, h] in &tiles {
                    let rank = rows.len() as i64;
                    rows.push([
                        i64::from(*number),
                        (*x).into(),
                        (*y).into(),
                        (*w).into(),
                        (*h).into(),
                        rank,
                    ]);
                }
            }
            for chunk in rows.chunks(CHUNK) {
                let column = |i: usize| chunk.iter().map(|r| r[i]).collect::<Vec<i64>>();
                tx.execute(
                    "INSERT INTO tasks (job_id, frame, x, y, w, h, rank, state)
                     SELECT $1, f, x, y, w, h, r, 'queued'
                     FROM UNNEST($2::BIGINT[], $3::BIGINT[], $4::BIGINT[], $5::BIGINT[], $6::BIGINT[], $7::BIGINT[])
                       AS u(f, x, y, w, h, r)",
                    &[&id, &column(0), &column(1), &column(2), &column(3), &column(4), &column(5)],
                )
                .await?;
            }
            announce(&tx, rows.len()).await?;
            (id, true)
        })
    }

    pub(super) async fn job(&self, job: i64) -> Result<JobRecord, StoreError> {
        let client = self.pool.get().await?;
        let row = client
            .query_opt(
                &format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = $1"),
                &[&job],
            )
            .await?
            .ok_or(StoreError::NoSuchJob(job))?;
        Ok(job_from_row(&row))
    }

    pub(super) async fn frames(
        &self,
        job: i64,
        after: Option<u32>,
        limit: usize,
    ) -> Result<Vec<FrameRecord>, StoreError> {
        let client = self.pool.get().await?;
        let after = after.map_or(-1, i64::from);
        let limit = i64::try_from(limit).unwrap_or(i64::MAX);
        let rows = client
            .query(
                &format!(
                    "SELECT {FRAME_COLUMNS} FROM frames WHERE job_id = $1 AND frame > $2
                     ORDER BY frame LIMIT $3"
                ),
                &[&job, &after, &limit],
            )
            .await?;
        Ok(rows.iter().map(frame_from_row).collect())
    }

    pub(super) async fn frame(
        &self,
        job: i64,
        frame: u32,
    ) -> Result<Option<FrameRecord>, StoreError> {
        let client = self.pool.get().await?;
        let row = client
            .query_opt(
                &format!("SELECT {FRAME_COLUMNS} FROM frames WHERE job_id = $1 AND frame = $2"),
                &[&job, &i64::from(frame)],
            )
            .await?;
        Ok(row.as_ref().map(frame_from_row))
    }

    pub(super) async fn scene(&self, job: i64) -> Result<String, StoreError> {
        let client = self.pool.get().await?;
        Ok(client
            .query_opt("SELECT scene FROM jobs WHERE id = $1", &[&job])
            .await?
            .ok_or(StoreError::NoSuchJob(job))?
            .get(0))
    }

    pub(super) async fn update(
        &self,
        job: i64,
        priority: Option<i64>,
        name: Option<&str>,
    ) -> Result<(), StoreError> {
        transaction!(self, |tx| {
            let changed = tx
                .execute(
                    "UPDATE jobs SET priority = COALESCE($2, priority), name = COALESCE($3, name) WHERE id = $1",
                    &[&job, &priority, &name],
                )
                .await?;
            if changed == 0 {
                return Err(StoreError::NoSuchJob(job));
            }
            // A changed priority can make work available to a waiting
            // worker: let one look.
            announce(&tx, 1).await?;
        })
    }

    /// The state of a job, locking its row for the transaction.
    async fn locked_state(
        tx: &deadpool_postgres::Transaction<'_>,
        job: i64,
    ) -> Result<String, StoreError> {
        Ok(tx
            .query_opt("SELECT state FROM jobs WHERE id = $1 FOR UPDATE", &[&job])
            .await?
            .ok_or(StoreError::NoSuchJob(job))?
            .get(0))
    }

    pub(super) async fn cancel(&self, job: i64) -> Result<(), StoreError> {
        transaction!(self, |tx| {
            let state = Self::locked_state(&tx, job).await?;
            if !["queued", "running", "paused"].contains(&state.as_str()) {
                return Err(StoreError::WrongState {
                    job,
                    state,
                    why: "only a queued, running or paused job can be cancelled",
                });
            }
            let now = crate::state::now();
            tx.execute(
                "UPDATE jobs SET state = 'cancelled', ended = $2 WHERE id = $1",
                &[&job, &now],
            )
            .await?;
            tx.execute(CLOSE_CANCELLED, &[&job, &now]).await?;
            tx.execute(CANCEL_TASKS, &[&job]).await?;
            super::deliveries::enqueue(&tx, job).await?;
        })
    }

    pub(super) async fn pause(&self, job: i64) -> Result<(), StoreError> {
        transaction!(self, |tx| {
            let state = Self::locked_state(&tx, job).await?;
            if state != "queued" && state != "running" {
                return Err(StoreError::WrongState {
                    job,
                    state,
                    why: "only a queued or running job can be paused",
                });
            }
            tx.execute("UPDATE jobs SET state = 'paused' WHERE id = $1", &[&job])
                .await?;
        })
    }

    pub(super) async fn resume(&self, job: i64) -> Result<(), StoreError> {
        transaction!(self, |tx| {
            let state = Self::locked_state(&tx, job).await?;
            if state != "paused" {
                return Err(StoreError::WrongState {
                    job,
                    state,
                    why: "only a paused job can be resumed",
                });
            }
            tx.execute(RESUME, &[&job]).await?;
            let queued: i64 = tx
                .query_one(
                    "SELECT COALESCE(SUM(queued), 0)::BIGINT FROM job_counts WHERE job_id = $1",
                    &[&job],
                )
                .await?
                .get(0);
            announce(&tx, usize::try_from(queued).unwrap_or(0)).await?;
        })
    }

    pub(super) async fn retry(&self, job: i64) -> Result<(), StoreError> {
        transaction!(self, |tx| {
            let state = Self::locked_state(&tx, job).await?;
            if state != "failed" && state != "cancelled" {
                return Err(StoreError::WrongState {
                    job,
                    state,
                    why: "only a failed or cancelled job can be retried",
                });
            }
            let queued = tx
                .execute(
                    "UPDATE tasks SET state = 'queued', attempts = 0, last_error = NULL, worker = NULL,
                        lease_expires = NULL, epoch = epoch + 1
                     WHERE job_id = $1 AND state != 'done'",
                    &[&job],
                )
                .await?;
            tx.execute("DELETE FROM failures WHERE job_id = $1", &[&job])
                .await?;
            tx.execute(
                "UPDATE jobs SET state = 'running', error = NULL, ended = NULL WHERE id = $1",
                &[&job],
            )
            .await?;
            announce(&tx, queued as usize).await?;
        })
    }

    pub(super) async fn jobs_ended_before(
        &self,
        before: f64,
        limit: usize,
    ) -> Result<Vec<i64>, StoreError> {
        let client = self.pool.get().await?;
        let limit = i64::try_from(limit).unwrap_or(i64::MAX);
        let rows = client
            .query(
                "SELECT id FROM jobs WHERE state IN ('done', 'failed', 'cancelled')
                   AND ended IS NOT NULL AND ended < $1 ORDER BY ended LIMIT $2",
                &[&before, &limit],
            )
            .await?;
        Ok(rows.iter().map(|r| r.get(0)).collect())
    }

    pub(super) async fn delete(&self, job: i64) -> Result<(), StoreError> {
        transaction!(self, |tx| {
            tx.execute("DELETE FROM failures WHERE job_id = $1", &[&job])
                .await?;
            if tx
                .execute("DELETE FROM jobs WHERE id = $1", &[&job])
                .await?
                == 0
            {
                return Err(StoreError::NoSuchJob(job));
            }
        })
    }

    pub(super) async fn mark_written(
        &self,
        job: i64,
        frame: u32,
        generation: i64,
    ) -> Result<Written, StoreError> {
        transaction!(self, |tx| {
            // The job's row is locked first, so that two replicas writing
            // its last two frames at once cannot both miss the other's.
            Self::locked_state(&tx, job).await?;
            // The wall clock's time, as a delivery's: this method takes none.
            let now = crate::state::now();
            let marked = tx
                .execute(
                    "UPDATE frames SET written = true, written_generation = $3, assembly_expires = NULL,
                        written_at = $4, suspect = false
                     WHERE job_id = $1 AND frame = $2 AND generation = $3",
                    &[&job, &i64::from(frame), &generation, &now],
                )
                .await?
                > 0;
            let job_ended = marked && tx.execute(END_JOB, &[&job]).await? > 0;
            if job_ended {
                tx.execute("UPDATE jobs SET ended = $2 WHERE id = $1", &[&job, &now])
                    .await?;
                super::deliveries::enqueue(&tx, job).await?;
            }
            Written { marked, job_ended }
        })
    }

    pub(super) async fn requeue(
        &self,
        job: i64,
        frames: &[u32],
        now: f64,
    ) -> Result<usize, StoreError> {
        transaction!(self, |tx| {
            let state = Self::locked_state(&tx, job).await?;
            let mut queued = 0;
            for &frame in frames {
                queued += requeue_frame(&tx, job, frame, now).await?;
            }
            if state != "paused" {
                tx.execute(RESUME, &[&job]).await?;
            }
            announce(&tx, queued).await?;
            queued
        })
    }

    /// Task counts by state over all jobs, and the queue depth: sums of
    /// the jobs' counts (schema 13), 9 rows a job rather than a row a
    /// task.
    pub(super) async fn task_totals(&self) -> Result<(TaskCounts, i64), StoreError> {
        let client = self.pool.get().await?;
        let r = client
            .query_one(
                "SELECT ARRAY[SUM(c.queued), SUM(c.leased), SUM(c.done), SUM(c.failed),
                    SUM(c.cancelled),
                    SUM(c.queued) FILTER (WHERE j.state IN ('queued', 'running'))]::BIGINT[]
                 FROM job_counts c JOIN jobs j ON j.id = c.job_id",
                &[],
            )
            .await?;
        let sums: Vec<Option<i64>> = r.get(0);
        let n = |i: usize| sums.get(i).copied().flatten().unwrap_or(0);
        let counts = TaskCounts {
            queued: n(0),
            leased: n(1),
            done: n(2),
            failed: n(3),
            cancelled: n(4),
        };
        Ok((counts, n(5)))
    }

    pub(super) async fn job_totals(&self) -> Result<Vec<(String, i64)>, StoreError> {
        let client = self.pool.get().await?;
        Ok(client
            .query(
                "SELECT state, COUNT(*) FROM jobs GROUP BY state ORDER BY state",
                &[],
            )
            .await?
            .iter()
            .map(|r| (r.get(0), r.get(1)))
            .collect())
    }
}

/// Starts generation N+1 of a frame inside `tx`: its tasks queued afresh
/// (live leases fenced, failures and attempt counts forgotten, open
/// attempts closed as `cancelled`); how many tasks were queued.
/// [`StoreError::NoSuchFrame`] if the job lacks it.
pub(super) async fn requeue_frame(
    tx: &deadpool_postgres::Transaction<'_>,
    job: i64,
    frame: u32,
    now: f64,
) -> Result<usize, StoreError> {
    let number = i64::from(frame);
    let found = tx
        .execute(
            "UPDATE frames SET generation = generation + 1, tiles_done = 0,
                wall_seconds = 0, cpu_seconds = 0, variance = '0', pixels = 0,
                passes = 0, written = false, assembly_replica = NULL,
                assembly_expires = NULL, written_at = NULL
             WHERE job_id = $1 AND frame = $2",
            &[&job, &number],
        )
        .await?;
    if found == 0 {
        return Err(StoreError::NoSuchFrame { job, frame });
    }
    tx.execute(
        "UPDATE attempts SET outcome = 'cancelled', ended = $3,
            message = 'the frame was requeued'
         WHERE job_id = $1 AND frame = $2 AND outcome IS NULL",
        &[&job, &number, &now],
    )
    .await?;
    tx.execute(
        "DELETE FROM failures WHERE task_id IN
            (SELECT id FROM tasks WHERE job_id = $1 AND frame = $2)",
        &[&job, &number],
    )
    .await?;
    Ok(tx
        .execute(
            "UPDATE tasks SET state = 'queued', attempts = 0, last_error = NULL,
                worker = NULL, lease_expires = NULL, epoch = epoch + 1
             WHERE job_id = $1 AND frame = $2",
            &[&job, &number],
        )
        .await? as usize)
}
