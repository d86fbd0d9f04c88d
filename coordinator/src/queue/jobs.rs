//! Jobs: creating one with its frames and tasks, reading its state, and
//! the user's changes (priority, cancel, retry, delete).

use dusk_renderer::ErrorSums;
use rusqlite::{Connection, OptionalExtension, Params, TransactionBehavior, params};

use super::{Queue, QueueError, TaskState};
use crate::order::preview_order;

/// How a job's frames are split into tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TileSplit {
    /// One task per frame.
    Frame,
    /// Square tiles of this many pixels a side (smaller at the edges).
    Tiles(u32),
}

impl TileSplit {
    /// The database's form: 0 for whole frames, else the tile side.
    fn to_column(self) -> u32 {
        match self {
            Self::Frame => 0,
            Self::Tiles(s) => s,
        }
    }

    fn from_column(tile: u32) -> Self {
        if tile == 0 {
            Self::Frame
        } else {
            Self::Tiles(tile)
        }
    }

    /// The tiles of a `width`×`height` frame, row by row: [x, y, w, h].
    pub fn tiles(self, width: u32, height: u32) -> Vec<[u32; 4]> {
        let size = match self {
            Self::Frame => return vec![[0, 0, width, height]],
            Self::Tiles(s) => s.max(1),
        };
        let mut out = Vec::new();
        for y in (0..height).step_by(size as usize) {
            for x in (0..width).step_by(size as usize) {
                out.push([x, y, size.min(width - x), size.min(height - y)]);
            }
        }
        out
    }
}

/// A job to queue.
#[derive(Debug, Clone)]
pub struct NewJob {
    pub name: String,
    pub priority: i64,
    /// Frame numbers with their times of day.
    pub frames: Vec<(u32, f64)>,
    pub width: u32,
    pub height: u32,
    pub split: TileSplit,
    pub max_attempts: i64,
    /// The effective scene JSON workers render.
    pub scene: String,
    /// The submitter's idempotency token.
    pub client_token: Option<String>,
    pub created: f64,
}

/// Task counts by state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TaskCounts {
    pub queued: i64,
    pub leased: i64,
    pub done: i64,
    pub failed: i64,
}

impl TaskCounts {
    pub(super) fn query(db: &Connection, sql: &str, p: impl Params) -> Result<Self, QueueError> {
        let mut counts = Self::default();
        let mut q = db.prepare(sql)?;
        let mut rows = q.query(p)?;
        while let Some(row) = rows.next()? {
            let state: String = row.get(0)?;
            let n: i64 = row.get(1)?;
            match state.as_str() {
                "queued" => counts.queued = n,
                "leased" => counts.leased = n,
                "done" => counts.done = n,
                _ => counts.failed = n,
            }
        }
        Ok(counts)
    }

    pub fn get(&self, state: TaskState) -> i64 {
        match state {
            TaskState::Queued => self.queued,
            TaskState::Leased => self.leased,
            TaskState::Done => self.done,
            TaskState::Failed => self.failed,
        }
    }

    pub fn total(&self) -> i64 {
        self.queued + self.leased + self.done + self.failed
    }
}

/// A job as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct JobRecord {
    pub id: i64,
    pub name: String,
    pub priority: i64,
    pub state: String,
    pub error: Option<String>,
    pub created: f64,
    pub width: u32,
    pub height: u32,
    pub split: TileSplit,
    pub build: Option<String>,
    pub tasks: TaskCounts,
    pub frames_total: i64,
    pub frames_done: i64,
}

/// One frame of a job.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRecord {
    pub frame: u32,
    pub time: f64,
    pub tiles_total: u32,
    pub tiles_done: u32,
    /// Whether the assembled frame is on disk.
    pub written: bool,
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    pub error: ErrorSums,
}

impl FrameRecord {
    pub(super) const COLUMNS: &str = "frame, time, tiles_total, tiles_done, written, wall_seconds, cpu_seconds, variance, pixels, passes";

    pub(super) fn from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<Self> {
        let variance: String = r.get(7)?;
        Ok(Self {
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
        })
    }
}

