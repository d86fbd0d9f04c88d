//! Every row out of PostgreSQL, and rows into it (for `migrate`): array
//! inserts in one transaction, ids kept, the id sequences moved past them.

use std::collections::BTreeSet;

use super::PostgresStore;
use crate::store::StoreError;
use crate::store::snapshot::{
    AcceptanceRow, FailureRow, FrameRow, ImportCounts, JobRow, Snapshot, TaskRow,
};

impl PostgresStore {
    pub(super) async fn export(&self) -> Result<Snapshot, StoreError> {
        let client = self.pool.get().await?;
        let jobs = client
            .query(
                "SELECT id, name, priority, state, error, max_attempts, created, scene, width, height, tile, build, client_token, requires,
                    started, ended, overrides
                 FROM jobs ORDER BY id",
                &[],
            )
            .await?
            .iter()
            .map(|r| JobRow {
                id: r.get(0),
                name: r.get(1),
                priority: r.get(2),
                state: r.get(3),
                error: r.get(4),
                max_attempts: r.get(5),
                created: r.get(6),
                scene: r.get(7),
                width: r.get(8),
                height: r.get(9),
                tile: r.get(10),
                build: r.get(11),
                client_token: r.get(12),
                requires: r.get(13),
                started: r.get(14),
                ended: r.get(15),
                overrides: r.get(16),
            })
            .collect();
        let frames = client
            .query(
                "SELECT job_id, frame, time, tiles_total, tiles_done, wall_seconds, cpu_seconds, variance,
                    pixels, passes, written, assembly_replica, assembly_expires, generation,
                    written_generation, written_at
                 FROM frames ORDER BY job_id, frame",
                &[],
            )
            .await?
            .iter()
            .map(|r| FrameRow {
                job_id: r.get(0),
                frame: r.get(1),
                time: r.get(2),
                tiles_total: r.get(3),
                tiles_done: r.get(4),
                wall_seconds: r.get(5),
                cpu_seconds: r.get(6),
                variance: r.get(7),
                pixels: r.get(8),
                passes: r.get(9),
                written: r.get(10),
                assembly_replica: r.get(11),
                assembly_expires: r.get(12),
                generation: r.get(13),
                written_generation: r.get(14),
                written_at: r.get(15),
            })
            .collect();
        let tasks = client
            .query(
                "SELECT id, job_id, frame, x, y, w, h, rank, state, epoch, worker, lease_expires, attempts, last_error
                 FROM tasks ORDER BY id",
                &[],
            )
            .await?
            .iter()
            .map(|r| TaskRow {
                id: r.get(0),
                job_id: r.get(1),
                frame: r.get(2),
                rect: [r.get(3), r.get(4), r.get(5), r.get(6)],
                rank: r.get(7),
                state: r.get(8),
                epoch: r.get(9),
                worker: r.get(10),
                lease_expires: r.get(11),
                attempts: r.get(12),
                last_error: r.get(13),
            })
            .collect();
        let failures = client
            .query(
                "SELECT task_id, job_id, worker FROM failures ORDER BY task_id, worker",
                &[],
            )
            .await?
            .iter()
            .map(|r| FailureRow {
                task_id: r.get(0),
                job_id: r.get(1),
                worker: r.get(2),
            })
            .collect();
        let acceptances = client
            .query(
                "SELECT task_id, epoch, job_id, worker, replica, accepted_at FROM acceptances
                 ORDER BY task_id, epoch",
                &[],
            )
            .await?
            .iter()
            .map(|r| AcceptanceRow {
                task_id: r.get(0),
                epoch: r.get(1),
                job_id: r.get(2),
                worker: r.get(3),
                replica: r.get(4),
                accepted_at: r.get(5),
            })
            .collect();
        let sequence: String = client
            .query_one("SELECT pg_get_serial_sequence('jobs', 'id')", &[])
            .await?
            .get(0);
        let row = client
            .query_one(
                &format!("SELECT last_value, is_called FROM {sequence}"),
                &[],
            )
            .await?;
        let (last, called): (i64, bool) = (row.get(0), row.get(1));
        let next_job_id = if called { last + 1 } else { last };
        Ok(Snapshot {
            jobs,
            frames,
            tasks,
            failures,
            acceptances,
            next_job_id,
        })
    }

