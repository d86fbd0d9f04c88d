//! Accepting rendered tiles: the task is done, and its render times and
//! error sums are added to its frame's, exactly (integers for the error).

use dusk_renderer::ErrorSums;
use rusqlite::{OptionalExtension, TransactionBehavior, params};

use super::{SqliteQueue, attempts};
use crate::store::{
    ASSEMBLY_CLAIM_SECONDS, Acceptance, Accepted, AcceptedBy, Acceptor, DoneTile, RECENT_SECONDS,
    Standing, StoreError, TaskPlace, TileCost, TileReport, UploadTarget,
};

/// A task's place from a row of `id, job_id, frame, x, y, w, h, width,
/// height, generation`.
fn place_from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<TaskPlace> {
    Ok(TaskPlace {
        task: r.get(0)?,
        job: r.get(1)?,
        frame: r.get(2)?,
        rect: [r.get(3)?, r.get(4)?, r.get(5)?, r.get(6)?],
        size: (r.get(7)?, r.get(8)?),
        generation: r.get(11)?,
    })
}

impl SqliteQueue {
    /// Where a task belongs, whatever its state, and how lease `epoch`
    /// stands on it.
    pub fn upload_target(&self, task: i64, epoch: i64) -> Result<UploadTarget, StoreError> {
        self.db
            .query_row(
                "SELECT t.id, t.job_id, t.frame, t.x, t.y, t.w, t.h, j.width, j.height,
                    t.epoch = ?2 AND t.state = 'leased' AND j.state IN ('queued', 'running', 'paused'),
                    t.epoch = ?2 AND t.state = 'done', f.generation
                 FROM tasks t JOIN jobs j ON j.id = t.job_id
                   JOIN frames f ON f.job_id = t.job_id AND f.frame = t.frame
                 WHERE t.id = ?1",
                params![task, epoch],
                |r| {
                    let standing = match (r.get(9)?, r.get(10)?) {
                        (true, _) => Standing::Live,
                        (_, true) => Standing::Accepted,
                        _ => Standing::Stale,
                    };
                    Ok(UploadTarget {
                        place: place_from_row(r)?,
                        standing,
                    })
                },
            )
            .optional()?
            .ok_or(StoreError::NoSuchTask(task))
    }

    /// The accepted tiles of a frame.
    pub fn done_tiles(&self, job: i64, frame: u32) -> Result<Vec<DoneTile>, StoreError> {
        let mut q = self.db.prepare(
            "SELECT id, epoch, x, y, w, h FROM tasks
             WHERE job_id = ?1 AND frame = ?2 AND state = 'done' ORDER BY id",
        )?;
        let rows = q.query_map(params![job, frame], |r| {
            Ok(DoneTile {
                task: r.get(0)?,
                epoch: r.get(1)?,
                rect: [r.get(2)?, r.get(3)?, r.get(4)?, r.get(5)?],
            })
        })?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// The acceptance records of a job's tiles, by task.
    pub fn acceptances(&self, job: i64) -> Result<Vec<Acceptance>, StoreError> {
        let mut q = self.db.prepare(
            "SELECT task_id, epoch, worker, replica, accepted_at FROM acceptances
             WHERE job_id = ?1 ORDER BY task_id, epoch",
        )?;
        let rows = q.query_map(params![job], |r| {
            Ok(Acceptance {
                task: r.get(0)?,
                epoch: r.get(1)?,
                worker: r.get(2)?,
                replica: r.get(3)?,
                accepted_at: r.get(4)?,
            })
        })?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// Tiles a second accepted for `job` recently.
    pub fn tiles_per_second(&self, job: i64, now: f64) -> Result<f64, StoreError> {
        let (n, first): (i64, Option<f64>) = self.db.query_row(
            "SELECT COUNT(*), MIN(accepted_at) FROM acceptances WHERE job_id = ?1 AND accepted_at >= ?2",
            params![job, now - RECENT_SECONDS],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )?;
        Ok(crate::store::rate(n, first, now))
    }

    /// Whether the task was accepted under lease `epoch`.
    pub fn accepted_under(&self, task: i64, epoch: i64) -> Result<bool, StoreError> {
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

    /// Marks a leased task done, adds its report to its frame, records the
    /// acceptance, and claims the frame's assembly for `by.replica` when
    /// this was its last tile.
    pub fn accept_tile(
        &mut self,
        task: i64,
        epoch: i64,
        report: &TileReport,
        by: Acceptor<'_>,
    ) -> Result<AcceptedBy, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let job = Self::live(&tx, task, epoch)?;
        let (frame, worker): (u32, Option<String>) = tx.query_row(
            "SELECT frame, worker FROM tasks WHERE id = ?1",
            params![task],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )?;
        let worker = worker.unwrap_or_default();
        tx.execute(
            "UPDATE tasks SET state = 'done', worker = NULL, lease_expires = NULL WHERE id = ?1",
            params![task],
        )?;
        tx.execute(
            "INSERT INTO acceptances (task_id, epoch, job_id, worker, replica, accepted_at, wall_seconds)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
            params![task, epoch, job, worker, by.replica, by.now, report.wall_seconds],
        )?;
        tx.execute(
            "UPDATE workers SET tiles_done = tiles_done + 1 WHERE name = ?1",
            params![worker],
        )?;
        attempts::close_done(
            &tx,
            (task, epoch),
            by.now,
            report.log.as_deref(),
            TileCost::of(report),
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
        let complete = done + 1 == total;
        tx.execute(
            "UPDATE frames SET tiles_done = ?3, wall_seconds = wall_seconds + ?4,
                cpu_seconds = cpu_seconds + ?5, variance = ?6, pixels = ?7, passes = ?8,
                assembly_replica = CASE WHEN ?9 THEN ?10 ELSE assembly_replica END,
                assembly_expires = CASE WHEN ?9 THEN ?11 ELSE assembly_expires END
             WHERE job_id = ?1 AND frame = ?2",
            params![
                job,
                frame,
                done + 1,
                report.wall_seconds,
                report.cpu_seconds,
                sums.variance.to_string(),
                sums.pixels,
                sums.passes,
                complete,
                by.replica,
                by.now + ASSEMBLY_CLAIM_SECONDS,
            ],
        )?;
        tx.commit()?;
        Ok(AcceptedBy {
            accepted: Accepted {
                job,
                frame,
                frame_complete: complete,
            },
            worker,
        })
    }
}
