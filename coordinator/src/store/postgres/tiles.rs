//! Tiles on PostgreSQL: accepting one (task done, frame sums, acceptance
//! record and, for a frame's last tile, its assembly claim, in one
//! transaction), the frames waiting for assembly, and a job's recent
//! rate.

use super::{PostgresStore, transaction, u32_of};
use crate::store::{
    ASSEMBLY_CLAIM_SECONDS, Acceptance, Accepted, AcceptedBy, Acceptor, DoneTile, PendingFrame,
    RECENT_SECONDS, Standing, StoreError, TaskPlace, TileReport, UploadTarget,
};

/// Accepts task `$1`'s tile under lease `$2`, in one statement (so one
/// round trip and one commit): the task is done if the lease is live
/// (locked, so a second upload under it waits, then finds it done and
/// changes nothing), its acceptance is recorded, and its report is added
/// to its frame: times `$3`, `$4`, the error sums `$5` (a u128 in decimal,
/// added as `numeric`, so exactly), `$6`, `$7`, and for the frame's last
/// tile the assembly claim for replica `$8` until `$10`; the worker's tile
/// count goes up by one. The frame's row
/// is updated by increment, which PostgreSQL re-applies to the newest row
/// when another tile of the frame committed first. Answers the job, the
/// frame, its tiles done and total, and the worker; no row if the lease
/// is not live.
const ACCEPT: &str = "WITH live AS (
        SELECT t.id, t.job_id, t.frame, t.worker FROM tasks t, jobs j
        WHERE t.id = $1 AND t.epoch = $2 AND t.state = 'leased'
          AND j.id = t.job_id AND j.state IN ('queued', 'running', 'paused')
        FOR UPDATE OF t),
    done AS (
        UPDATE tasks SET state = 'done', worker = NULL, lease_expires = NULL
        FROM live WHERE tasks.id = live.id),
    record AS (
        INSERT INTO acceptances (task_id, epoch, job_id, worker, replica, accepted_at, wall_seconds)
        SELECT live.id, $2, live.job_id, COALESCE(live.worker, ''), $8, $9, $3 FROM live),
    counted AS (
        UPDATE workers w SET tiles_done = w.tiles_done + 1 FROM live WHERE w.name = live.worker),
    closed AS (
        UPDATE attempts a SET outcome = 'done', ended = $9, log = $11,
            wall_seconds = $3, cpu_seconds = $4, rmse = $12
        FROM live WHERE a.task_id = live.id AND a.epoch = $2 AND a.outcome IS NULL)
    UPDATE frames f SET tiles_done = f.tiles_done + 1,
        wall_seconds = f.wall_seconds + $3, cpu_seconds = f.cpu_seconds + $4,
        variance = (f.variance::numeric + $5::text::numeric)::text,
        pixels = f.pixels + $6, passes = GREATEST(f.passes, $7),
        assembly_replica = CASE WHEN f.tiles_done + 1 = f.tiles_total THEN $8
            ELSE f.assembly_replica END,
        assembly_expires = CASE WHEN f.tiles_done + 1 = f.tiles_total THEN $10
            ELSE f.assembly_expires END
    FROM live WHERE f.job_id = live.job_id AND f.frame = live.frame
    RETURNING f.job_id, f.frame, f.tiles_done, f.tiles_total, live.worker";

