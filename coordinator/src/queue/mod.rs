//! The durable job and task queue, in SQLite.
//!
//! A job is split into tasks (a frame, or a tile of a frame), ranked
//! preview-first. Workers lease tasks for a limited time and extend the
//! lease with heartbeats; every lease carries an epoch that grows each time
//! the task is leased, and a heartbeat, completion or failure with any
//! other epoch is refused ([`QueueError::Stale`]): a worker whose lease
//! expired and whose task went to someone else can never complete it, so no
//! tile is accepted twice. Expired leases return their task to the queue. A
//! task that fails `max_attempts` times fails its job; a worker that has
//! failed [`WORKER_FAILURE_LIMIT`] of a job's tasks is given none of that
//! job's tasks again, and a failed task goes first to workers that have not
//! failed it.
//!
//! Every change is one SQLite transaction with `synchronous = FULL` in WAL
//! mode, so a killed coordinator loses nothing it acknowledged. Times are
//! seconds on a clock the caller supplies (so tests control it).

use std::path::Path;

use rusqlite::{Connection, OptionalExtension, TransactionBehavior, params};

use crate::order::preview_order;

/// Failures of one job's tasks after which a worker is kept off the job.
pub const WORKER_FAILURE_LIMIT: i64 = 3;

/// What can go wrong with a queue operation.
#[derive(Debug, thiserror::Error)]
pub enum QueueError {
    #[error("database: {0}")]
    Database(#[from] rusqlite::Error),
    #[error(
        "task {task}: lease epoch {epoch} is not the current lease (expired, reassigned or finished)"
    )]
    Stale { task: i64, epoch: i64 },
    #[error("no job {0}")]
    NoSuchJob(i64),
    #[error("job {0} has no frames")]
    EmptyJob(String),
}

/// How a job's frames are split into tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TileSplit {
    /// One task per frame.
    Frame,
    /// Square tiles of this many pixels a side (smaller at the edges).
    Tiles(u32),
}

/// A job to queue.
#[derive(Debug, Clone)]
pub struct NewJob {
    pub name: String,
    pub priority: i64,
    pub frames: Vec<u32>,
    pub width: u32,
    pub height: u32,
    pub split: TileSplit,
    pub max_attempts: i64,
}

/// A task leased to a worker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lease {
    pub task: i64,
    pub job: i64,
    pub frame: u32,
    /// The tile: x, y, width, height.
    pub rect: [u32; 4],
    pub epoch: i64,
}

/// Where a task stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskState {
    Queued,
    Leased,
    Done,
    Failed,
}

impl TaskState {
    fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Leased => "leased",
            Self::Done => "done",
            Self::Failed => "failed",
        }
    }
}