impl Queue {
    /// Queues a job's frames and tasks, preview-first. Returns the job id
    /// and whether it is new: a job with the same client token is returned
    /// instead of creating a second.
    pub fn create_job(&mut self, job: &NewJob) -> Result<(i64, bool), QueueError> {
        if job.frames.is_empty() {
            return Err(QueueError::EmptyJob(job.name.clone()));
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
            "INSERT INTO jobs (name, priority, state, max_attempts, created, scene, width, height, tile, client_token)
             VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
            params![
                job.name,
                job.priority,
                job.max_attempts.max(1),
                job.created,
                job.scene,
                job.width,
                job.height,
                job.split.to_column(),
                job.client_token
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
    pub fn job(&self, job: i64) -> Result<JobRecord, QueueError> {
        let mut record = self
            .db
            .query_row(
                "SELECT id, name, priority, state, error, created, width, height, tile, build,
                    (SELECT COUNT(*) FROM frames WHERE job_id = jobs.id),
                    (SELECT COUNT(*) FROM frames WHERE job_id = jobs.id AND written = 1)
                 FROM jobs WHERE id = ?1",
                params![job],
                |r| {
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
                        tasks: TaskCounts::default(),
                        frames_total: r.get(10)?,
                        frames_done: r.get(11)?,
                    })
                },
            )
            .optional()?
            .ok_or(QueueError::NoSuchJob(job))?;
        record.tasks = TaskCounts::query(
            &self.db,
            "SELECT state, COUNT(*) FROM tasks WHERE job_id = ?1 GROUP BY state",
            params![job],
        )?;
        Ok(record)
    }

    /// Every job, newest first.
    pub fn jobs(&self) -> Result<Vec<JobRecord>, QueueError> {
        let ids: Vec<i64> = {
            let mut q = self.db.prepare("SELECT id FROM jobs ORDER BY id DESC")?;
            q.query_map([], |r| r.get(0))?.collect::<Result<_, _>>()?
        };
        ids.into_iter().map(|id| self.job(id)).collect()
    }

    /// A job's frames in frame order.
    pub fn frames(&self, job: i64) -> Result<Vec<FrameRecord>, QueueError> {
        let mut q = self.db.prepare(&format!(
            "SELECT {} FROM frames WHERE job_id = ?1 ORDER BY frame",
            FrameRecord::COLUMNS
        ))?;
        let rows = q.query_map(params![job], FrameRecord::from_row)?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// One frame of a job, if the job has it.
    pub fn frame(&self, job: i64, frame: u32) -> Result<Option<FrameRecord>, QueueError> {
        Ok(self
            .db
            .query_row(
                &format!(
                    "SELECT {} FROM frames WHERE job_id = ?1 AND frame = ?2",
                    FrameRecord::COLUMNS
                ),
                params![job, frame],
                FrameRecord::from_row,
            )
            .optional()?)
    }

    /// The effective scene JSON of a job.
    pub fn scene(&self, job: i64) -> Result<String, QueueError> {
        self.db
            .query_row("SELECT scene FROM jobs WHERE id = ?1", params![job], |r| {
                r.get(0)
            })
            .optional()?
            .ok_or(QueueError::NoSuchJob(job))
    }

    /// Changes a job's priority and/or name (also while it runs).
    pub fn update(
        &mut self,
        job: i64,
        priority: Option<i64>,
        name: Option<&str>,
    ) -> Result<(), QueueError> {
        let changed = self.db.execute(
            "UPDATE jobs SET priority = COALESCE(?2, priority), name = COALESCE(?3, name) WHERE id = ?1",
            params![job, priority, name],
        )?;
        match changed {
            0 => Err(QueueError::NoSuchJob(job)),
            _ => Ok(()),
        }
    }

    /// Changes a job's priority (also while it runs).
    pub fn set_priority(&mut self, job: i64, priority: i64) -> Result<(), QueueError> {
        self.update(job, Some(priority), None)
    }

    /// Cancels a job: its queued and leased tasks are never handed out or
    /// accepted again (leases are fenced by bumping their epoch).
    pub fn cancel(&mut self, job: i64) -> Result<(), QueueError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let changed = tx.execute(
            "UPDATE jobs SET state = 'cancelled' WHERE id = ?1 AND state IN ('queued', 'running')",
            params![job],
        )?;
        if changed == 0 {
            drop(tx);
            let state = self.job_state(job)?;
            return Err(QueueError::WrongState {
                job,
                state,
                why: "only a queued or running job can be cancelled",
            });
        }
        tx.execute(
            "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL, epoch = epoch + 1
             WHERE job_id = ?1 AND state = 'leased'",
            params![job],
        )?;
        tx.commit()?;
        Ok(())
    }

    /// Queues a failed or cancelled job's unfinished tasks again, with
    /// fresh attempt counts and no worker exclusions. Finished tiles stay.
    pub fn retry(&mut self, job: i64) -> Result<(), QueueError> {
        let state = self.job_state(job)?;
        if state != "failed" && state != "cancelled" {
            return Err(QueueError::WrongState {
                job,
                state,
                why: "only a failed or cancelled job can be retried",
            });
        }
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        tx.execute(
            "UPDATE tasks SET state = 'queued', attempts = 0, last_error = NULL, worker = NULL,
                lease_expires = NULL, epoch = epoch + 1
             WHERE job_id = ?1 AND state != 'done'",
            params![job],
        )?;
        tx.execute("DELETE FROM failures WHERE job_id = ?1", params![job])?;
        tx.execute(
            "UPDATE jobs SET state = 'running', error = NULL WHERE id = ?1",
            params![job],
        )?;
        tx.commit()?;
        Ok(())
    }

    /// Deletes a job with its frames and tasks.
    pub fn delete(&mut self, job: i64) -> Result<(), QueueError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        tx.execute("DELETE FROM failures WHERE job_id = ?1", params![job])?;
        let n = tx.execute("DELETE FROM jobs WHERE id = ?1", params![job])?;
        tx.commit()?;
        match n {
            0 => Err(QueueError::NoSuchJob(job)),
            _ => Ok(()),
        }
    }

    /// Frames whose every tile is accepted but whose assembled image is not
    /// yet on disk (the coordinator stopped in between): (job, frame).
    pub fn unwritten_frames(&self) -> Result<Vec<(i64, u32)>, QueueError> {
        let mut q = self.db.prepare(
            "SELECT job_id, frame FROM frames WHERE written = 0 AND tiles_done = tiles_total",
        )?;
        let rows = q.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// Records that a frame's image is on disk; the job is done when its
    /// last frame is.
    pub fn mark_written(&mut self, job: i64, frame: u32) -> Result<(), QueueError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        tx.execute(
            "UPDATE frames SET written = 1 WHERE job_id = ?1 AND frame = ?2",
            params![job, frame],
        )?;
        tx.execute(
            "UPDATE jobs SET state = 'done' WHERE id = ?1 AND state IN ('queued', 'running')
               AND NOT EXISTS (SELECT 1 FROM frames WHERE job_id = ?1 AND written = 0)",
            params![job],
        )?;
        tx.commit()?;
        Ok(())
    }
}
