//! Accepting rendered tiles: the task is done, and its render times and
//! error sums are added to its frame's, exactly (integers for the error).

use dusk_renderer::ErrorSums;
use rusqlite::{OptionalExtension, TransactionBehavior, params};

use super::{Queue, QueueError};

/// What a worker reports with a tile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TileReport {
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    pub error: ErrorSums,
}

/// An accepted tile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Accepted {
    pub job: i64,
    pub frame: u32,
    /// Whether it was the frame's last tile.
    pub frame_complete: bool,
}

/// Who rendered an accepted tile.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AcceptedBy {
    pub accepted: Accepted,
    pub worker: String,
}

/// A task's place: job, frame and tile rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskPlace {
    pub task: i64,
    pub job: i64,
    pub frame: u32,
    pub rect: [u32; 4],
}

impl TaskPlace {
    /// From a row of `id, job_id, frame, x, y, w, h`.
    fn from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<Self> {
        Ok(Self {
            task: r.get(0)?,
            job: r.get(1)?,
            frame: r.get(2)?,
            rect: [r.get(3)?, r.get(4)?, r.get(5)?, r.get(6)?],
        })
    }
}

impl Queue {
    /// A job's frame size (width, height).
    pub fn frame_size(&self, job: i64) -> Result<(u32, u32), QueueError> {
        self.db
            .query_row(
                "SELECT width, height FROM jobs WHERE id = ?1",
                params![job],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()?
            .ok_or(QueueError::NoSuchJob(job))
    }

    /// Where a task belongs, whatever its state.
    pub fn task_place(&self, task: i64) -> Result<TaskPlace, QueueError> {
        self.db
            .query_row(
                "SELECT id, job_id, frame, x, y, w, h FROM tasks WHERE id = ?1",
                params![task],
                TaskPlace::from_row,
            )
            .optional()?
            .ok_or(QueueError::NoSuchTask(task))
    }

    /// The accepted tiles of a frame.
    pub fn done_tiles(&self, job: i64, frame: u32) -> Result<Vec<TaskPlace>, QueueError> {
        let mut q = self.db.prepare(
            "SELECT id, job_id, frame, x, y, w, h FROM tasks
             WHERE job_id = ?1 AND frame = ?2 AND state = 'done' ORDER BY id",
        )?;
        let rows = q.query_map(params![job, frame], TaskPlace::from_row)?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// Checks that `epoch` is the task's live lease, without changing it.
    pub fn check_live(&mut self, task: i64, epoch: i64) -> Result<(), QueueError> {
        let tx = self.db.transaction()?;
        Self::live(&tx, task, epoch)?;
        Ok(())
    }

    /// Whether the task was accepted under lease `epoch` (so an upload
    /// under it again is a retry whose answer was lost).
    pub fn accepted_under(&self, task: i64, epoch: i64) -> Result<bool, QueueError> {
        Ok(self
            .db
            .query_row(
                "SELECT 1 FROM tasks WHERE id = ?1 AND epoch = ?2 AND state = 'done'",
                params![task, epoch],
                |_| Ok(()),
            )
            .optional()?
            .is_some())
    }

    /// Marks a leased task done and adds its report to its frame. The
    /// caller has already stored the tile where assembly will find it.
    pub fn accept_tile(
        &mut self,
        task: i64,
        epoch: i64,
        report: &TileReport,
    ) -> Result<AcceptedBy, QueueError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let job = Self::live(&tx, task, epoch)?;
        let (frame, worker): (u32, Option<String>) = tx.query_row(
            "SELECT frame, worker FROM tasks WHERE id = ?1",
            params![task],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )?;
        tx.execute(
            "UPDATE tasks SET state = 'done', worker = NULL, lease_expires = NULL WHERE id = ?1",
            params![task],
        )?;
        let (variance, pixels, passes, done, total): (String, u64, u32, u32, u32) = tx.query_row(
            "SELECT variance, pixels, passes, tiles_done, tiles_total FROM frames WHERE job_id = ?1 AND frame = ?2",
            params![job, frame],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)),
        )?;
        let sums = ErrorSums {
            variance: variance.parse().unwrap_or(0),
            pixels,
            passes,
        } + report.error;
        tx.execute(
            "UPDATE frames SET tiles_done = ?3, wall_seconds = wall_seconds + ?4,
                cpu_seconds = cpu_seconds + ?5, variance = ?6, pixels = ?7, passes = ?8
             WHERE job_id = ?1 AND frame = ?2",
            params![
                job,
                frame,
                done + 1,
                report.wall_seconds,
                report.cpu_seconds,
                sums.variance.to_string(),
                sums.pixels,
                sums.passes
            ],
        )?;
        tx.commit()?;
        Ok(AcceptedBy {
            accepted: Accepted {
                job,
                frame,
                frame_complete: done + 1 == total,
            },
            worker: worker.unwrap_or_default(),
        })
    }
}