impl PostgresStore {
    pub(super) async fn upload_target(
        &self,
        task: i64,
        epoch: i64,
    ) -> Result<UploadTarget, StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(
                "SELECT t.id, t.job_id, t.frame, t.x, t.y, t.w, t.h, j.width, j.height,
                    t.epoch = $2 AND t.state = 'leased' AND j.state IN ('queued', 'running', 'paused'),
                    t.epoch = $2 AND t.state = 'done', f.generation
                 FROM tasks t JOIN jobs j ON j.id = t.job_id
                   JOIN frames f ON f.job_id = t.job_id AND f.frame = t.frame
                 WHERE t.id = $1",
            )
            .await?;
        let row = client
            .query_opt(&statement, &[&task, &epoch])
            .await?
            .ok_or(StoreError::NoSuchTask(task))?;
        let place = TaskPlace {
            task: row.get(0),
            job: row.get(1),
            frame: u32_of(row.get(2)),
            rect: [3, 4, 5, 6].map(|i| u32_of(row.get(i))),
            size: (u32_of(row.get(7)), u32_of(row.get(8))),
            generation: row.get(11),
        };
        let standing = match (row.get(9), row.get(10)) {
            (true, _) => Standing::Live,
            (_, true) => Standing::Accepted,
            _ => Standing::Stale,
        };
        Ok(UploadTarget { place, standing })
    }

    pub(super) async fn accepted_under(&self, task: i64, epoch: i64) -> Result<bool, StoreError> {
        let client = self.pool.get().await?;
        Ok(client
            .query_opt(
                "SELECT 1 FROM tasks WHERE id = $1 AND epoch = $2 AND state = 'done'",
                &[&task, &epoch],
            )
            .await?
            .is_some())
    }

    pub(super) async fn accept_tile(
        &self,
        task: i64,
        epoch: i64,
        report: &TileReport,
        by: Acceptor<'_>,
    ) -> Result<AcceptedBy, StoreError> {
        let variance = report.error.variance.to_string();
        let pixels = i64::try_from(report.error.pixels).unwrap_or(i64::MAX);
        let passes = i64::from(report.error.passes);
        let claim_expires = by.now + ASSEMBLY_CLAIM_SECONDS;
        let variance = &variance;
        let row = self
            .retrying(|client| async move {
                let accept = client.prepare_cached(ACCEPT).await?;
                let row = client
                    .query_opt(
                        &accept,
                        &[
                            &task,
                            &epoch,
                            &report.wall_seconds,
                            &report.cpu_seconds,
                            variance,
                            &pixels,
                            &passes,
                            &by.replica,
                            &by.now,
                            &claim_expires,
                            &report.log,
                            &report.error.rmse(),
                        ],
                    )
                    .await?;
                Ok(row)
            })
            .await?
            .ok_or(StoreError::Stale { task, epoch })?;
        let (tiles_done, tiles_total): (i64, i64) = (row.get(2), row.get(3));
        Ok(AcceptedBy {
            accepted: Accepted {
                job: row.get(0),
                frame: u32_of(row.get(1)),
                frame_complete: tiles_done == tiles_total,
            },
            worker: row.get::<_, Option<String>>(4).unwrap_or_default(),
        })
    }

    pub(super) async fn done_tiles(
        &self,
        job: i64,
        frame: u32,
    ) -> Result<Vec<DoneTile>, StoreError> {
        let client = self.pool.get().await?;
        let rows = client
            .query(
                "SELECT id, epoch, x, y, w, h FROM tasks
                 WHERE job_id = $1 AND frame = $2 AND state = 'done' ORDER BY id",
                &[&job, &i64::from(frame)],
            )
            .await?;
        Ok(rows
            .iter()
            .map(|r| DoneTile {
                task: r.get(0),
                epoch: r.get(1),
                rect: [2, 3, 4, 5].map(|i| u32_of(r.get(i))),
            })
            .collect())
    }

    pub(super) async fn acceptances(&self, job: i64) -> Result<Vec<Acceptance>, StoreError> {
        let client = self.pool.get().await?;
        let rows = client
            .query(
                "SELECT task_id, epoch, worker, replica, accepted_at FROM acceptances
                 WHERE job_id = $1 ORDER BY task_id, epoch",
                &[&job],
            )
            .await?;
        Ok(rows
            .iter()
            .map(|r| Acceptance {
                task: r.get(0),
                epoch: r.get(1),
                worker: r.get(2),
                replica: r.get(3),
                accepted_at: r.get(4),
            })
            .collect())
    }

    pub(super) async fn claim_pending_frames(
        &self,
        replica: &str,
        now: f64,
        own: bool,
    ) -> Result<Vec<PendingFrame>, StoreError> {
        transaction!(self, |tx| {
            let rows = tx
                .query(
                    "WITH pending AS (
                        SELECT job_id, frame FROM frames
                        WHERE NOT written AND tiles_done = tiles_total
                          AND (assembly_expires IS NULL OR assembly_expires < $2
                               OR ($4 AND assembly_replica = $1))
                        FOR UPDATE SKIP LOCKED)
                     UPDATE frames f SET assembly_replica = $1, assembly_expires = $3
                     FROM pending p, jobs j
                     WHERE f.job_id = p.job_id AND f.frame = p.frame AND j.id = f.job_id
                     RETURNING f.job_id, f.frame, j.width, j.height, f.generation",
                    &[&replica, &now, &(now + ASSEMBLY_CLAIM_SECONDS), &own],
                )
                .await?;
            let mut pending: Vec<PendingFrame> = rows
                .iter()
                .map(|r| PendingFrame {
                    job: r.get(0),
                    frame: u32_of(r.get(1)),
                    size: (u32_of(r.get(2)), u32_of(r.get(3))),
                    generation: r.get(4),
                })
                .collect();
            pending.sort_unstable_by_key(|p| (p.job, p.frame));
            pending
        })
    }

    pub(super) async fn tiles_per_second_of(
        &self,
        jobs: &[i64],
        now: f64,
    ) -> Result<Vec<f64>, StoreError> {
        let client = self.pool.get().await?;
        let rows = client
            .query(
                "SELECT job_id, COUNT(*), MIN(accepted_at) FROM acceptances
                 WHERE job_id = ANY($1) AND accepted_at >= $2 GROUP BY job_id",
                &[&jobs, &(now - RECENT_SECONDS)],
            )
            .await?;
        let by_job: std::collections::HashMap<i64, (i64, Option<f64>)> = rows
            .iter()
            .map(|r| (r.get(0), (r.get(1), r.get(2))))
            .collect();
        Ok(jobs
            .iter()
            .map(|j| {
                let (n, first) = by_job.get(j).copied().unwrap_or((0, None));
                crate::store::rate(n, first, now)
            })
            .collect())
    }

    pub(super) async fn tiles_per_second(&self, job: i64, now: f64) -> Result<f64, StoreError> {
        let client = self.pool.get().await?;
        let row = client
            .query_one(
                "SELECT COUNT(*), MIN(accepted_at) FROM acceptances WHERE job_id = $1 AND accepted_at >= $2",
                &[&job, &(now - RECENT_SECONDS)],
            )
            .await?;
        Ok(crate::store::rate(row.get(0), row.get(1), now))
    }
}
