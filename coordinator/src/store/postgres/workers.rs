//! Workers on PostgreSQL: recording who asks for work, listing them with
//! the task each holds and what each has done (one statement a page), and
//! asking one to drain.

use super::{PostgresStore, u32_of};
use crate::store::{
    CurrentTask, Page, RECENT_SECONDS, SeenWorker, StoreError, TileSplit, WORKER_STATS_SECONDS,
    WorkerId, WorkerRecord,
};

/// A worker's row with its latest live lease (at `$1`), a task's or a
/// check's, and its tiles since `$2`; the caller adds the `WHERE` (on
/// `w`, with `$3`) and the order. Names compare bytewise (`COLLATE "C"`),
/// as on SQLite, so pages are the same on both stores.
const WORKER_VIEW: &str = r#"SELECT w.name, w.build, w.host, w.tags, w.last_seen, w.drains,
        w.drain_requested, w.drained, w.tiles_done, w.failures, w.quarantined, w.quarantine_evidence,
        c.id, c.job_id, c.frame, c.x, c.y, c.w, c.h, c.epoch, c.since, c.lease_expires,
        c.tile, c.width, r.n, r.mean, c.is_check
    FROM workers w
    LEFT JOIN LATERAL (
        SELECT l.*, j.tile, j.width FROM (
            SELECT t.id, t.job_id, t.frame, t.x, t.y, t.w, t.h, t.epoch,
                CASE WHEN t.leased_epoch = t.epoch THEN t.leased_at END AS since,
                t.lease_expires, false AS is_check
            FROM tasks t
            WHERE t.state = 'leased' AND t.worker = w.name AND t.lease_expires >= $1
            UNION ALL
            SELECT k.id, k.job_id, k.frame, k.x, k.y, k.w, k.h, k.epoch,
                NULL::DOUBLE PRECISION, k.lease_expires, true
            FROM checks k
            WHERE k.state = 'leased' AND k.worker = w.name AND k.lease_expires >= $1) l
        JOIN jobs j ON j.id = l.job_id
        ORDER BY l.lease_expires DESC, l.id DESC LIMIT 1) c ON true
    LEFT JOIN LATERAL (
        SELECT COUNT(*) AS n, AVG(a.wall_seconds) AS mean FROM acceptances a
        WHERE a.worker = w.name AND a.accepted_at >= $2) r ON true"#;

fn record(r: &tokio_postgres::Row) -> WorkerRecord {
    let task = r.get::<_, Option<i64>>(12).map(|task| {
        let rect = [15, 16, 17, 18].map(|i| u32_of(r.get(i)));
        let split = TileSplit::from_column(u32_of(r.get(22)));
        CurrentTask {
            task,
            job: r.get(13),
            frame: u32_of(r.get(14)),
            rect,
            tile: split.tile_index(u32_of(r.get(23)), rect[0], rect[1]),
            epoch: r.get(19),
            since: r.get(20),
            lease_expires: r.get(21),
            check: r.get(26),
        }
    });
    WorkerRecord {
        name: r.get(0),
        build: r.get(1),
        host: r.get(2),
        tags: r.get(3),
        last_seen: r.get(4),
        drains: r.get(5),
        drain_requested: r.get(6),
        drained: r.get(7),
        tiles_done: r.get(8),
        failures: r.get(9),
        task,
        recent_tiles: r.get(24),
        recent_seconds_per_tile: r.get(25),
        quarantined: r.get(10),
        quarantine_evidence: r.get(11),
    }
}

impl PostgresStore {
    pub(super) async fn worker_seen(
        &self,
        worker: WorkerId<'_>,
        now: f64,
    ) -> Result<(), StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(
                "INSERT INTO workers (name, build, last_seen, tags, host, drains)
                 VALUES ($1, $2, $3, $4, $5, $6)
                 ON CONFLICT (name) DO UPDATE SET build = EXCLUDED.build, tags = EXCLUDED.tags,
                    host = EXCLUDED.host, drains = EXCLUDED.drains,
                    last_seen = GREATEST(workers.last_seen, EXCLUDED.last_seen)",
            )
            .await?;
        client
            .execute(
                &statement,
                &[
                    &worker.name,
                    &worker.build,
                    &now,
                    &worker.tags,
                    &worker.host,
                    &worker.drains,
                ],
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

    pub(super) async fn workers(
        &self,
        page: Page<'_>,
        now: f64,
    ) -> Result<Vec<WorkerRecord>, StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(&format!(
                r#"{WORKER_VIEW} WHERE $3::TEXT IS NULL OR w.name COLLATE "C" > $3
                   ORDER BY w.name COLLATE "C" LIMIT $4"#
            ))
            .await?;
        let limit = i64::try_from(page.limit).unwrap_or(i64::MAX);
        let rows = client
            .query(
                &statement,
                &[&now, &(now - WORKER_STATS_SECONDS), &page.after, &limit],
            )
            .await?;
        Ok(rows.iter().map(record).collect())
    }

    pub(super) async fn worker(
        &self,
        name: &str,
        now: f64,
    ) -> Result<Option<WorkerRecord>, StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(&format!("{WORKER_VIEW} WHERE w.name = $3"))
            .await?;
        let row = client
            .query_opt(&statement, &[&now, &(now - WORKER_STATS_SECONDS), &name])
            .await?;
        Ok(row.as_ref().map(record))
    }

    pub(super) async fn request_drain(&self, name: &str, now: f64) -> Result<(), StoreError> {
        let client = self.pool.get().await?;
        let asked = client
            .execute(
                "UPDATE workers SET drain_requested = COALESCE(drain_requested, $2) WHERE name = $1",
                &[&name, &now],
            )
            .await?;
        if asked == 0 {
            return Err(StoreError::NoSuchWorker(name.to_string()));
        }
        Ok(())
    }
}
