//! Checks on SQLite ([`crate::store::check`]): sampling accepted tiles,
//! leasing them to another worker, comparing the renders, and
//! quarantining the worker a third render convicts.

use rusqlite::{OptionalExtension, Transaction, TransactionBehavior, params};

use super::{SqliteQueue, jobs};
use crate::store::check::{
    CHECK_BASE, CheckEnd, CheckLease, Disagreement, MAX_CHECK_ATTEMPTS, MAX_QUEUED_CHECKS,
    NewCheck, Verdict, Verification, decide, evidence,
};
use crate::store::{Lease, StoreError, WorkerId};

/// The first queued check worker `?1` (of build `?2`, with tags `?3`)
/// may render: not of its own tile nor one it rendered in round 1, of a
/// job on its build that is not cancelled, whose tags it has. Oldest
/// first; a walk of `checks_by_state`, at most [`MAX_QUEUED_CHECKS`] long.
const NEXT_CHECK: &str = "SELECT c.id, c.job_id, c.frame, c.x, c.y, c.w, c.h, c.epoch, f.time
     FROM checks c JOIN jobs j ON j.id = c.job_id
       JOIN frames f ON f.job_id = c.job_id AND f.frame = c.frame
     WHERE c.state = 'queued' AND c.origin != ?1 AND (c.exclude IS NULL OR c.exclude != ?1)
       AND j.build = ?2 AND j.state != 'cancelled'
       AND NOT EXISTS (SELECT 1 FROM json_each(j.requires) r
                       WHERE r.value NOT IN (SELECT value FROM json_each(?3)))
     ORDER BY c.id LIMIT 1";

/// Returns lapsed check leases to the queue inside `tx`, counting the
/// attempt; how many. A lease lapsing for the last time is left to
/// [`drop_lapsed`], which the sweep runs, so that every drop is counted
/// by the replica that makes it.
pub(super) fn expire(tx: &Transaction<'_>, now: f64) -> rusqlite::Result<usize> {
    tx.execute(
        "UPDATE checks SET attempts = attempts + 1, worker = NULL, lease_expires = NULL,
            state = 'queued'
         WHERE state = 'leased' AND lease_expires < ?1 AND attempts + 1 < ?2",
        params![now, MAX_CHECK_ATTEMPTS],
    )
}

/// Drops the checks whose lease lapsed for the [`MAX_CHECK_ATTEMPTS`]th
/// time, inside `tx`; how many.
fn drop_lapsed(tx: &Transaction<'_>, now: f64) -> rusqlite::Result<usize> {
    tx.execute(
        "UPDATE checks SET attempts = attempts + 1, worker = NULL, lease_expires = NULL,
            state = 'done', outcome = 'dropped', ended = ?1
         WHERE state = 'leased' AND lease_expires < ?1 AND attempts + 1 >= ?2",
        params![now, MAX_CHECK_ATTEMPTS],
    )
}

/// Whether `worker` is quarantined.
pub(super) fn quarantined(tx: &Transaction<'_>, worker: &str) -> rusqlite::Result<bool> {
    Ok(tx
        .query_row(
            "SELECT quarantined IS NOT NULL FROM workers WHERE name = ?1",
            params![worker],
            |r| r.get(0),
        )
        .optional()?
        .unwrap_or(false))
}

/// Leases the next check `worker` may render, inside `tx`.
pub(super) fn lease(
    tx: &Transaction<'_>,
    worker: WorkerId<'_>,
    now: f64,
    seconds: f64,
) -> Result<Option<Lease>, StoreError> {
    let found = tx
        .query_row(
            NEXT_CHECK,
            params![worker.name, worker.build, super::tags_json(worker.tags)],
            |r| {
                Ok(Lease {
                    task: r.get(0)?,
                    job: r.get(1)?,
                    frame: r.get(2)?,
                    rect: [r.get(3)?, r.get(4)?, r.get(5)?, r.get(6)?],
                    epoch: r.get::<_, i64>(7)? + 1,
                    time: r.get(8)?,
                    secret: crate::store::model::lease_secret(),
                })
            },
        )
        .optional()?;
    if let Some(lease) = &found {
        tx.execute(
            "UPDATE checks SET state = 'leased', epoch = ?2, worker = ?3, lease_expires = ?4,
                lease_secret = ?5
             WHERE id = ?1",
            params![
                lease.task,
                lease.epoch,
                worker.name,
                now + seconds,
                lease.secret
            ],
        )?;
    }
    Ok(found)
}

