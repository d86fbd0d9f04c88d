//! Checks on PostgreSQL ([`crate::store::check`]): the same decisions as
//! the embedded store's, with checks claimed `FOR UPDATE SKIP LOCKED` so
//! replicas leasing at once take different ones.

use deadpool_postgres::Transaction;

use super::{PostgresStore, announce, jobs, transaction, u32_of};
use crate::store::check::{
    CheckEnd, CheckLease, Disagreement, MAX_CHECK_ATTEMPTS, MAX_QUEUED_CHECKS, NewCheck, Verdict,
    Verification, decide, evidence,
};
use crate::store::{Lease, StoreError, WorkerId};

/// Leases the first queued check worker `$1` (of build `$2`, with tags
/// `$3`) may render, until `$4` with secret `$5`: not of its own tile nor
/// one it rendered in round 1, of a job on its build that is not
/// cancelled, whose tags it has; oldest first.
const PICK_CHECK: &str = "WITH pick AS (
        SELECT c.id FROM checks c JOIN jobs j ON j.id = c.job_id
        WHERE c.state = 'queued' AND c.origin <> $1 AND (c.exclude IS NULL OR c.exclude <> $1)
          AND j.build = $2 AND j.state <> 'cancelled' AND j.requires <@ $3::TEXT[]
        ORDER BY c.id LIMIT 1 FOR UPDATE OF c SKIP LOCKED)
    UPDATE checks c SET state = 'leased', epoch = c.epoch + 1, worker = $1, lease_expires = $4,
        lease_secret = $5
    FROM pick WHERE c.id = pick.id
    RETURNING c.id, c.job_id, c.frame,
        (SELECT f.time FROM frames f WHERE f.job_id = c.job_id AND f.frame = c.frame),
        c.x, c.y, c.w, c.h, c.epoch";

/// Returns lapsed check leases to the queue inside `tx`, counting the
/// attempt; how many. A lease lapsing for the last time is left to
/// [`drop_lapsed`], which the sweep runs, so that every drop is counted
/// by the replica that makes it.
pub(super) async fn expire(tx: &Transaction<'_>, now: f64) -> Result<usize, StoreError> {
    let n = tx
        .execute(
            "UPDATE checks SET attempts = attempts + 1, worker = NULL, lease_expires = NULL,
                state = 'queued'
             WHERE state = 'leased' AND lease_expires < $1 AND attempts + 1 < $2",
            &[&now, &MAX_CHECK_ATTEMPTS],
        )
        .await?;
    Ok(n as usize)
}

/// Drops the checks whose lease lapsed for the [`MAX_CHECK_ATTEMPTS`]th
/// time, inside `tx`; how many.
async fn drop_lapsed(tx: &Transaction<'_>, now: f64) -> Result<usize, StoreError> {
    let n = tx
        .execute(
            "UPDATE checks SET attempts = attempts + 1, worker = NULL, lease_expires = NULL,
                state = 'done', outcome = 'dropped', ended = $1
             WHERE state = 'leased' AND lease_expires < $1 AND attempts + 1 >= $2",
            &[&now, &MAX_CHECK_ATTEMPTS],
        )
        .await?;
    Ok(n as usize)
}

/// Whether `worker` is quarantined.
pub(super) async fn quarantined(tx: &Transaction<'_>, worker: &str) -> Result<bool, StoreError> {
    Ok(tx
        .query_opt(
            "SELECT quarantined IS NOT NULL FROM workers WHERE name = $1",
            &[&worker],
        )
        .await?
        .is_some_and(|r| r.get(0)))
}