/// A job's progress.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobStatus {
    pub state: String,
    pub queued: i64,
    pub leased: i64,
    pub done: i64,
    pub failed: i64,
    pub error: Option<String>,
}

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS jobs (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL,
    priority INTEGER NOT NULL,
    state TEXT NOT NULL,
    error TEXT,
    max_attempts INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS tasks (
    id INTEGER PRIMARY KEY,
    job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    frame INTEGER NOT NULL,
    x INTEGER NOT NULL, y INTEGER NOT NULL, w INTEGER NOT NULL, h INTEGER NOT NULL,
    rank INTEGER NOT NULL,
    state TEXT NOT NULL,
    epoch INTEGER NOT NULL DEFAULT 0,
    worker TEXT,
    lease_expires REAL,
    attempts INTEGER NOT NULL DEFAULT 0,
    last_error TEXT
);
CREATE INDEX IF NOT EXISTS tasks_by_state ON tasks(state, job_id, rank);
CREATE TABLE IF NOT EXISTS failures (
    task_id INTEGER NOT NULL REFERENCES tasks(id) ON DELETE CASCADE,
    job_id INTEGER NOT NULL,
    worker TEXT NOT NULL
);
";

/// The queue, over one SQLite connection.
#[derive(Debug)]
pub struct Queue {
    db: Connection,
}

impl Queue {
    /// Opens (creating if needed) the queue database at `path`.
    pub fn open(path: &Path) -> Result<Self, QueueError> {
        Self::init(Connection::open(path)?)
    }

    /// A queue that lives in memory (tests).
    pub fn in_memory() -> Result<Self, QueueError> {
        Self::init(Connection::open_in_memory()?)
    }

    fn init(db: Connection) -> Result<Self, QueueError> {
        db.pragma_update(None, "journal_mode", "WAL")?;
        db.pragma_update(None, "synchronous", "FULL")?;
        db.pragma_update(None, "foreign_keys", "ON")?;
        db.execute_batch(SCHEMA)?;
        Ok(Self { db })
    }

    /// Queues a job's tasks, preview-first; returns the job id.
    pub fn create_job(&mut self, job: &NewJob) -> Result<i64, QueueError> {
        if job.frames.is_empty() {
            return Err(QueueError::EmptyJob(job.name.clone()));
        }
        let tiles = tiles(job.width, job.height, job.split);
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        tx.execute(
            "INSERT INTO jobs (name, priority, state, max_attempts) VALUES (?1, ?2, 'queued', ?3)",
            params![job.name, job.priority, job.max_attempts.max(1)],
        )?;
        let id = tx.last_insert_rowid();
        {
            let mut insert = tx.prepare(
                "INSERT INTO tasks (job_id, frame, x, y, w, h, rank, state) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, 'queued')",
            )?;
            let mut rank = 0i64;
            for frame in preview_order(&job.frames) {
                for [x, y, w, h] in &tiles {
                    insert.execute(params![id, frame, x, y, w, h, rank])?;
                    rank += 1;
                }
            }
        }
        tx.commit()?;
        Ok(id)
    }

    /// Returns expired leases to the queue; how many.
    pub fn expire(&mut self, now: f64) -> Result<usize, QueueError> {
        Ok(self.db.execute(
            "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL
             WHERE state = 'leased' AND lease_expires < ?1",
            params![now],
        )?)
    }

    /// Leases the next task for `worker` for `seconds`: the highest-priority
    /// job first (oldest among equals), then the task's preview rank;
    /// tasks this worker has failed go last, and jobs it has failed too
    /// often are skipped.
    pub fn lease(
        &mut self,
        worker: &str,
        now: f64,
        seconds: f64,
    ) -> Result<Option<Lease>, QueueError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        tx.execute(
            "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL
             WHERE state = 'leased' AND lease_expires < ?1",
            params![now],
        )?;
        let next = tx
            .query_row(
                "SELECT t.id, t.job_id, t.frame, t.x, t.y, t.w, t.h, t.epoch
                 FROM tasks t JOIN jobs j ON j.id = t.job_id
                 WHERE t.state = 'queued' AND j.state IN ('queued', 'running')
                   AND (SELECT COUNT(*) FROM failures f WHERE f.job_id = t.job_id AND f.worker = ?1) < ?2
                 ORDER BY j.priority DESC, j.id ASC,
                   EXISTS (SELECT 1 FROM failures f WHERE f.task_id = t.id AND f.worker = ?1) ASC,
                   t.rank ASC
                 LIMIT 1",
                params![worker, WORKER_FAILURE_LIMIT],
                |r| {
                    Ok(Lease {
                        task: r.get(0)?,
                        job: r.get(1)?,
                        frame: r.get(2)?,
                        rect: [r.get(3)?, r.get(4)?, r.get(5)?, r.get(6)?],
                        epoch: r.get::<_, i64>(7)? + 1,
                    })
                },
            )
            .optional()?;
        if let Some(lease) = next {
            tx.execute(
                "UPDATE tasks SET state = 'leased', epoch = ?2, worker = ?3, lease_expires = ?4 WHERE id = ?1",
                params![lease.task, lease.epoch, worker, now + seconds],
            )?;
            tx.execute(
                "UPDATE jobs SET state = 'running' WHERE id = ?1 AND state = 'queued'",
                params![lease.job],
            )?;
        }
        tx.commit()?;
        Ok(next)
    }

    /// Checks that `epoch` is the task's live lease.
    fn live(tx: &rusqlite::Transaction<'_>, task: i64, epoch: i64) -> Result<i64, QueueError> {
        tx.query_row(
            "SELECT job_id FROM tasks WHERE id = ?1 AND epoch = ?2 AND state = 'leased'",
            params![task, epoch],
            |r| r.get(0),
        )
        .optional()?
        .ok_or(QueueError::Stale { task, epoch })
    }

    /// Extends a live lease to `now + seconds`.
    pub fn heartbeat(
        &mut self,
        task: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<(), QueueError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        Self::live(&tx, task, epoch)?;
        tx.execute(
            "UPDATE tasks SET lease_expires = ?2 WHERE id = ?1",
            params![task, now + seconds],
        )?;
        tx.commit()?;
        Ok(())
    }

    /// Marks a leased task done; the job is done when its last task is.
    pub fn complete(&mut self, task: i64, epoch: i64) -> Result<(), QueueError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let job = Self::live(&tx, task, epoch)?;
        tx.execute(
            "UPDATE tasks SET state = 'done', worker = NULL, lease_expires = NULL WHERE id = ?1",
            params![task],
        )?;
        tx.execute(
            "UPDATE jobs SET state = 'done' WHERE id = ?1 AND state = 'running'
               AND NOT EXISTS (SELECT 1 FROM tasks WHERE job_id = ?1 AND state != 'done')",
            params![job],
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
        message: &str,
    ) -> Result<(), QueueError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let job = Self::live(&tx, task, epoch)?;
        tx.execute(
            "INSERT INTO failures (task_id, job_id, worker) VALUES (?1, ?2, ?3)",
            params![task, job, worker],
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
        }
        tx.commit()?;
        Ok(())
    }

    /// Cancels a job: its queued and leased tasks are never handed out or
    /// accepted again.
    pub fn cancel(&mut self, job: i64) -> Result<(), QueueError> {
        let changed = self.db.execute(
            "UPDATE jobs SET state = 'cancelled' WHERE id = ?1 AND state IN ('queued', 'running')",
            params![job],
        )?;
        self.db.execute(
            "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL, epoch = epoch + 1
             WHERE job_id = ?1 AND state = 'leased'",
            params![job],
        )?;
        if changed == 0 {
            self.status(job)?;
        }
        Ok(())
    }

    /// Changes a job's priority (also while it runs).
    pub fn set_priority(&mut self, job: i64, priority: i64) -> Result<(), QueueError> {
        match self.db.execute(
            "UPDATE jobs SET priority = ?2 WHERE id = ?1",
            params![job, priority],
        )? {
            0 => Err(QueueError::NoSuchJob(job)),
            _ => Ok(()),
        }
    }

    /// A job's state and task counts.
    pub fn status(&self, job: i64) -> Result<JobStatus, QueueError> {
        let (state, error): (String, Option<String>) = self
            .db
            .query_row(
                "SELECT state, error FROM jobs WHERE id = ?1",
                params![job],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()?
            .ok_or(QueueError::NoSuchJob(job))?;
        let count = |s: TaskState| -> Result<i64, QueueError> {
            Ok(self.db.query_row(
                "SELECT COUNT(*) FROM tasks WHERE job_id = ?1 AND state = ?2",
                params![job, s.as_str()],
                |r| r.get(0),
            )?)
        };
        Ok(JobStatus {
            state,
            queued: count(TaskState::Queued)?,
            leased: count(TaskState::Leased)?,
            done: count(TaskState::Done)?,
            failed: count(TaskState::Failed)?,
            error,
        })
    }
}

/// The tiles of a frame, row by row: [x, y, w, h].
fn tiles(width: u32, height: u32, split: TileSplit) -> Vec<[u32; 4]> {
    let size = match split {
        TileSplit::Frame => return vec![[0, 0, width, height]],
        TileSplit::Tiles(s) => s.max(1),
    };
    let mut out = Vec::new();
    for y in (0..height).step_by(size as usize) {
        for x in (0..width).step_by(size as usize) {
            out.push([x, y, size.min(width - x), size.min(height - y)]);
        }
    }
    out
}

#[cfg(test)]
mod tests;
