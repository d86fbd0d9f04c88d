//! The durable job and task queue, in SQLite.
//!
//! A job is split into tasks (a frame, or a tile of a frame), ranked
//! preview-first. Workers lease tasks for a limited time and extend the
//! lease with heartbeats; every lease carries an epoch that grows each time
//! the task is leased, and a heartbeat, tile, failure or release with any
//! other epoch is refused ([`QueueError::Stale`]): a worker whose lease
//! expired and whose task went to someone else can never complete it, so no
//! tile is accepted twice. Expired leases return their task to the queue. A
//! task that fails `max_attempts` times fails its job; a worker that has
//! failed [`WORKER_FAILURE_LIMIT`] of a job's tasks is given none of that
//! job's tasks again, and a failed task goes first to workers that have not
//! failed it. A job runs on one renderer build: the first worker to lease
//! one of its tasks sets it, and only workers of that build get the rest.
//!
//! Every change is one SQLite transaction with `synchronous = FULL` in WAL
//! mode, so a killed coordinator loses nothing it acknowledged. Times are
//! seconds on a clock the caller supplies (so tests control it).

mod jobs;
mod leases;
mod tiles;

use std::path::Path;

use rusqlite::{Connection, OptionalExtension, params};

pub use jobs::{FrameRecord, JobRecord, NewJob, TaskCounts, TileSplit};
pub use leases::{Lease, WorkerId};
pub use tiles::{Accepted, AcceptedBy, TaskPlace, TileReport};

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
    #[error("no task {0}")]
    NoSuchTask(i64),
    #[error("job {0} has no frames")]
    EmptyJob(String),
    #[error("job {job} is {state}: {why}")]
    WrongState {
        job: i64,
        state: String,
        why: &'static str,
    },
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
    pub const ALL: [Self; 4] = [Self::Queued, Self::Leased, Self::Done, Self::Failed];

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Leased => "leased",
            Self::Done => "done",
            Self::Failed => "failed",
        }
    }
}

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS jobs (
    -- AUTOINCREMENT: a deleted job's id is never given to a new job.
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL,
    priority INTEGER NOT NULL,
    state TEXT NOT NULL,
    error TEXT,
    max_attempts INTEGER NOT NULL,
    created REAL NOT NULL,
    scene TEXT NOT NULL,
    width INTEGER NOT NULL,
    height INTEGER NOT NULL,
    tile INTEGER NOT NULL,
    build TEXT,
    client_token TEXT UNIQUE
);
CREATE TABLE IF NOT EXISTS frames (
    job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    frame INTEGER NOT NULL,
    time REAL NOT NULL,
    tiles_total INTEGER NOT NULL,
    tiles_done INTEGER NOT NULL DEFAULT 0,
    wall_seconds REAL NOT NULL DEFAULT 0,
    cpu_seconds REAL NOT NULL DEFAULT 0,
    variance TEXT NOT NULL DEFAULT '0',
    pixels INTEGER NOT NULL DEFAULT 0,
    passes INTEGER NOT NULL DEFAULT 0,
    written INTEGER NOT NULL DEFAULT 0,
    PRIMARY KEY (job_id, frame)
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
CREATE INDEX IF NOT EXISTS tasks_by_frame ON tasks(job_id, frame);
CREATE TABLE IF NOT EXISTS failures (
    task_id INTEGER NOT NULL REFERENCES tasks(id) ON DELETE CASCADE,
    job_id INTEGER NOT NULL,
    worker TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS failures_by_job ON failures(job_id, worker);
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
        db.busy_timeout(std::time::Duration::from_secs(10))?;
        db.execute_batch(SCHEMA)?;
        Ok(Self { db })
    }

    /// Returns expired leases to the queue; how many.
    pub fn expire(&mut self, now: f64) -> Result<usize, QueueError> {
        Ok(self.db.execute(
            "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL
             WHERE state = 'leased' AND lease_expires < ?1",
            params![now],
        )?)
    }

    /// Task counts by state over all jobs, and tasks queued in runnable
    /// jobs (the queue depth).
    pub fn task_totals(&self) -> Result<(TaskCounts, i64), QueueError> {
        let counts = TaskCounts::query(
            &self.db,
            "SELECT state, COUNT(*) FROM tasks GROUP BY state",
            [],
        )?;
        let depth = self.db.query_row(
            "SELECT COUNT(*) FROM tasks t JOIN jobs j ON j.id = t.job_id
             WHERE t.state = 'queued' AND j.state IN ('queued', 'running')",
            [],
            |r| r.get(0),
        )?;
        Ok((counts, depth))
    }

    /// Jobs by state over all jobs.
    pub fn job_totals(&self) -> Result<Vec<(String, i64)>, QueueError> {
        let mut q = self
            .db
            .prepare("SELECT state, COUNT(*) FROM jobs GROUP BY state ORDER BY state")?;
        let rows = q.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    fn job_state(&self, job: i64) -> Result<String, QueueError> {
        self.db
            .query_row("SELECT state FROM jobs WHERE id = ?1", params![job], |r| {
                r.get(0)
            })
            .optional()?
            .ok_or(QueueError::NoSuchJob(job))
    }
}

#[cfg(test)]
mod tests;