/// Leases the next check `worker` may render, inside `tx`.
pub(super) async fn lease(
    tx: &Transaction<'_>,
    worker: WorkerId<'_>,
    now: f64,
    seconds: f64,
) -> Result<Option<Lease>, StoreError> {
    let secret = crate::store::model::lease_secret();
    let pick = tx.prepare_cached(PICK_CHECK).await?;
    let row = tx
        .query_opt(
            &pick,
            &[
                &worker.name,
                &worker.build,
                &worker.tags,
                &(now + seconds),
                &secret,
            ],
        )
        .await?;
    Ok(row.map(|r| Lease {
        task: r.get(0),
        job: r.get(1),
        frame: u32_of(r.get(2)),
        time: r.get(3),
        rect: [4, 5, 6, 7].map(|i| u32_of(r.get(i))),
        epoch: r.get(8),
        secret,
    }))
}

/// Quarantines `worker` inside `tx` (nothing if it already is): its
/// leases are fenced, and every frame holding one of its accepted tiles
/// in a job that can still use it is rendered again and flagged
/// `suspect`. How many frames were requeued, and their jobs.
async fn quarantine(
    tx: &Transaction<'_>,
    worker: &str,
    why: &str,
    now: f64,
) -> Result<(usize, Vec<i64>), StoreError> {
    let marked = tx
        .execute(
            "INSERT INTO workers (name, build, last_seen, quarantined, quarantine_evidence)
             VALUES ($1, '', 0, $2, $3)
             ON CONFLICT (name) DO UPDATE SET quarantined = excluded.quarantined,
                quarantine_evidence = excluded.quarantine_evidence
             WHERE workers.quarantined IS NULL",
            &[&worker, &now, &why],
        )
        .await?;
    if marked == 0 {
        return Ok((0, Vec::new()));
    }
    tx.execute(
        "UPDATE attempts a SET outcome = 'cancelled', ended = $2,
            message = 'the worker was quarantined'
         FROM tasks t
         WHERE a.outcome IS NULL AND t.id = a.task_id AND t.epoch = a.epoch
           AND t.state = 'leased' AND t.worker = $1",
        &[&worker, &now],
    )
    .await?;
    tx.execute(
        "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL
         WHERE state = 'leased' AND worker = $1",
        &[&worker],
    )
    .await?;
    tx.execute(
        "UPDATE checks SET state = 'queued', worker = NULL, lease_expires = NULL
         WHERE state = 'leased' AND worker = $1",
        &[&worker],
    )
    .await?;
    let frames = tx
        .query(
            "SELECT DISTINCT t.job_id, t.frame, j.state FROM acceptances a
               JOIN tasks t ON t.id = a.task_id AND t.epoch = a.epoch AND t.state = 'done'
               JOIN jobs j ON j.id = t.job_id
             WHERE a.worker = $1 AND j.state IN ('queued', 'running', 'paused', 'done')
             ORDER BY t.job_id, t.frame",
            &[&worker],
        )
        .await?;
    let mut queued = 0;
    for row in &frames {
        let (job, frame, state): (i64, i64, String) = (row.get(0), row.get(1), row.get(2));
        queued += jobs::requeue_frame(tx, job, u32_of(frame), now).await?;
        tx.execute(
            "UPDATE frames SET suspect = true WHERE job_id = $1 AND frame = $2",
            &[&job, &frame],
        )
        .await?;
        if state != "paused" {
            tx.execute(jobs::RESUME, &[&job]).await?;
        }
    }
    announce(tx, queued).await?;
    let mut jobs: Vec<i64> = frames.iter().map(|r| r.get(0)).collect();
    jobs.dedup();
    Ok((frames.len(), jobs))
}

/// A leased check's row, as [`PostgresStore::end_check`] reads it.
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

impl PostgresStore {
    pub(super) async fn add_check(&self, check: &NewCheck) -> Result<bool, StoreError> {
        transaction!(self, |tx| {
            let queued: i64 = tx
                .query_one(
                    "SELECT COUNT(*) FROM checks c JOIN jobs j ON j.id = c.job_id
                     WHERE c.state = 'queued' AND j.state <> 'cancelled'",
                    &[],
                )
                .await?
                .get(0);
            if queued >= MAX_QUEUED_CHECKS {
                false
            } else {
                insert(&tx, check, (1, None, None)).await?;
                announce(&tx, 1).await?;
                true
            }
        })
    }

