//! Tiles on PostgreSQL: accepting one (task done, frame sums, acceptance
//! record and, for a frame's last tile, its assembly claim, in one
//! transaction), the frames waiting for assembly, and the farm's recent
//! activity.

use dusk_renderer::ErrorSums;

use super::leases::LIVE;
use super::{PostgresStore, transaction, u32_of};
use crate::store::{
    ASSEMBLY_CLAIM_SECONDS, Acceptance, Accepted, AcceptedBy, Acceptor, DoneTile, PendingFrame,
    RECENT_SECONDS, SeenWorker, StoreError, TaskPlace, TileReport, WorkerId,
};

impl PostgresStore {
    pub(super) async fn task_place(&self, task: i64) -> Result<TaskPlace, StoreError> {
        let client = self.pool.get().await?;
        let row = client
            .query_opt(
                "SELECT t.id, t.job_id, t.frame, t.x, t.y, t.w, t.h, j.width, j.height
                 FROM tasks t JOIN jobs j ON j.id = t.job_id WHERE t.id = $1",
                &[&task],
            )
            .await?
            .ok_or(StoreError::NoSuchTask(task))?;
        Ok(TaskPlace {
            task: row.get(0),
            job: row.get(1),
            frame: u32_of(row.get(2)),
            rect: [3, 4, 5, 6].map(|i| u32_of(row.get(i))),
            size: (u32_of(row.get(7)), u32_of(row.get(8))),
        })
    }

    pub(super) async fn check_live(&self, task: i64, epoch: i64) -> Result<(), StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(&format!("SELECT 1 FROM tasks t, jobs j WHERE {LIVE}"))
            .await?;
        match client.query_opt(&statement, &[&task, &epoch]).await? {
            Some(_) => Ok(()),
            None => Err(StoreError::Stale { task, epoch }),
        }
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
        transaction!(self, |tx| {
            let done = tx
                .prepare_cached(&format!(
                    "WITH live AS (SELECT t.id, t.job_id, t.frame, t.worker FROM tasks t, jobs j
                                   WHERE {LIVE} FOR UPDATE OF t)
                     UPDATE tasks SET state = 'done', worker = NULL, lease_expires = NULL
                     FROM live WHERE tasks.id = live.id
                     RETURNING live.job_id, live.frame, live.worker"
                ))
                .await?;
            let row = tx
                .query_opt(&done, &[&task, &epoch])
                .await?
                .ok_or(StoreError::Stale { task, epoch })?;
            let (job, frame): (i64, i64) = (row.get(0), row.get(1));
            let worker: String = row.get::<_, Option<String>>(2).unwrap_or_default();
            let record = tx
                .prepare_cached(
                    "INSERT INTO acceptances (task_id, epoch, job_id, worker, replica, accepted_at)
                     VALUES ($1, $2, $3, $4, $5, $6)",
                )
                .await?;
            tx.execute(
                &record,
                &[&task, &epoch, &job, &worker, &by.replica, &by.now],
            )
            .await?;
            let sums = tx
                .prepare_cached(
                    "SELECT variance, pixels, passes, tiles_done, tiles_total FROM frames
                     WHERE job_id = $1 AND frame = $2 FOR UPDATE",
                )
                .await?;
            let row = tx.query_one(&sums, &[&job, &frame]).await?;
            let variance: String = row.get(0);
            let total = ErrorSums {
                variance: variance.parse().unwrap_or(0),
                pixels: u64::try_from(row.get::<_, i64>(1)).unwrap_or(0),
                passes: u32_of(row.get(2)),
            } + report.error;
            let (tiles_done, tiles_total): (i64, i64) = (row.get::<_, i64>(3) + 1, row.get(4));
            let complete = tiles_done == tiles_total;
            let update = tx
                .prepare_cached(
                    "UPDATE frames SET tiles_done = $3, wall_seconds = wall_seconds + $4,
                        cpu_seconds = cpu_seconds + $5, variance = $6, pixels = $7, passes = $8,
                        assembly_replica = CASE WHEN $9 THEN $10 ELSE assembly_replica END,
                        assembly_expires = CASE WHEN $9 THEN $11 ELSE assembly_expires END
                     WHERE job_id = $1 AND frame = $2",
                )
                .await?;
            tx.execute(
                &update,
                &[
                    &job,
                    &frame,
                    &tiles_done,
                    &report.wall_seconds,
                    &report.cpu_seconds,
                    &total.variance.to_string(),
                    &i64::try_from(total.pixels).unwrap_or(i64::MAX),
                    &i64::from(total.passes),
                    &complete,
                    &by.replica,
                    &(by.now + ASSEMBLY_CLAIM_SECONDS),
                ],
            )
            .await?;
            AcceptedBy {
                accepted: Accepted {
                    job,
                    frame: u32_of(frame),
                    frame_complete: complete,
                },
                worker,
            }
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
                     RETURNING f.job_id, f.frame, j.width, j.height",
                    &[&replica, &now, &(now + ASSEMBLY_CLAIM_SECONDS), &own],
                )
                .await?;
            let mut pending: Vec<PendingFrame> = rows
                .iter()
                .map(|r| PendingFrame {
                    job: r.get(0),
                    frame: u32_of(r.get(1)),
                    size: (u32_of(r.get(2)), u32_of(r.get(3))),
                })
                .collect();
            pending.sort_unstable_by_key(|p| (p.job, p.frame));
            pending
        })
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

    pub(super) async fn worker_seen(
        &self,
        worker: WorkerId<'_>,
        now: f64,
    ) -> Result<(), StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(
                "INSERT INTO workers (name, build, last_seen, tags) VALUES ($1, $2, $3, $4)
                 ON CONFLICT (name) DO UPDATE SET build = EXCLUDED.build, tags = EXCLUDED.tags,
                    last_seen = GREATEST(workers.last_seen, EXCLUDED.last_seen)",
            )
            .await?;
        client
            .execute(
                &statement,
                &[&worker.name, &worker.build, &now, &worker.tags],
            )
            .await?;
        Ok(())
    }

    pub(super) async fn recent_workers(&self, now: f64) -> Result<Vec<SeenWorker>, StoreError> {
        let client = self.pool.get().await?;
        let rows = client
            .query(
                "SELECT name, build, tags, last_seen FROM workers WHERE last_seen >= $1 ORDER BY name",
                &[&(now - RECENT_SECONDS)],
            )
            .await?;
        Ok(rows
            .iter()
            .map(|r| SeenWorker {
                name: r.get(0),
                build: r.get(1),
                tags: r.get(2),
                last_seen: r.get(3),
            })
            .collect())
    }
}