/// Quarantines `worker` inside `tx` (nothing if it already is): its
/// leases are fenced, and every frame holding one of its accepted tiles
/// in a job that can still use it is rendered again and flagged
/// `suspect`. How many frames were requeued, and their jobs.
fn quarantine(
    tx: &Transaction<'_>,
    worker: &str,
    why: &str,
    now: f64,
) -> Result<(usize, Vec<i64>), StoreError> {
    let marked = tx.execute(
        "INSERT INTO workers (name, build, last_seen, quarantined, quarantine_evidence)
         VALUES (?1, '', 0, ?2, ?3)
         ON CONFLICT (name) DO UPDATE SET quarantined = excluded.quarantined,
            quarantine_evidence = excluded.quarantine_evidence
         WHERE workers.quarantined IS NULL",
        params![worker, now, why],
    )?;
    if marked == 0 {
        return Ok((0, Vec::new()));
    }
    tx.execute(
        "UPDATE attempts SET outcome = 'cancelled', ended = ?2,
            message = 'the worker was quarantined'
         WHERE outcome IS NULL AND EXISTS (
            SELECT 1 FROM tasks t WHERE t.id = attempts.task_id AND t.epoch = attempts.epoch
              AND t.state = 'leased' AND t.worker = ?1)",
        params![worker, now],
    )?;
    tx.execute(
        "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL
         WHERE state = 'leased' AND worker = ?1",
        params![worker],
    )?;
    tx.execute(
        "UPDATE checks SET state = 'queued', worker = NULL, lease_expires = NULL
         WHERE state = 'leased' AND worker = ?1",
        params![worker],
    )?;
    let frames: Vec<(i64, u32, String)> = tx
        .prepare(
            "SELECT DISTINCT t.job_id, t.frame, j.state FROM acceptances a
               JOIN tasks t ON t.id = a.task_id AND t.epoch = a.epoch AND t.state = 'done'
               JOIN jobs j ON j.id = t.job_id
             WHERE a.worker = ?1 AND j.state IN ('queued', 'running', 'paused', 'done')
             ORDER BY t.job_id, t.frame",
        )?
        .query_map(params![worker], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?
        .collect::<Result<_, _>>()?;
    for (job, frame, state) in &frames {
        jobs::requeue_frame(tx, *job, *frame, now)?;
        tx.execute(
            "UPDATE frames SET suspect = 1 WHERE job_id = ?1 AND frame = ?2",
            params![job, frame],
        )?;
        if state != "paused" {
            jobs::run_again(tx, *job)?;
        }
    }
    let mut jobs: Vec<i64> = frames.iter().map(|(job, _, _)| *job).collect();
    jobs.dedup();
    Ok((frames.len(), jobs))
}

impl SqliteQueue {
    /// Queues a check of an accepted tile unless the queue of checks is
    /// full; whether it was.
    pub fn add_check(&mut self, check: &NewCheck) -> Result<bool, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let queued: i64 = tx.query_row(
            "SELECT COUNT(*) FROM checks c JOIN jobs j ON j.id = c.job_id
             WHERE c.state = 'queued' AND j.state != 'cancelled'",
            [],
            |r| r.get(0),
        )?;
        if queued >= MAX_QUEUED_CHECKS {
            return Ok(false);
        }
        insert(&tx, check, (1, None, None))?;
        tx.commit()?;
        Ok(true)
    }

    /// A check's lease and place (`None`: no such check).
    pub fn check_lease(&self, check: i64, epoch: i64) -> Result<Option<CheckLease>, StoreError> {
        Ok(self
            .db
            .query_row(
                "SELECT c.id, c.job_id, c.frame, c.x, c.y, c.w, c.h, j.width, j.height, c.epoch,
                    COALESCE(c.worker, ''), c.lease_secret, c.state = 'leased' AND c.epoch = ?2
                 FROM checks c JOIN jobs j ON j.id = c.job_id WHERE c.id = ?1",
                params![check, epoch],
                |r| {
                    Ok(CheckLease {
                        check: r.get(0)?,
                        job: r.get(1)?,
                        frame: r.get(2)?,
                        rect: [r.get(3)?, r.get(4)?, r.get(5)?, r.get(6)?],
                        size: (r.get(7)?, r.get(8)?),
                        epoch: r.get(9)?,
                        worker: r.get(10)?,
                        secret: r.get(11)?,
                        live: r.get(12)?,
                    })
                },
            )
            .optional()?)
    }

    /// Extends a check's live lease; whether its worker is asked to drain.
    pub fn check_heartbeat(
        &mut self,
        check: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<bool, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let worker: String = tx
            .query_row(
                "SELECT worker FROM checks WHERE id = ?1 AND epoch = ?2 AND state = 'leased'",
                params![check, epoch],
                |r| r.get(0),
            )
            .optional()?
            .ok_or(StoreError::Stale { task: check, epoch })?;
        tx.execute(
            "UPDATE checks SET lease_expires = ?2 WHERE id = ?1",
            params![check, now + seconds],
        )?;
        let drain = tx
            .query_row(
                "SELECT drain_requested IS NOT NULL FROM workers WHERE name = ?1",
                params![worker],
                |r| r.get(0),
            )
            .optional()?
            .unwrap_or(false);
        tx.commit()?;
        Ok(drain)
    }

    /// Ends a check's live lease: a render is compared (queuing the third
    /// render, or quarantining the worker it convicts, in the same
    /// transaction); a release queues it again; a failure too, until
    /// [`MAX_CHECK_ATTEMPTS`] drop it.
    pub fn end_check(
        &mut self,
        check: i64,
        epoch: i64,
        end: &CheckEnd,
        now: f64,
    ) -> Result<Option<Verdict>, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let row = tx
            .query_row(
                "SELECT job_id, task_id, frame, x, y, w, h, parent, origin, expected,
                    COALESCE(worker, ''), attempts
                 FROM checks WHERE id = ?1 AND epoch = ?2 AND state = 'leased'",
                params![check, epoch],
                Row::from,
            )
            .optional()?
            .ok_or(StoreError::Stale { task: check, epoch })?;
        let verdict = match end {
            CheckEnd::Released | CheckEnd::Failed => {
                let failed = matches!(end, CheckEnd::Failed);
                let attempts = row.attempts + i64::from(failed);
                let dropped = attempts >= MAX_CHECK_ATTEMPTS;
                tx.execute(
                    "UPDATE checks SET worker = NULL, lease_expires = NULL, attempts = ?2,
                        state = CASE WHEN ?3 THEN 'done' ELSE 'queued' END,
                        outcome = CASE WHEN ?3 THEN 'dropped' ELSE NULL END,
                        ended = CASE WHEN ?3 THEN ?4 ELSE NULL END
                     WHERE id = ?1",
                    params![check, attempts, dropped, now],
                )?;
                dropped.then_some(Verdict::Dropped)
            }
            CheckEnd::Rendered(digest) => Some(judge(&tx, check, &row, digest, now)?),
        };
        tx.commit()?;
        Ok(verdict)
    }

    /// Drops the checks whose lease lapsed for the last time; how many.
    pub fn drop_lapsed_checks(&mut self, now: f64) -> Result<usize, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let dropped = drop_lapsed(&tx, now)?;
        tx.commit()?;
        Ok(dropped)
    }

    /// Checks not yet ended (queued or leased), over every job.
    pub fn checks_pending(&self) -> Result<i64, StoreError> {
        Ok(self.db.query_row(
            "SELECT COUNT(*) FROM checks WHERE state != 'done'",
            [],
            |r| r.get(0),
        )?)
    }

    /// How much of a job was verified.
    pub fn verification(&self, job: i64) -> Result<Verification, StoreError> {
        let mut v = Verification::default();
        let mut q = self.db.prepare_cached(
            "SELECT round, outcome, COUNT(*) FROM checks WHERE job_id = ?1
             GROUP BY round, outcome",
        )?;
        let rows = q.query_map(params![job], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, Option<String>>(1)?,
                r.get(2)?,
            ))
        })?;
        for row in rows {
            let (round, outcome, n) = row?;
            v.add(round, outcome.as_deref(), n);
        }
        v.suspect_frames = self.db.query_row(
            "SELECT COUNT(*) FROM frames WHERE job_id = ?1 AND suspect = 1",
            params![job],
            |r| r.get(0),
        )?;
        Ok(v)
    }

    /// Lets a quarantined worker lease again; whether it was quarantined.
    pub fn lift_quarantine(&mut self, name: &str) -> Result<bool, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let was: Option<bool> = tx
            .query_row(
                "SELECT quarantined IS NOT NULL FROM workers WHERE name = ?1",
                params![name],
                |r| r.get(0),
            )
            .optional()?;
        let was = was.ok_or_else(|| StoreError::NoSuchWorker(name.to_owned()))?;
        tx.execute(
            "UPDATE workers SET quarantined = NULL, quarantine_evidence = NULL WHERE name = ?1",
            params![name],
        )?;
        tx.commit()?;
        Ok(was)
    }
}

