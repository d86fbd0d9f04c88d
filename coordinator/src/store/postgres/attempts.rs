//! Task attempts on PostgreSQL: a row per lease, opened by the lease's
//! own statement (`PICK_IN_JOB`) and closed with its outcome in the
//! transaction of whatever ends it.

use deadpool_postgres::Transaction;

use super::{PostgresStore, u32_of};
use crate::store::{AttemptRow, StoreError, TaskHistory, TileCost};

/// Closes the open attempt of lease (`task`, `epoch`) with `outcome`.
pub(super) async fn close_attempt(
    tx: &Transaction<'_>,
    (task, epoch): (i64, i64),
    outcome: &str,
    now: f64,
    (message, log): (Option<&str>, Option<&str>),
) -> Result<(), StoreError> {
    let close = tx
        .prepare_cached(
            "UPDATE attempts SET outcome = $3, ended = $4, message = $5, log = $6
             WHERE task_id = $1 AND epoch = $2 AND outcome IS NULL",
        )
        .await?;
    tx.execute(&close, &[&task, &epoch, &outcome, &now, &message, &log])
        .await?;
    Ok(())
}

/// Closes as `cancelled` the attempts of job `$1`'s live leases at `$2`
/// (run before its cancel fences them).
pub(super) const CLOSE_CANCELLED: &str = "UPDATE attempts a SET outcome = 'cancelled', ended = $2
    FROM tasks t WHERE a.job_id = $1 AND a.outcome IS NULL
      AND t.id = a.task_id AND t.epoch = a.epoch AND t.state = 'leased'";

impl PostgresStore {
    pub(super) async fn attempts(
        &self,
        job: i64,
        frame: u32,
    ) -> Result<Vec<TaskHistory>, StoreError> {
        let client = self.pool.get().await?;
        let frame = i64::from(frame);
        let tasks = client
            .query(
                "SELECT id, x, y, w, h, state, attempts, last_error, epoch FROM tasks
                 WHERE job_id = $1 AND frame = $2 ORDER BY y, x",
                &[&job, &frame],
            )
            .await?;
        let rows = client
            .query(
                "SELECT task_id, epoch, worker, started, ended, outcome, message, log,
                    wall_seconds, cpu_seconds, rmse
                 FROM attempts WHERE job_id = $1 AND frame = $2",
                &[&job, &frame],
            )
            .await?;
        let tasks = tasks
            .iter()
            .map(|t| {
                let state: String = t.get(5);
                let live_epoch = (state == "leased").then(|| t.get::<_, i64>(8));
                let history = TaskHistory {
                    task: t.get(0),
                    index: 0,
                    rect: [1, 2, 3, 4].map(|i| u32_of(t.get(i))),
                    state,
                    failures: t.get(6),
                    last_error: t.get(7),
                    attempts: Vec::new(),
                };
                (history, live_epoch)
            })
            .collect();
        let rows = rows
            .iter()
            .map(|a| AttemptRow {
                task: a.get(0),
                epoch: a.get(1),
                worker: a.get(2),
                started: a.get(3),
                ended: a.get(4),
                outcome: a.get(5),
                message: a.get(6),
                log: a.get(7),
                cost: TileCost::from_columns(a.get(8), a.get(9), a.get(10)),
            })
            .collect();
        Ok(TaskHistory::gather(tasks, rows))
    }
}
