//! The dashboard's reads on PostgreSQL (store/dashboard.rs): filtered job
//! lists, a job's timeline, the farm overview. Each is a fixed number of
//! statements on one pooled connection.

use tokio_postgres::types::ToSql;

use super::jobs::{FRAME_COLUMNS, JOB_COLUMNS, frame_from_row, job_from_row};
use super::{PostgresStore, u32_of};
use crate::store::dashboard::{
    FarmOverview, FrameTimes, JobFilter, RECENT_FRAMES, RecentFrame, WorkerCounts, WorkerPulse,
    first_minute, job_counts, tiles_per_minute,
};
use crate::store::{JobRecord, StoreError};

/// Lowers a text's ASCII letters only, as SQLite's `lower()` does, so
/// that a name filter matches the same jobs on both stores.
const ASCII_LOWER: &str =
    "translate(name, 'ABCDEFGHIJKLMNOPQRSTUVWXYZ', 'abcdefghijklmnopqrstuvwxyz')";

impl PostgresStore {
    /// Up to `limit` jobs matching `filter`, newest first, of ids below
    /// `before`, with their task counts: two statements.
    pub(super) async fn jobs_where(
        &self,
        filter: &JobFilter,
        before: Option<i64>,
        limit: usize,
    ) -> Result<Vec<JobRecord>, StoreError> {
        let client = self.pool.get().await?;
        let before = before.unwrap_or(i64::MAX);
        let limit = i64::try_from(limit).unwrap_or(i64::MAX);
        let name = filter.folded_name();
        let mut args: Vec<&(dyn ToSql + Sync)> = vec![&before, &limit];
        let mut sql = format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id < $1");
        if let Some(state) = &filter.state {
            args.push(state);
            sql += &format!(" AND state = ${}", args.len());
        }
        if let Some(name) = &name {
            args.push(name);
            sql += &format!(" AND strpos({ASCII_LOWER}, ${}) > 0", args.len());
        }
        sql += " ORDER BY id DESC LIMIT $2";
        Ok(client
            .query(&sql, &args)
            .await?
            .iter()
            .map(job_from_row)
            .collect())
    }

    pub(super) async fn overrides(&self, job: i64) -> Result<Option<String>, StoreError> {
        let client = self.pool.get().await?;
        Ok(client
            .query_opt("SELECT overrides FROM jobs WHERE id = $1", &[&job])
            .await?
            .ok_or(StoreError::NoSuchJob(job))?
            .get(0))
    }

    /// A job's frames with their dispatch position, first lease and
    /// finish: one statement (each frame's tasks and attempts through
    /// their `(job_id, frame)` indexes), and one to tell a job without
    /// frames from no job.
    pub(super) async fn timeline(&self, job: i64) -> Result<Vec<FrameTimes>, StoreError> {
        let client = self.pool.get().await?;
        let rows = client
            .query(
                &format!(
                    "SELECT {FRAME_COLUMNS}, written_at,
                        (SELECT MIN(t.rank) FROM tasks t WHERE t.job_id = frames.job_id AND t.frame = frames.frame),
                        (SELECT MIN(a.started) FROM attempts a WHERE a.job_id = frames.job_id AND a.frame = frames.frame)
                     FROM frames WHERE job_id = $1 ORDER BY frame"
                ),
                &[&job],
            )
            .await?;
        if rows.is_empty()
            && client
                .query_opt("SELECT 1 FROM jobs WHERE id = $1", &[&job])
                .await?
                .is_none()
        {
            return Err(StoreError::NoSuchJob(job));
        }
        let (mut frames, ranks): (Vec<FrameTimes>, Vec<Option<i64>>) = rows
            .iter()
            .map(|r| {
                (
                    FrameTimes {
                        record: frame_from_row(r),
                        dispatch: 0,
                        finished: r.get(13),
                        first_leased: r.get(15),
                    },
                    r.get::<_, Option<i64>>(14),
                )
            })
            .unzip();
        FrameTimes::number_dispatch(&mut frames, &ranks);
        Ok(frames)
    }

    /// The farm overview at `now`: five statements, each over an index
    /// range, the jobs' counts or the workers' table.
    pub(super) async fn farm(
        &self,
        now: f64,
        lease_seconds: f64,
    ) -> Result<FarmOverview, StoreError> {
        let client = self.pool.get().await?;
        let jobs = client
            .query("SELECT state, COUNT(*) FROM jobs GROUP BY state", &[])
            .await?
            .iter()
            .map(|r| (r.get(0), r.get(1)))
            .collect();
        // Queued tasks by their job's state, and leased ones: the jobs'
        // counts (schema 12), 9 rows a job.
        let sums: Vec<Option<i64>> = client
            .query_one(
                "SELECT ARRAY[SUM(c.queued),
                    SUM(c.queued) FILTER (WHERE j.state IN ('queued', 'running')),
                    SUM(c.leased)]::BIGINT[]
                 FROM job_counts c JOIN jobs j ON j.id = c.job_id",
                &[],
            )
            .await?
            .get(0);
        let n = |i: usize| sums.get(i).copied().flatten().unwrap_or(0);
        let (queued, runnable, leased) = (n(0), n(1), n(2));
        let lease_of: std::collections::HashMap<String, f64> = client
            .query(
                "SELECT worker, MAX(lease_expires) FROM tasks
                 WHERE state = 'leased' AND lease_expires >= $1 AND worker IS NOT NULL
                 GROUP BY worker",
                &[&now],
            )
            .await?
            .iter()
            .map(|r| (r.get(0), r.get(1)))
            .collect();
        let mut workers = WorkerCounts::default();
        for r in client
            .query(
                "SELECT name, last_seen, drain_requested, drained, quarantined IS NOT NULL FROM workers",
                &[],
            )
            .await?
        {
            let name: String = r.get(0);
            let pulse = WorkerPulse {
                last_seen: r.get(1),
                drain_requested: r.get(2),
                drained: r.get(3),
                lease_expires: lease_of.get(&name).copied(),
                quarantined: r.get(4),
            };
            let (state, left) = pulse.state(now, lease_seconds);
            workers.add(state, left);
        }
        let first = first_minute(now);
        let minutes: Vec<(i64, i64)> = client
            .query(
                "SELECT (floor(accepted_at / 60) * 60)::BIGINT, COUNT(*) FROM acceptances
                 WHERE accepted_at >= $1 GROUP BY 1",
                &[&(first as f64)],
            )
            .await?
            .iter()
            .map(|r| (r.get(0), r.get(1)))
            .collect();
        let recent_frames = client
            .query(
                "SELECT f.job_id, j.name, f.frame, f.written_at, COALESCE(f.written_generation, 0)
                 FROM frames f JOIN jobs j ON j.id = f.job_id
                 WHERE f.written_at IS NOT NULL ORDER BY f.written_at DESC LIMIT $1",
                &[&(RECENT_FRAMES as i64)],
            )
            .await?
            .iter()
            .map(|r| RecentFrame {
                job: r.get(0),
                name: r.get(1),
                frame: u32_of(r.get(2)),
                finished: r.get(3),
                generation: r.get(4),
            })
            .collect();
        Ok(FarmOverview {
            jobs: job_counts(jobs),
            queued,
            leased,
            runnable,
            workers,
            tiles_per_minute: tiles_per_minute(first, &minutes),
            recent_frames,
        })
    }
}
