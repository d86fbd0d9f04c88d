//! Task attempts on SQLite: a row per lease, opened when it is granted and
//! closed with its outcome by whatever ends it, in the same transaction.

use rusqlite::{Transaction, params};

use super::SqliteQueue;
use crate::store::{AttemptRow, StoreError, TaskHistory, TileCost};

/// Opens the attempt of a lease just granted.
pub(super) fn open(
    tx: &Transaction<'_>,
    (task, epoch): (i64, i64),
    (job, frame): (i64, u32),
    worker: &str,
    now: f64,
) -> rusqlite::Result<()> {
    tx.execute(
        "INSERT OR IGNORE INTO attempts (task_id, epoch, job_id, frame, worker, started)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
        params![task, epoch, job, frame, worker, now],
    )?;
    Ok(())
}

/// Closes the open attempt of lease (`task`, `epoch`) with `outcome`.
pub(super) fn close(
    tx: &Transaction<'_>,
    (task, epoch): (i64, i64),
    outcome: &str,
    now: f64,
    (message, log): (Option<&str>, Option<&str>),
) -> rusqlite::Result<()> {
    tx.execute(
        "UPDATE attempts SET outcome = ?3, ended = ?4, message = ?5, log = ?6
         WHERE task_id = ?1 AND epoch = ?2 AND outcome IS NULL",
        params![task, epoch, outcome, now, message, log],
    )?;
    Ok(())
}

/// Closes the open attempt of lease (`task`, `epoch`) as `done`, with its
/// render log and what it cost.
pub(super) fn close_done(
    tx: &Transaction<'_>,
    (task, epoch): (i64, i64),
    now: f64,
    log: Option<&str>,
    cost: TileCost,
) -> rusqlite::Result<()> {
    tx.execute(
        "UPDATE attempts SET outcome = 'done', ended = ?3, log = ?4,
            wall_seconds = ?5, cpu_seconds = ?6, rmse = ?7
         WHERE task_id = ?1 AND epoch = ?2 AND outcome IS NULL",
        params![
            task,
            epoch,
            now,
            log,
            cost.wall_seconds,
            cost.cpu_seconds,
            cost.rmse
        ],
    )?;
    Ok(())
}

/// Closes as `lapsed` the attempts of the leases that ran out by `now`
/// (before the sweep returns their tasks to the queue).
pub(super) fn close_lapsed(tx: &Transaction<'_>, now: f64) -> rusqlite::Result<()> {
    tx.execute(
        "UPDATE attempts SET outcome = 'lapsed', ended = ?1
         WHERE outcome IS NULL AND EXISTS (
            SELECT 1 FROM tasks t WHERE t.id = attempts.task_id AND t.epoch = attempts.epoch
              AND t.state = 'leased' AND t.lease_expires < ?1)",
        params![now],
    )?;
    Ok(())
}

/// Closes as `cancelled` the attempts of a job's live leases (before its
/// cancel fences them).
pub(super) fn close_cancelled(tx: &Transaction<'_>, job: i64, now: f64) -> rusqlite::Result<()> {
    tx.execute(
        "UPDATE attempts SET outcome = 'cancelled', ended = ?2
         WHERE job_id = ?1 AND outcome IS NULL AND EXISTS (
            SELECT 1 FROM tasks t WHERE t.id = attempts.task_id AND t.epoch = attempts.epoch
              AND t.state = 'leased')",
        params![job, now],
    )?;
    Ok(())
}

impl SqliteQueue {
    /// A frame's tasks in tile order, each with its attempts.
    pub fn attempts(&self, job: i64, frame: u32) -> Result<Vec<TaskHistory>, StoreError> {
        let mut tasks = self.db.prepare(
            "SELECT id, x, y, w, h, state, attempts, last_error, epoch FROM tasks
             WHERE job_id = ?1 AND frame = ?2 ORDER BY y, x",
        )?;
        let tasks = tasks
            .query_map(params![job, frame], |r| {
                let state: String = r.get(5)?;
                let live_epoch = (state == "leased").then_some(r.get::<_, i64>(8)?);
                let history = TaskHistory {
                    task: r.get(0)?,
                    index: 0,
                    rect: [r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?],
                    state,
                    failures: r.get(6)?,
                    last_error: r.get(7)?,
                    attempts: Vec::new(),
                };
                Ok((history, live_epoch))
            })?
            .collect::<Result<_, _>>()?;
        let mut rows = self.db.prepare(
            "SELECT task_id, epoch, worker, started, ended, outcome, message, log,
                    wall_seconds, cpu_seconds, rmse
             FROM attempts WHERE job_id = ?1 AND frame = ?2",
        )?;
        let rows = rows
            .query_map(params![job, frame], |r| {
                Ok(AttemptRow {
                    task: r.get(0)?,
                    epoch: r.get(1)?,
                    worker: r.get(2)?,
                    started: r.get(3)?,
                    ended: r.get(4)?,
                    outcome: r.get(5)?,
                    message: r.get(6)?,
                    log: r.get(7)?,
                    cost: TileCost::from_columns(r.get(8)?, r.get(9)?, r.get(10)?),
                })
            })?
            .collect::<Result<_, _>>()?;
        Ok(TaskHistory::gather(tasks, rows))
    }
}