/// A leased check's row, as [`SqliteQueue::end_check`] reads it.
struct Row {
    job: i64,
    task: i64,
    frame: u32,
    rect: [u32; 4],
    parent: Option<i64>,
    origin: String,
    expected: String,
    worker: String,
    attempts: i64,
}

impl Row {
    fn from(r: &rusqlite::Row<'_>) -> rusqlite::Result<Self> {
        Ok(Self {
            job: r.get(0)?,
            task: r.get(1)?,
            frame: r.get(2)?,
            rect: [r.get(3)?, r.get(4)?, r.get(5)?, r.get(6)?],
            parent: r.get(7)?,
            origin: r.get(8)?,
            expected: r.get(9)?,
            worker: r.get(10)?,
            attempts: r.get(11)?,
        })
    }
}

/// Records check `check`'s render `digest` and acts on the verdict.
fn judge(
    tx: &Transaction<'_>,
    check: i64,
    row: &Row,
    digest: &str,
    now: f64,
) -> Result<Verdict, StoreError> {
    let disagreement = match row.parent {
        Some(parent) => Some(tx.query_row(
            "SELECT origin, expected, worker, digest FROM checks WHERE id = ?1",
            params![parent],
            |r| {
                Ok(Disagreement {
                    origin: r.get(0)?,
                    expected: r.get(1)?,
                    verifier: r.get::<_, Option<String>>(2)?.unwrap_or_default(),
                    found: r.get::<_, Option<String>>(3)?.unwrap_or_default(),
                })
            },
        )?),
        None => None,
    };
    let mut verdict = decide(&row.expected, digest, disagreement.as_ref());
    // The check keeps its worker: the evidence, and round 2's exclusion.
    tx.execute(
        "UPDATE checks SET state = 'done', lease_expires = NULL, digest = ?2, outcome = ?3,
            ended = ?4
         WHERE id = ?1",
        params![check, digest, verdict.as_str(), now],
    )?;
    match &mut verdict {
        Verdict::Match | Verdict::Undecided | Verdict::Dropped => {}
        Verdict::Mismatch => {
            let third = NewCheck {
                job: row.job,
                task: row.task,
                frame: row.frame,
                rect: row.rect,
                origin: row.origin.clone(),
                expected: row.expected.clone(),
                now,
            };
            insert(tx, &third, (2, Some(check), Some(&row.worker)))?;
        }
        Verdict::Convicted { worker, requeued } => {
            let d = disagreement.as_ref().expect("only round 2 convicts");
            let why = evidence(
                (row.job, row.frame, row.rect),
                d,
                (&row.worker, digest),
                worker,
            );
            let (frames, jobs) = quarantine(tx, worker, &why, now)?;
            *requeued = jobs;
            tracing::warn!(
                worker = %worker,
                job = row.job,
                frame = row.frame,
                frames,
                "worker quarantined: a third render agreed with the other worker's tile"
            );
        }
    }
    Ok(verdict)
}

/// Inserts a check of `round` (with its `parent` and the worker it must
/// not go to, for round 2); the first check ever gets [`CHECK_BASE`].
fn insert(
    tx: &Transaction<'_>,
    c: &NewCheck,
    (round, parent, exclude): (i64, Option<i64>, Option<&str>),
) -> rusqlite::Result<()> {
    tx.execute(
        "INSERT INTO checks (id, job_id, task_id, frame, x, y, w, h, round, parent, origin,
            expected, exclude, state, created)
         VALUES ((SELECT MAX(COALESCE((SELECT MAX(id) FROM checks), 0) + 1, ?14)),
            ?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, 'queued', ?13)",
        params![
            c.job, c.task, c.frame, c.rect[0], c.rect[1], c.rect[2], c.rect[3], round, parent,
            c.origin, c.expected, exclude, c.now, CHECK_BASE
        ],
    )?;
    Ok(())
}
