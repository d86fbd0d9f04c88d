//! Workers: recording who asks for work, listing them with the task each
//! holds and what each has done, and asking one to drain.

use rusqlite::{OptionalExtension, params};

use super::{SqliteQueue, tags_json, tags_of};
use crate::store::{
    CurrentTask, RECENT_SECONDS, SeenWorker, StoreError, TileSplit, WORKER_STATS_SECONDS, WorkerId,
    WorkerRecord,
};

/// A worker's row with its latest live task lease and check lease (at
/// `?1`) and its tiles since `?2`; the caller adds the `WHERE` (on `w`)
/// and the order. [`record`] shows the later of the two leases.
const WORKER_VIEW: &str = "SELECT w.name, w.build, w.host, w.tags, w.last_seen, w.drains,
        w.drain_requested, w.drained, w.tiles_done, w.failures, w.quarantined, w.quarantine_evidence,
        t.id, t.job_id, t.frame, t.x, t.y, t.w, t.h, t.epoch,
        CASE WHEN t.leased_epoch = t.epoch THEN t.leased_at END, t.lease_expires,
        j.tile, j.width,
        (SELECT COUNT(*) FROM acceptances a WHERE a.worker = w.name AND a.accepted_at >= ?2),
        (SELECT AVG(a.wall_seconds) FROM acceptances a
         WHERE a.worker = w.name AND a.accepted_at >= ?2),
        k.id, k.job_id, k.frame, k.x, k.y, k.w, k.h, k.epoch, NULL, k.lease_expires,
        kj.tile, kj.width
    FROM workers w
    LEFT JOIN tasks t ON t.id = (
        SELECT l.id FROM tasks l
        WHERE l.state = 'leased' AND l.worker = w.name AND l.lease_expires >= ?1
        ORDER BY l.lease_expires DESC, l.id DESC LIMIT 1)
    LEFT JOIN jobs j ON j.id = t.job_id
    LEFT JOIN checks k ON k.id = (
        SELECT l.id FROM checks l
        WHERE l.state = 'leased' AND l.worker = w.name AND l.lease_expires >= ?1
        ORDER BY l.lease_expires DESC, l.id DESC LIMIT 1)
    LEFT JOIN jobs kj ON kj.id = k.job_id";

/// The live lease in [`WORKER_VIEW`]'s columns from `at` on (task, job,
/// frame, rect, epoch, since, lease expiry, the job's tile split and
/// width): a task's, or a check's.
fn lease_at(
    r: &rusqlite::Row<'_>,
    at: usize,
    check: bool,
) -> rusqlite::Result<Option<CurrentTask>> {
    let Some(task) = r.get::<_, Option<i64>>(at)? else {
        return Ok(None);
    };
    let rect = [
        r.get(at + 3)?,
        r.get(at + 4)?,
        r.get(at + 5)?,
        r.get(at + 6)?,
    ];
    let split = TileSplit::from_column(r.get(at + 10)?);
    Ok(Some(CurrentTask {
        task,
        job: r.get(at + 1)?,
        frame: r.get(at + 2)?,
        rect,
        tile: split.tile_index(r.get(at + 11)?, rect[0], rect[1]),
        epoch: r.get(at + 7)?,
        since: r.get(at + 8)?,
        lease_expires: r.get(at + 9)?,
        check,
    }))
}

fn record(r: &rusqlite::Row<'_>) -> rusqlite::Result<WorkerRecord> {
    // The later of its task's and its check's lease (a task's on a tie).
    let task = match (lease_at(r, 12, false)?, lease_at(r, 26, true)?) {
        (Some(t), Some(c)) if c.lease_expires > t.lease_expires => Some(c),
        (Some(t), _) => Some(t),
        (None, c) => c,
    };
    Ok(WorkerRecord {
        name: r.get(0)?,
        build: r.get(1)?,
        host: r.get(2)?,
        tags: tags_of(&r.get::<_, String>(3)?),
        last_seen: r.get(4)?,
        drains: r.get(5)?,
        drain_requested: r.get(6)?,
        drained: r.get(7)?,
        tiles_done: r.get(8)?,
        failures: r.get(9)?,
        task,
        recent_tiles: r.get(24)?,
        recent_seconds_per_tile: r.get(25)?,
        quarantined: r.get(10)?,
        quarantine_evidence: r.get(11)?,
    })
}

impl SqliteQueue {
    /// Records that a worker asked for work.
    pub fn worker_seen(&mut self, worker: WorkerId<'_>, now: f64) -> Result<(), StoreError> {
        self.db.execute(
            "INSERT INTO workers (name, build, last_seen, tags, host, drains)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6)
             ON CONFLICT (name) DO UPDATE SET build = excluded.build, tags = excluded.tags,
                host = excluded.host, drains = excluded.drains,
                last_seen = MAX(last_seen, excluded.last_seen)",
            params![
                worker.name,
                worker.build,
                now,
                tags_json(worker.tags),
                worker.host,
                worker.drains
            ],
        )?;
        Ok(())
    }

    /// The workers seen recently, by name.
    pub fn recent_workers(&self, now: f64) -> Result<Vec<SeenWorker>, StoreError> {
        let mut q = self.db.prepare(
            "SELECT name, build, tags, last_seen FROM workers WHERE last_seen >= ?1 ORDER BY name",
        )?;
        let rows = q.query_map(params![now - RECENT_SECONDS], |r| {
            Ok(SeenWorker {
                name: r.get(0)?,
                build: r.get(1)?,
                tags: tags_of(&r.get::<_, String>(2)?),
                last_seen: r.get(3)?,
            })
        })?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// Up to `limit` workers named after `after` (bytewise), by name.
    pub fn workers(
        &self,
        after: Option<&str>,
        limit: usize,
        now: f64,
    ) -> Result<Vec<WorkerRecord>, StoreError> {
        let mut q = self.db.prepare_cached(&format!(
            "{WORKER_VIEW} WHERE ?3 IS NULL OR w.name > ?3 ORDER BY w.name LIMIT ?4"
        ))?;
        let limit = i64::try_from(limit).unwrap_or(i64::MAX);
        let rows = q.query_map(
            params![now, now - WORKER_STATS_SECONDS, after, limit],
            record,
        )?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// One worker, if it was ever seen.
    pub fn worker(&self, name: &str, now: f64) -> Result<Option<WorkerRecord>, StoreError> {
        let mut q = self
            .db
            .prepare_cached(&format!("{WORKER_VIEW} WHERE w.name = ?3"))?;
        Ok(
            q.query_row(params![now, now - WORKER_STATS_SECONDS, name], record)
                .optional()?,
        )
    }

    /// Asks a worker to drain.
    pub fn request_drain(&mut self, name: &str, now: f64) -> Result<(), StoreError> {
        let asked = self.db.execute(
            "UPDATE workers SET drain_requested = COALESCE(drain_requested, ?2) WHERE name = ?1",
            params![name, now],
        )?;
        if asked == 0 {
            return Err(StoreError::NoSuchWorker(name.to_string()));
        }
        Ok(())
    }
}