    pub(super) async fn check_lease(
        &self,
        check: i64,
        epoch: i64,
    ) -> Result<Option<CheckLease>, StoreError> {
        let client = self.pool.get().await?;
        let row = client
            .query_opt(
                "SELECT c.id, c.job_id, c.frame, c.x, c.y, c.w, c.h, j.width, j.height, c.epoch,
                    COALESCE(c.worker, ''), c.lease_secret, c.state = 'leased' AND c.epoch = $2
                 FROM checks c JOIN jobs j ON j.id = c.job_id WHERE c.id = $1",
                &[&check, &epoch],
            )
            .await?;
        Ok(row.map(|r| CheckLease {
            check: r.get(0),
            job: r.get(1),
            frame: u32_of(r.get(2)),
            rect: [3, 4, 5, 6].map(|i| u32_of(r.get(i))),
            size: (u32_of(r.get(7)), u32_of(r.get(8))),
            epoch: r.get(9),
            worker: r.get(10),
            secret: r.get(11),
            live: r.get(12),
        }))
    }

    pub(super) async fn check_heartbeat(
        &self,
        check: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<bool, StoreError> {
        let client = self.pool.get().await?;
        client
            .query_opt(
                "UPDATE checks c SET lease_expires = $3
                 WHERE c.id = $1 AND c.epoch = $2 AND c.state = 'leased'
                 RETURNING EXISTS (SELECT 1 FROM workers w
                                   WHERE w.name = c.worker AND w.drain_requested IS NOT NULL)",
                &[&check, &epoch, &(now + seconds)],
            )
            .await?
            .map(|r| r.get(0))
            .ok_or(StoreError::Stale { task: check, epoch })
    }

    pub(super) async fn end_check(
        &self,
        check: i64,
        epoch: i64,
        end: &CheckEnd,
        now: f64,
    ) -> Result<Option<Verdict>, StoreError> {
        transaction!(self, |tx| {
            let row = tx
                .query_opt(
                    "SELECT job_id, task_id, frame, x, y, w, h, parent, origin, expected,
                        COALESCE(worker, ''), attempts
                     FROM checks WHERE id = $1 AND epoch = $2 AND state = 'leased' FOR UPDATE",
                    &[&check, &epoch],
                )
                .await?
                .ok_or(StoreError::Stale { task: check, epoch })?;
            let row = Row {
                job: row.get(0),
                task: row.get(1),
                frame: u32_of(row.get(2)),
                rect: [3, 4, 5, 6].map(|i| u32_of(row.get(i))),
                parent: row.get(7),
                origin: row.get(8),
                expected: row.get(9),
                worker: row.get(10),
                attempts: row.get(11),
            };
            match end {
                CheckEnd::Released | CheckEnd::Failed => {
                    let attempts = row.attempts + i64::from(matches!(end, CheckEnd::Failed));
                    let dropped = attempts >= MAX_CHECK_ATTEMPTS;
                    tx.execute(
                        "UPDATE checks SET worker = NULL, lease_expires = NULL, attempts = $2,
                            state = CASE WHEN $3::BOOLEAN THEN 'done' ELSE 'queued' END,
                            outcome = CASE WHEN $3::BOOLEAN THEN 'dropped' ELSE NULL END,
                            ended = CASE WHEN $3::BOOLEAN THEN $4::DOUBLE PRECISION END
                         WHERE id = $1",
                        &[&check, &attempts, &dropped, &now],
                    )
                    .await?;
                    announce(&tx, usize::from(!dropped)).await?;
                    dropped.then_some(Verdict::Dropped)
                }
                CheckEnd::Rendered(digest) => Some(judge(&tx, check, &row, digest, now).await?),
            }
        })
    }

    pub(super) async fn drop_lapsed_checks(&self, now: f64) -> Result<usize, StoreError> {
        transaction!(self, |tx| { drop_lapsed(&tx, now).await? })
    }

    pub(super) async fn checks_pending(&self) -> Result<i64, StoreError> {
        let client = self.pool.get().await?;
        let row = client
            .query_one("SELECT COUNT(*) FROM checks WHERE state != 'done'", &[])
            .await?;
        Ok(row.get(0))
    }

    pub(super) async fn verification(&self, job: i64) -> Result<Verification, StoreError> {
        let client = self.pool.get().await?;
        let mut v = Verification::default();
        for r in client
            .query(
                "SELECT round, outcome, COUNT(*) FROM checks WHERE job_id = $1
                 GROUP BY round, outcome",
                &[&job],
            )
            .await?
        {
            let outcome: Option<String> = r.get(1);
            v.add(r.get(0), outcome.as_deref(), r.get(2));
        }
        v.suspect_frames = client
            .query_one(
                "SELECT COUNT(*) FROM frames WHERE job_id = $1 AND suspect",
                &[&job],
            )
            .await?
            .get(0);
        Ok(v)
    }

    pub(super) async fn lift_quarantine(&self, name: &str) -> Result<bool, StoreError> {
        let client = self.pool.get().await?;
        // The old value, from before the update (a self-join on the key).
        let row = client
            .query_opt(
                "UPDATE workers w SET quarantined = NULL, quarantine_evidence = NULL
                 FROM workers old WHERE old.name = w.name AND w.name = $1
                 RETURNING old.quarantined IS NOT NULL",
                &[&name],
            )
            .await?
            .ok_or_else(|| StoreError::NoSuchWorker(name.to_owned()))?;
        Ok(row.get(0))
    }
}

/// Records check `check`'s render `digest` and acts on the verdict.
async fn judge(
    tx: &Transaction<'_>,
    check: i64,
    row: &Row,
    digest: &str,
    now: f64,
) -> Result<Verdict, StoreError> {
    let disagreement = match row.parent {
        Some(parent) => {
            let r = tx
                .query_one(
                    "SELECT origin, expected, COALESCE(worker, ''), COALESCE(digest, '')
                     FROM checks WHERE id = $1",
                    &[&parent],
                )
                .await?;
            Some(Disagreement {
                origin: r.get(0),
                expected: r.get(1),
                verifier: r.get(2),
                found: r.get(3),
            })
        }
        None => None,
    };
    let mut verdict = decide(&row.expected, digest, disagreement.as_ref());
    // The check keeps its worker: the evidence, and round 2's exclusion.
    tx.execute(
        "UPDATE checks SET state = 'done', lease_expires = NULL, digest = $2, outcome = $3,
            ended = $4
         WHERE id = $1",
        &[&check, &digest, &verdict.as_str(), &now],
    )
    .await?;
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
            insert(tx, &third, (2, Some(check), Some(&row.worker))).await?;
            announce(tx, 1).await?;
        }
        Verdict::Convicted { worker, requeued } => {
            let d = disagreement.as_ref().expect("only round 2 convicts");
            let why = evidence(
                (row.job, row.frame, row.rect),
                d,
                (&row.worker, digest),
                worker,
            );
            let (frames, jobs) = quarantine(tx, worker, &why, now).await?;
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
/// not go to, for round 2).
async fn insert(
    tx: &Transaction<'_>,
    c: &NewCheck,
    (round, parent, exclude): (i64, Option<i64>, Option<&str>),
) -> Result<(), StoreError> {
    let [x, y, w, h] = c.rect.map(i64::from);
    tx.execute(
        "INSERT INTO checks (job_id, task_id, frame, x, y, w, h, round, parent, origin,
            expected, exclude, state, created)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, 'queued', $13)",
        &[
            &c.job,
            &c.task,
            &i64::from(c.frame),
            &x,
            &y,
            &w,
            &h,
            &round,
            &parent,
            &c.origin,
            &c.expected,
            &exclude,
            &c.now,
        ],
    )
    .await?;
    Ok(())
}