    pub(super) async fn import(&self, s: &Snapshot) -> Result<ImportCounts, StoreError> {
        let mut client = self.pool.get().await?;
        let tx = client.transaction().await?;
        let ids: Vec<i64> = s.jobs.iter().map(|j| j.id).collect();
        let present: BTreeSet<i64> = tx
            .query("SELECT id FROM jobs WHERE id = ANY($1)", &[&ids])
            .await?
            .iter()
            .map(|r| r.get(0))
            .collect();
        let new: Vec<&JobRow> = s.jobs.iter().filter(|j| !present.contains(&j.id)).collect();
        let is_new: BTreeSet<i64> = new.iter().map(|j| j.id).collect();
        for j in &new {
            tx.execute(
                "INSERT INTO jobs (id, name, priority, state, error, max_attempts, created, scene, width, height, tile, build, client_token, requires,
                    started, ended, overrides)
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17)",
                &[&j.id, &j.name, &j.priority, &j.state, &j.error, &j.max_attempts, &j.created, &j.scene, &j.width, &j.height, &j.tile, &j.build, &j.client_token, &j.requires,
                    &j.started, &j.ended, &j.overrides],
            )
            .await?;
        }
        let frames: Vec<&FrameRow> = s
            .frames
            .iter()
            .filter(|f| is_new.contains(&f.job_id))
            .collect();
        for chunk in frames.chunks(10_000) {
            let col = |f: fn(&FrameRow) -> i64| chunk.iter().map(|r| f(r)).collect::<Vec<i64>>();
            let floats = |f: fn(&FrameRow) -> f64| chunk.iter().map(|r| f(r)).collect::<Vec<f64>>();
            let variance: Vec<&str> = chunk.iter().map(|r| r.variance.as_str()).collect();
            let written: Vec<bool> = chunk.iter().map(|r| r.written).collect();
            let replica: Vec<Option<&str>> = chunk
                .iter()
                .map(|r| r.assembly_replica.as_deref())
                .collect();
            let expires: Vec<Option<f64>> = chunk.iter().map(|r| r.assembly_expires).collect();
            let written_generation: Vec<Option<i64>> =
                chunk.iter().map(|r| r.written_generation).collect();
            let written_at: Vec<Option<f64>> = chunk.iter().map(|r| r.written_at).collect();
            tx.execute(
                "INSERT INTO frames (job_id, frame, time, tiles_total, tiles_done, wall_seconds, cpu_seconds, variance, pixels, passes, written, assembly_replica, assembly_expires, generation, written_generation, written_at)
                 SELECT * FROM UNNEST($1::BIGINT[], $2::BIGINT[], $3::FLOAT8[], $4::BIGINT[], $5::BIGINT[], $6::FLOAT8[], $7::FLOAT8[],
                                      $8::TEXT[], $9::BIGINT[], $10::BIGINT[], $11::BOOL[], $12::TEXT[], $13::FLOAT8[],
                                      $14::BIGINT[], $15::BIGINT[], $16::FLOAT8[])",
                &[
                    &col(|r| r.job_id), &col(|r| r.frame), &floats(|r| r.time), &col(|r| r.tiles_total),
                    &col(|r| r.tiles_done), &floats(|r| r.wall_seconds), &floats(|r| r.cpu_seconds),
                    &variance, &col(|r| r.pixels), &col(|r| r.passes), &written, &replica, &expires,
                    &col(|r| r.generation), &written_generation, &written_at,
                ],
            )
            .await?;
        }
        let tasks: Vec<&TaskRow> = s
            .tasks
            .iter()
            .filter(|t| is_new.contains(&t.job_id))
            .collect();
        for chunk in tasks.chunks(10_000) {
            let col = |f: fn(&TaskRow) -> i64| chunk.iter().map(|r| f(r)).collect::<Vec<i64>>();
            let state: Vec<&str> = chunk.iter().map(|r| r.state.as_str()).collect();
            let worker: Vec<Option<&str>> = chunk.iter().map(|r| r.worker.as_deref()).collect();
            let expires: Vec<Option<f64>> = chunk.iter().map(|r| r.lease_expires).collect();
            let error: Vec<Option<&str>> = chunk.iter().map(|r| r.last_error.as_deref()).collect();
            tx.execute(
                "INSERT INTO tasks (id, job_id, frame, x, y, w, h, rank, state, epoch, worker, lease_expires, attempts, last_error)
                 SELECT * FROM UNNEST($1::BIGINT[], $2::BIGINT[], $3::BIGINT[], $4::BIGINT[], $5::BIGINT[], $6::BIGINT[], $7::BIGINT[],
                                      $8::BIGINT[], $9::TEXT[], $10::BIGINT[], $11::TEXT[], $12::FLOAT8[], $13::BIGINT[], $14::TEXT[])",
                &[
                    &col(|r| r.id), &col(|r| r.job_id), &col(|r| r.frame), &col(|r| r.rect[0]), &col(|r| r.rect[1]),
                    &col(|r| r.rect[2]), &col(|r| r.rect[3]), &col(|r| r.rank), &state, &col(|r| r.epoch),
                    &worker, &expires, &col(|r| r.attempts), &error,
                ],
            )
            .await?;
        }
        for f in s.failures.iter().filter(|f| is_new.contains(&f.job_id)) {
            tx.execute(
                "INSERT INTO failures (task_id, job_id, worker) VALUES ($1, $2, $3)",
                &[&f.task_id, &f.job_id, &f.worker],
            )
            .await?;
        }
        let accepted: Vec<&AcceptanceRow> = s
            .acceptances
            .iter()
            .filter(|a| is_new.contains(&a.job_id))
            .collect();
        for chunk in accepted.chunks(10_000) {
            let col =
                |f: fn(&AcceptanceRow) -> i64| chunk.iter().map(|r| f(r)).collect::<Vec<i64>>();
            let worker: Vec<&str> = chunk.iter().map(|r| r.worker.as_str()).collect();
            let replica: Vec<&str> = chunk.iter().map(|r| r.replica.as_str()).collect();
            let at: Vec<f64> = chunk.iter().map(|r| r.accepted_at).collect();
            tx.execute(
                "INSERT INTO acceptances (task_id, epoch, job_id, worker, replica, accepted_at)
                 SELECT * FROM UNNEST($1::BIGINT[], $2::BIGINT[], $3::BIGINT[], $4::TEXT[], $5::TEXT[], $6::FLOAT8[])",
                &[&col(|r| r.task_id), &col(|r| r.epoch), &col(|r| r.job_id), &worker, &replica, &at],
            )
            .await?;
        }
        // New jobs and tasks get ids past the copied ones (and past every
        // id the source ever gave).
        tx.batch_execute(&format!(
            "SELECT setval(pg_get_serial_sequence('jobs', 'id'), GREATEST((SELECT COALESCE(MAX(id), 0) FROM jobs), {}));
             SELECT setval(pg_get_serial_sequence('tasks', 'id'), GREATEST((SELECT COALESCE(MAX(id), 0) FROM tasks), 1));",
            (s.next_job_id - 1).max(1)
        ))
        .await?;
        tx.commit().await?;
        Ok(ImportCounts {
            copied: new.len(),
            present: present.len(),
        })
    }
}
