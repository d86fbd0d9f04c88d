//! The dashboard's reads on SQLite (store/dashboard.rs): filtered job
//! lists, a job's timeline, the farm overview; and the end time the
//! transactions that end a job record.

use rusqlite::{OptionalExtension, params, params_from_iter};

use super::SqliteQueue;
use super::jobs::{FRAME_COLUMNS, frame_from_row};
use crate::store::dashboard::{
    FarmOverview, FrameTimes, JobFilter, RECENT_FRAMES, RecentFrame, WorkerCounts, WorkerPulse,
    first_minute, job_counts, tiles_per_minute,
};
use crate::store::{JobRecord, StoreError};

/// Records that the caller's transaction ended `job` at `at`.
pub(super) fn ended(tx: &rusqlite::Transaction<'_>, job: i64, at: f64) -> Result<(), StoreError> {
    tx.execute("UPDATE jobs SET ended = ?2 WHERE id = ?1", params![job, at])?;
    Ok(())
}

impl SqliteQueue {
    /// Up to `limit` jobs that match `filter`, newest first, of ids below
    /// `before`: with a state, a range of `jobs_by_state`; a name is
    /// compared on the rows that range (or the table, newest first) gives,
    /// until the page is full.
    pub fn jobs_where(
        &self,
        filter: &JobFilter,
        before: Option<i64>,
        limit: usize,
    ) -> Result<Vec<JobRecord>, StoreError> {
        let mut sql = String::from("SELECT id FROM jobs WHERE id < ?1");
        let mut args: Vec<rusqlite::types::Value> = vec![
            before.unwrap_or(i64::MAX).into(),
            i64::try_from(limit).unwrap_or(i64::MAX).into(),
        ];
        if let Some(state) = &filter.state {
            args.push(state.clone().into());
            sql += &format!(" AND state = ?{}", args.len());
        }
        if let Some(name) = filter.folded_name() {
            args.push(name.into());
            // lower() folds ASCII letters only, as the filter says.
            sql += &format!(" AND instr(lower(name), ?{}) > 0", args.len());
        }
        sql += " ORDER BY id DESC LIMIT ?2";
        let ids: Vec<i64> = self
            .db
            .prepare(&sql)?
            .query_map(params_from_iter(args), |r| r.get(0))?
            .collect::<Result<_, _>>()?;
        // SQLite is in-process: a read a job costs no round trip.
        ids.into_iter().map(|id| self.job(id)).collect()
    }

    /// The overrides a job was submitted with (`None` before schema 8).
    pub fn overrides(&self, job: i64) -> Result<Option<String>, StoreError> {
        self.db
            .query_row(
                "SELECT overrides FROM jobs WHERE id = ?1",
                params![job],
                |r| r.get(0),
            )
            .optional()?
            .ok_or(StoreError::NoSuchJob(job))
    }

    /// A job's frames in frame order with their dispatch position, first
    /// lease and finish: one statement (each frame's tasks and attempts
    /// through their `(job_id, frame)` indexes).
    pub fn timeline(&self, job: i64) -> Result<Vec<FrameTimes>, StoreError> {
        self.job_state(job)?;
        let mut q = self.db.prepare(&format!(
            "SELECT {FRAME_COLUMNS}, written_at,
                (SELECT MIN(t.rank) FROM tasks t WHERE t.job_id = frames.job_id AND t.frame = frames.frame),
                (SELECT MIN(a.started) FROM attempts a WHERE a.job_id = frames.job_id AND a.frame = frames.frame)
             FROM frames WHERE job_id = ?1 ORDER BY frame"
        ))?;
        let rows = q.query_map(params![job], |r| {
            let record = frame_from_row(r)?;
            Ok((
                FrameTimes {
                    record,
                    dispatch: 0,
                    finished: r.get(13)?,
                    first_leased: r.get(15)?,
                },
                r.get::<_, Option<i64>>(14)?,
            ))
        })?;
        let (mut frames, ranks): (Vec<FrameTimes>, Vec<Option<i64>>) =
            rows.collect::<Result<Vec<_>, _>>()?.into_iter().unzip();
        FrameTimes::number_dispatch(&mut frames, &ranks);
        Ok(frames)
    }

    /// The farm overview at `now`: five statements, each over an index
    /// range, the jobs' counts or the workers' table.
    pub fn farm(&self, now: f64, lease_seconds: f64) -> Result<FarmOverview, StoreError> {
        let db = &self.db;
        let jobs = db
            .prepare("SELECT state, COUNT(*) FROM jobs GROUP BY state")?
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
            .collect::<Result<_, _>>()?;
        // Queued tasks by their job's state, and leased ones: the jobs'
        // counts (schema 12), a row a job.
        let (queued, runnable, leased) = db.query_row(
            "SELECT IFNULL(SUM(c.queued), 0),
                IFNULL(SUM(CASE WHEN j.state IN ('queued', 'running') THEN c.queued END), 0),
                IFNULL(SUM(c.leased), 0)
             FROM job_counts c JOIN jobs j ON j.id = c.job_id",
            [],
            |r| {
                let n = |i| r.get::<_, i64>(i);
                Ok((n(0)?, n(1)?, n(2)?))
            },
        )?;
        let leases: Vec<(String, f64)> = db
            .prepare(
                "SELECT worker, MAX(lease_expires) FROM tasks
                 WHERE state = 'leased' AND lease_expires >= ?1 AND worker IS NOT NULL
                 GROUP BY worker",
            )?
            .query_map(params![now], |r| Ok((r.get(0)?, r.get(1)?)))?
            .collect::<Result<_, _>>()?;
        let lease_of: std::collections::HashMap<String, f64> = leases.into_iter().collect();
        let mut workers = WorkerCounts::default();
        {
            let mut q =
                db.prepare("SELECT name, last_seen, drain_requested, drained, quarantined IS NOT NULL FROM workers")?;
            let mut rows = q.query([])?;
            while let Some(r) = rows.next()? {
                let name: String = r.get(0)?;
                let pulse = WorkerPulse {
                    last_seen: r.get(1)?,
                    drain_requested: r.get(2)?,
                    drained: r.get(3)?,
                    lease_expires: lease_of.get(&name).copied(),
                    quarantined: r.get(4)?,
                };
                let (state, left) = pulse.state(now, lease_seconds);
                workers.add(state, left);
            }
        }
        let first = first_minute(now);
        let minutes: Vec<(i64, i64)> = db
            .prepare(
                "SELECT CAST(accepted_at / 60 AS INTEGER) * 60, COUNT(*) FROM acceptances
                 WHERE accepted_at >= ?1 GROUP BY 1",
            )?
            .query_map(params![first as f64], |r| Ok((r.get(0)?, r.get(1)?)))?
            .collect::<Result<_, _>>()?;
        let recent_frames = db
            .prepare(
                "SELECT f.job_id, j.name, f.frame, f.written_at, COALESCE(f.written_generation, 0)
                 FROM frames f JOIN jobs j ON j.id = f.job_id
                 WHERE f.written_at IS NOT NULL ORDER BY f.written_at DESC LIMIT ?1",
            )?
            .query_map(params![RECENT_FRAMES as i64], |r| {
                Ok(RecentFrame {
                    job: r.get(0)?,
                    name: r.get(1)?,
                    frame: r.get(2)?,
                    finished: r.get(3)?,
                    generation: r.get(4)?,
                })
            })?
            .collect::<Result<_, _>>()?;
        Ok(FarmOverview {
            jobs: job_counts(jobs),
            queued,
            runnable,
            leased,
            workers,
            tiles_per_minute: tiles_per_minute(first, &minutes),
            recent_frames,
        })
    }
}
