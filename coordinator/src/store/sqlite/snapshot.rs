//! Every row out of SQLite, and rows into it (for `migrate`).

use rusqlite::{OptionalExtension, TransactionBehavior, params};

use super::SqliteQueue;
use crate::store::StoreError;
use crate::store::snapshot::{
    AcceptanceRow, FailureRow, FrameRow, ImportCounts, JobRow, Snapshot, TaskRow,
};

impl SqliteQueue {
    pub fn export(&self) -> Result<Snapshot, StoreError> {
        let db = &self.db;
        let jobs = db
            .prepare(
                "SELECT id, name, priority, state, error, max_attempts, created, scene, width, height, tile, build, client_token, requires,
                    started, ended, overrides
                 FROM jobs ORDER BY id",
            )?
            .query_map([], |r| {
                Ok(JobRow {
                    id: r.get(0)?,
                    name: r.get(1)?,
                    priority: r.get(2)?,
                    state: r.get(3)?,
                    error: r.get(4)?,
                    max_attempts: r.get(5)?,
                    created: r.get(6)?,
                    scene: r.get(7)?,
                    width: r.get(8)?,
                    height: r.get(9)?,
                    tile: r.get(10)?,
                    build: r.get(11)?,
                    client_token: r.get(12)?,
                    requires: super::tags_of(&r.get::<_, String>(13)?),
                    started: r.get(14)?,
                    ended: r.get(15)?,
                    overrides: r.get(16)?,
                })
            })?
            .collect::<Result<_, _>>()?;
        let frames = db
            .prepare(
                "SELECT job_id, frame, time, tiles_total, tiles_done, wall_seconds, cpu_seconds, variance,
                    pixels, passes, written, assembly_replica, assembly_expires, generation,
                    written_generation, written_at
                 FROM frames ORDER BY job_id, frame",
            )?
            .query_map([], |r| {
                Ok(FrameRow {
                    job_id: r.get(0)?,
                    frame: r.get(1)?,
                    time: r.get(2)?,
                    tiles_total: r.get(3)?,
                    tiles_done: r.get(4)?,
                    wall_seconds: r.get(5)?,
                    cpu_seconds: r.get(6)?,
                    variance: r.get(7)?,
                    pixels: r.get(8)?,
                    passes: r.get(9)?,
                    written: r.get(10)?,
                    assembly_replica: r.get(11)?,
                    assembly_expires: r.get(12)?,
                    generation: r.get(13)?,
                    written_generation: r.get(14)?,
                    written_at: r.get(15)?,
                })
            })?
            .collect::<Result<_, _>>()?;
        let tasks = db
            .prepare(
                "SELECT id, job_id, frame, x, y, w, h, rank, state, epoch, worker, lease_expires, attempts, last_error
                 FROM tasks ORDER BY id",
            )?
            .query_map([], |r| {
                Ok(TaskRow {
                    id: r.get(0)?,
                    job_id: r.get(1)?,
                    frame: r.get(2)?,
                    rect: [r.get(3)?, r.get(4)?, r.get(5)?, r.get(6)?],
                    rank: r.get(7)?,
                    state: r.get(8)?,
                    epoch: r.get(9)?,
                    worker: r.get(10)?,
                    lease_expires: r.get(11)?,
                    attempts: r.get(12)?,
                    last_error: r.get(13)?,
                })
            })?
            .collect::<Result<_, _>>()?;
        let failures = db
            .prepare("SELECT task_id, job_id, worker FROM failures ORDER BY task_id, worker")?
            .query_map([], |r| {
                Ok(FailureRow {
                    task_id: r.get(0)?,
                    job_id: r.get(1)?,
                    worker: r.get(2)?,
                })
            })?
            .collect::<Result<_, _>>()?;
        let acceptances = db
            .prepare(
                "SELECT task_id, epoch, job_id, worker, replica, accepted_at FROM acceptances
                 ORDER BY task_id, epoch",
            )?
            .query_map([], |r| {
                Ok(AcceptanceRow {
                    task_id: r.get(0)?,
                    epoch: r.get(1)?,
                    job_id: r.get(2)?,
                    worker: r.get(3)?,
                    replica: r.get(4)?,
                    accepted_at: r.get(5)?,
                })
            })?
            .collect::<Result<_, _>>()?;
        // AUTOINCREMENT keeps the highest id ever given in sqlite_sequence.
        let highest: i64 = db
            .query_row(
                "SELECT seq FROM sqlite_sequence WHERE name = 'jobs'",
                [],
                |r| r.get(0),
            )
            .optional()?
            .unwrap_or(0);
        Ok(Snapshot {
            jobs,
            frames,
            tasks,
            failures,
            acceptances,
            next_job_id: highest + 1,
        })
    }

    pub fn import(&mut self, s: &Snapshot) -> Result<ImportCounts, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let mut counts = ImportCounts::default();
        let mut new = std::collections::BTreeSet::new();
        for j in &s.jobs {
            let inserted = tx.execute(
                "INSERT OR IGNORE INTO jobs (id, name, priority, state, error, max_attempts, created, scene, width, height, tile, build, client_token, requires,
                    started, ended, overrides)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17)",
                params![j.id, j.name, j.priority, j.state, j.error, j.max_attempts, j.created, j.scene, j.width, j.height, j.tile, j.build, j.client_token, super::tags_json(&j.requires),
                    j.started, j.ended, j.overrides],
            )?;
            if inserted == 1 {
                new.insert(j.id);
                counts.copied += 1;
            } else {
                counts.present += 1;
            }
        }
        for f in s.frames.iter().filter(|f| new.contains(&f.job_id)) {
            tx.execute(
                "INSERT INTO frames (job_id, frame, time, tiles_total, tiles_done, wall_seconds, cpu_seconds, variance, pixels, passes, written, assembly_replica, assembly_expires, generation, written_generation, written_at)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16)",
                params![f.job_id, f.frame, f.time, f.tiles_total, f.tiles_done, f.wall_seconds, f.cpu_seconds, f.variance, f.pixels, f.passes, f.written, f.assembly_replica, f.assembly_expires, f.generation, f.written_generation, f.written_at],
            )?;
        }
        for t in s.tasks.iter().filter(|t| new.contains(&t.job_id)) {
            let [x, y, w, h] = t.rect;
            tx.execute(
                "INSERT INTO tasks (id, job_id, frame, x, y, w, h, rank, state, epoch, worker, lease_expires, attempts, last_error)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14)",
                params![t.id, t.job_id, t.frame, x, y, w, h, t.rank, t.state, t.epoch, t.worker, t.lease_expires, t.attempts, t.last_error],
            )?;
        }
        for f in s.failures.iter().filter(|f| new.contains(&f.job_id)) {
            tx.execute(
                "INSERT INTO failures (task_id, job_id, worker) VALUES (?1, ?2, ?3)",
                params![f.task_id, f.job_id, f.worker],
            )?;
        }
        for a in s.acceptances.iter().filter(|a| new.contains(&a.job_id)) {
            tx.execute(
                "INSERT INTO acceptances (task_id, epoch, job_id, worker, replica, accepted_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
                params![a.task_id, a.epoch, a.job_id, a.worker, a.replica, a.accepted_at],
            )?;
        }
        tx.execute(
            "UPDATE sqlite_sequence SET seq = MAX(seq, ?1) WHERE name = 'jobs'",
            params![s.next_job_id - 1],
        )?;
        tx.commit()?;
        Ok(counts)
    }
}
