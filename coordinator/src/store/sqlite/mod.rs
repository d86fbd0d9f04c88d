//! The embedded store: SQLite, one coordinator.
//!
//! Every change is one `IMMEDIATE` transaction with `synchronous = FULL`
//! in WAL mode, so a killed coordinator loses nothing it acknowledged.
//! SQLite serialises writers, so the queue's checks and changes need no
//! row locks. The connection sits behind a mutex and every call runs on
//! tokio's blocking pool, since SQLite's calls (with their fsyncs) must not
//! stall the async runtime. One coordinator owns the file: at open it drops
//! the assembly claims its last run left, and finishes those frames itself
//! (a command opening it beside a running coordinator, [`Opening::Beside`],
//! leaves them).

mod attempts;
mod checks;
mod credentials;
mod dashboard;
mod deliveries;
mod events;
mod jobs;
mod leases;
mod sessions;
mod snapshot;
mod tiles;
mod workers;

use std::path::Path;
use std::sync::{Arc, Mutex};

use async_trait::async_trait;
use rusqlite::{Connection, OptionalExtension, TransactionBehavior, params};

use super::schema::{self, VERSION_TABLE};
use super::{
    Acceptance, AcceptedBy, Acceptor, AttemptResult, Delivery, DoneTile, EventPage, EventWindow,
    FrameRecord, JobRecord, Leased, NewEvent, NewJob, Opening, Page, PendingFrame, SeenWorker,
    Session, Store, StoreError, TaskCounts, TaskHistory, TileReport, UploadTarget, Waiters,
    WorkerId, WorkerRecord, Written,
};

const STORE: &str = "sqlite";

impl From<rusqlite::Error> for StoreError {
    fn from(e: rusqlite::Error) -> Self {
        // SQLITE_FULL: a write of the database, its WAL or its shared
        // memory met a full disk; the transaction was rolled back.
        if e.sqlite_error_code() == Some(rusqlite::ErrorCode::DiskFull) {
            return Self::Full {
                store: STORE,
                message: e.to_string(),
            };
        }
        Self::Database {
            store: STORE,
            message: e.to_string(),
            retry: false,
        }
    }
}

/// The queue over one SQLite connection (synchronous; [`SqliteStore`] is
/// its async face).
#[derive(Debug)]
pub struct SqliteQueue {
    db: Connection,
}

impl SqliteQueue {
    /// Opens (creating and migrating if needed) the database at `path`, as
    /// `opening` says.
    pub fn open_as(path: &Path, opening: Opening) -> Result<Self, StoreError> {
        // Private from the first byte: its WAL and shared memory follow.
        crate::private::touch(path).map_err(|e| StoreError::Database {
            store: STORE,
            message: format!("cannot create {}: {e}", path.display()),
            retry: false,
        })?;
        Self::init(Connection::open(path)?, opening)
    }

    /// A queue that lives in memory (tests).
    pub fn in_memory() -> Result<Self, StoreError> {
        Self::init(Connection::open_in_memory()?, Opening::Serve)
    }

    fn init(db: Connection, opening: Opening) -> Result<Self, StoreError> {
        db.pragma_update(None, "journal_mode", "WAL")?;
        db.pragma_update(None, "synchronous", "FULL")?;
        db.pragma_update(None, "foreign_keys", "ON")?;
        db.busy_timeout(std::time::Duration::from_secs(10))?;
        let mut queue = Self { db };
        queue.migrate()?;
        if opening == Opening::Serve {
            queue.recover()?;
        }
        Ok(queue)
    }

    /// The startup recovery of the coordinator that owns the file: the
    /// assembly claims its last run left are dropped, so that it finishes
    /// those frames itself at once. Never done beside a running
    /// coordinator ([`Opening::Beside`]), whose claims they are.
    fn recover(&mut self) -> Result<(), StoreError> {
        self.db.execute(
            "UPDATE frames SET assembly_replica = NULL, assembly_expires = NULL
             WHERE written = 0 AND assembly_expires IS NOT NULL",
            [],
        )?;
        Ok(())
    }

    /// Brings the schema to this binary's version (or refuses it).
    fn migrate(&mut self) -> Result<(), StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        tx.execute(VERSION_TABLE, [])?;
        let (mut version, compatible_from): (i64, i64) = tx
            .query_row(
                "SELECT version, compatible_from FROM dusk_schema ORDER BY version DESC LIMIT 1",
                [],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()?
            .unwrap_or((0, 0));
        if version == 0 {
            // A database from before schemas were versioned is version 1.
            let legacy: bool = tx.query_row(
                "SELECT EXISTS (SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'jobs')",
                [],
                |r| r.get(0),
            )?;
            if legacy {
                tx.execute(
                    "INSERT INTO dusk_schema VALUES (1, 1, ?1)",
                    params![crate::state::now()],
                )?;
                version = 1;
            }
        }
        for migration in schema::plan(STORE, version, compatible_from)? {
            tx.execute_batch(migration.sqlite)?;
            tx.execute(
                "INSERT INTO dusk_schema VALUES (?1, ?2, ?3)",
                params![
                    migration.version,
                    migration.compatible_from,
                    crate::state::now()
                ],
            )?;
        }
        tx.commit()?;
        Ok(())
    }

    /// Returns expired leases to the queue; how many.
    pub fn expire(&mut self, now: f64) -> Result<usize, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        attempts::close_lapsed(&tx, now)?;
        let expired = tx.execute(
            "UPDATE tasks SET state = 'queued', worker = NULL, lease_expires = NULL
             WHERE state = 'leased' AND lease_expires < ?1",
            params![now],
        )? + checks::expire(&tx, now)?;
        tx.commit()?;
        Ok(expired)
    }

    /// Task counts by state over all jobs, and the queue depth: sums of
    /// the jobs' counts (schema 13), a row a job rather than a task.
    pub fn task_totals(&self) -> Result<(TaskCounts, i64), StoreError> {
        Ok(self.db.query_row(
            "SELECT IFNULL(SUM(c.queued), 0), IFNULL(SUM(c.leased), 0), IFNULL(SUM(c.done), 0),
                IFNULL(SUM(c.failed), 0), IFNULL(SUM(c.cancelled), 0),
                IFNULL(SUM(CASE WHEN j.state IN ('queued', 'running') THEN c.queued END), 0)
             FROM job_counts c JOIN jobs j ON j.id = c.job_id",
            [],
            |r| {
                let n = |i| r.get::<_, i64>(i);
                let counts = TaskCounts {
                    queued: n(0)?,
                    leased: n(1)?,
                    done: n(2)?,
                    failed: n(3)?,
                    cancelled: n(4)?,
                };
                Ok((counts, n(5)?))
            },
        )?)
    }

    /// Jobs by state over all jobs.
    pub fn job_totals(&self) -> Result<Vec<(String, i64)>, StoreError> {
        let mut q = self
            .db
            .prepare("SELECT state, COUNT(*) FROM jobs GROUP BY state ORDER BY state")?;
        let rows = q.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    fn job_state(&self, job: i64) -> Result<String, StoreError> {
        self.db
            .query_row("SELECT state FROM jobs WHERE id = ?1", params![job], |r| {
                r.get(0)
            })
            .optional()?
            .ok_or(StoreError::NoSuchJob(job))
    }
}

/// Tags as the database keeps them: a JSON array.
pub(super) fn tags_json(tags: &[String]) -> String {
    serde_json::to_string(tags).unwrap_or_else(|_| "[]".into())
}

/// Tags from their JSON array.
pub(super) fn tags_of(json: &str) -> Vec<String> {
    serde_json::from_str(json).unwrap_or_default()
}

/// A [`WorkerId`] with its own strings, to move onto the blocking pool.
struct OwnedWorker {
    name: String,
    build: String,
    tags: Vec<String>,
    host: Option<String>,
    drains: bool,
}

impl OwnedWorker {
    fn of(worker: WorkerId<'_>) -> Self {
        Self {
            name: worker.name.to_owned(),
            build: worker.build.to_owned(),
            tags: worker.tags.to_vec(),
            host: worker.host.map(str::to_owned),
            drains: worker.drains,
        }
    }

    fn id(&self) -> WorkerId<'_> {
        WorkerId {
            name: &self.name,
            build: &self.build,
            tags: &self.tags,
            host: self.host.as_deref(),
            drains: self.drains,
        }
    }
}

/// The embedded store: a [`SqliteQueue`] run on the blocking pool.
#[derive(Debug, Clone)]
pub struct SqliteStore {
    queue: Arc<Mutex<SqliteQueue>>,
    waiters: Arc<Waiters>,
    /// One coordinator: publishing wakes its own streams.
    published: Arc<tokio::sync::Notify>,
}

impl SqliteStore {
    /// Opens (creating and migrating if needed) the database at `path`, to
    /// serve it.
    pub async fn open(path: &Path) -> Result<Self, StoreError> {
        Self::open_as(path, Opening::Serve).await
    }

    /// Opens the database at `path` as `opening` says.
    pub async fn open_as(path: &Path, opening: Opening) -> Result<Self, StoreError> {
        let path = path.to_path_buf();
        let queue = tokio::task::spawn_blocking(move || SqliteQueue::open_as(&path, opening))
            .await
            .map_err(|e| StoreError::Database {
                store: STORE,
                message: e.to_string(),
                retry: false,
            })??;
        Ok(Self::new(queue))
    }

    /// A store that lives in memory (tests).
    pub fn in_memory() -> Result<Self, StoreError> {
        Ok(Self::new(SqliteQueue::in_memory()?))
    }

    fn new(queue: SqliteQueue) -> Self {
        Self {
            queue: Arc::new(Mutex::new(queue)),
            waiters: Arc::default(),
            published: Arc::default(),
        }
    }

    /// Runs `f` on the queue on the blocking pool. A panic while the lock
    /// was held leaves SQLite's state consistent (every change is a
    /// transaction), so poisoning is ignored.
    async fn run<T, F>(&self, f: F) -> Result<T, StoreError>
    where
        T: Send + 'static,
        F: FnOnce(&mut SqliteQueue) -> Result<T, StoreError> + Send + 'static,
    {
        let queue = self.queue.clone();
        tokio::task::spawn_blocking(move || {
            let mut q = queue.lock().unwrap_or_else(|p| p.into_inner());
            f(&mut q)
        })
        .await
        .map_err(|e| StoreError::Database {
            store: STORE,
            message: format!("a store call panicked: {e}"),
            retry: false,
        })?
    }

    /// Like [`Self::run`], then wakes one waiter per task the call freed.
    async fn freeing<T, F>(&self, f: F, freed: impl Fn(&T) -> usize) -> Result<T, StoreError>
    where
        T: Send + 'static,
        F: FnOnce(&mut SqliteQueue) -> Result<T, StoreError> + Send + 'static,
    {
        let out = self.run(f).await?;
        self.waiters.wake(freed(&out));
        Ok(out)
    }
}

#[async_trait]
impl Store for SqliteStore {
    fn kind(&self) -> &'static str {
        STORE
    }

    fn waiters(&self) -> &Waiters {
        &self.waiters
    }

    async fn ping(&self) -> Result<(), StoreError> {
        self.run(|q| Ok(q.db.query_row("SELECT 1", [], |_| Ok(()))?))
            .await
    }

    async fn create_job(&self, job: &NewJob) -> Result<(i64, bool), StoreError> {
        let job = job.clone();
        let tasks = job.frames.len() * job.split.tiles(job.width, job.height).len();
        self.freeing(
            move |q| q.create_job(&job),
            |(_, new)| if *new { tasks } else { 0 },
        )
        .await
    }

    async fn job(&self, job: i64) -> Result<JobRecord, StoreError> {
        self.run(move |q| q.job(job)).await
    }

    async fn frames(
        &self,
        job: i64,
        after: Option<u32>,
        limit: usize,
    ) -> Result<Vec<FrameRecord>, StoreError> {
        self.run(move |q| q.frames(job, after, limit)).await
    }

    async fn frame(&self, job: i64, frame: u32) -> Result<Option<FrameRecord>, StoreError> {
        self.run(move |q| q.frame(job, frame)).await
    }

    async fn scene(&self, job: i64) -> Result<String, StoreError> {
        self.run(move |q| q.scene(job)).await
    }

    async fn update(
        &self,
        job: i64,
        priority: Option<i64>,
        name: Option<&str>,
    ) -> Result<(), StoreError> {
        let name = name.map(str::to_owned);
        // A changed priority can make work available to a waiting worker
        // that another job's build kept out: let one look.
        self.freeing(move |q| q.update(job, priority, name.as_deref()), |_| 1)
            .await
    }

    async fn cancel(&self, job: i64) -> Result<(), StoreError> {
        self.run(move |q| q.cancel(job)).await
    }

    async fn pause(&self, job: i64) -> Result<(), StoreError> {
        self.run(move |q| q.pause(job)).await
    }

    async fn resume(&self, job: i64) -> Result<(), StoreError> {
        self.freeing(move |q| q.resume(job), |n| *n)
            .await
            .map(|_| ())
    }

    async fn retry(&self, job: i64) -> Result<(), StoreError> {
        self.freeing(move |q| q.retry(job), |n| *n)
            .await
            .map(|_| ())
    }

    async fn delete(&self, job: i64) -> Result<(), StoreError> {
        self.run(move |q| q.delete(job)).await
    }

    async fn jobs_ended_before(&self, before: f64, limit: usize) -> Result<Vec<i64>, StoreError> {
        self.run(move |q| q.jobs_ended_before(before, limit)).await
    }

    async fn expire(&self, now: f64) -> Result<usize, StoreError> {
        self.freeing(move |q| q.expire(now), |n| *n).await
    }

    async fn lease(
        &self,
        worker: WorkerId<'_>,
        now: f64,
        seconds: f64,
    ) -> Result<Leased, StoreError> {
        let owned = OwnedWorker::of(worker);
        self.run(move |q| q.lease(owned.id(), now, seconds)).await
    }

    async fn heartbeat(
        &self,
        task: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<bool, StoreError> {
        self.run(move |q| q.heartbeat(task, epoch, now, seconds))
            .await
    }

    async fn release(&self, task: i64, epoch: i64, now: f64) -> Result<(), StoreError> {
        self.freeing(move |q| q.release(task, epoch, now), |_| 1)
            .await
    }

    async fn fail_with_log(
        &self,
        task: i64,
        epoch: i64,
        worker: &str,
        (message, log): (&str, Option<&str>),
        now: f64,
    ) -> Result<(), StoreError> {
        let (worker, message) = (worker.to_owned(), message.to_owned());
        let log = log.map(str::to_owned);
        self.freeing(
            move |q| q.fail(task, epoch, &worker, (&message, log.as_deref()), now),
            |_| 1,
        )
        .await
    }

    async fn attempts(&self, job: i64, frame: u32) -> Result<Vec<TaskHistory>, StoreError> {
        self.run(move |q| q.attempts(job, frame)).await
    }

    async fn add_check(&self, check: &super::check::NewCheck) -> Result<bool, StoreError> {
        let check = check.clone();
        self.freeing(move |q| q.add_check(&check), |&added| usize::from(added))
            .await
    }

    async fn check_lease(
        &self,
        check: i64,
        epoch: i64,
    ) -> Result<Option<super::check::CheckLease>, StoreError> {
        self.run(move |q| q.check_lease(check, epoch)).await
    }

    async fn check_heartbeat(
        &self,
        check: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<bool, StoreError> {
        self.run(move |q| q.check_heartbeat(check, epoch, now, seconds))
            .await
    }

    async fn end_check(
        &self,
        check: i64,
        epoch: i64,
        end: &super::check::CheckEnd,
        now: f64,
    ) -> Result<Option<super::check::Verdict>, StoreError> {
        let end = end.clone();
        self.freeing(
            move |q| q.end_check(check, epoch, &end, now),
            super::check::Verdict::freed,
        )
        .await
    }

    async fn drop_lapsed_checks(&self, now: f64) -> Result<usize, StoreError> {
        self.run(move |q| q.drop_lapsed_checks(now)).await
    }

    async fn checks_pending(&self) -> Result<i64, StoreError> {
        self.run(|q| q.checks_pending()).await
    }

    async fn verification(&self, job: i64) -> Result<super::check::Verification, StoreError> {
        self.run(move |q| q.verification(job)).await
    }

    async fn lift_quarantine(&self, name: &str) -> Result<bool, StoreError> {
        let name = name.to_owned();
        self.run(move |q| q.lift_quarantine(&name)).await
    }

    async fn add_credential(
        &self,
        kind: super::credential::CredentialKind,
        name: &str,
        hash: &str,
        at: (f64, bool),
    ) -> Result<super::credential::Added, StoreError> {
        let (name, hash) = (name.to_owned(), hash.to_owned());
        self.run(move |q| q.add_credential(kind, &name, &hash, at))
            .await
    }

    async fn revoke_credential(
        &self,
        kind: super::credential::CredentialKind,
        name: &str,
        now: f64,
    ) -> Result<bool, StoreError> {
        let name = name.to_owned();
        self.run(move |q| q.revoke_credential(kind, &name, now))
            .await
    }

    async fn credential(
        &self,
        hash: &str,
    ) -> Result<Option<super::credential::Credential>, StoreError> {
        let hash = hash.to_owned();
        self.run(move |q| q.credential(&hash)).await
    }

    async fn credentials(&self) -> Result<Vec<super::credential::CredentialRecord>, StoreError> {
        self.run(|q| q.credentials()).await
    }

    async fn lease_holder(
        &self,
        task: i64,
    ) -> Result<Option<crate::store::LeaseHolder>, StoreError> {
        self.run(move |q| q.lease_holder(task)).await
    }

    async fn upload_target(&self, task: i64, epoch: i64) -> Result<UploadTarget, StoreError> {
        self.run(move |q| q.upload_target(task, epoch)).await
    }

    async fn accepted_under(&self, task: i64, epoch: i64) -> Result<bool, StoreError> {
        self.run(move |q| q.accepted_under(task, epoch)).await
    }

    async fn accept_tile(
        &self,
        task: i64,
        epoch: i64,
        report: &TileReport,
        by: Acceptor<'_>,
    ) -> Result<AcceptedBy, StoreError> {
        let (report, replica, now) = (report.clone(), by.replica.to_owned(), by.now);
        self.run(move |q| {
            q.accept_tile(
                task,
                epoch,
                &report,
                Acceptor {
                    replica: &replica,
                    now,
                },
            )
        })
        .await
    }

    async fn done_tiles(&self, job: i64, frame: u32) -> Result<Vec<DoneTile>, StoreError> {
        self.run(move |q| q.done_tiles(job, frame)).await
    }

    async fn acceptances(&self, job: i64) -> Result<Vec<Acceptance>, StoreError> {
        self.run(move |q| q.acceptances(job)).await
    }

    async fn claim_pending_frames(
        &self,
        replica: &str,
        now: f64,
        // One coordinator owns the file: its claims are dropped at open.
        _own: bool,
    ) -> Result<Vec<PendingFrame>, StoreError> {
        let replica = replica.to_owned();
        self.run(move |q| q.claim_pending_frames(&replica, now))
            .await
    }

    async fn mark_written(
        &self,
        job: i64,
        frame: u32,
        generation: i64,
    ) -> Result<Written, StoreError> {
        self.run(move |q| q.mark_written(job, frame, generation))
            .await
    }

    async fn requeue(&self, job: i64, frames: &[u32], now: f64) -> Result<usize, StoreError> {
        let frames = frames.to_vec();
        self.freeing(move |q| q.requeue(job, &frames, now), |n| *n)
            .await
    }

    async fn task_totals(&self) -> Result<(TaskCounts, i64), StoreError> {
        self.run(|q| q.task_totals()).await
    }

    async fn job_totals(&self) -> Result<Vec<(String, i64)>, StoreError> {
        self.run(|q| q.job_totals()).await
    }

    async fn tiles_per_second(&self, job: i64, now: f64) -> Result<f64, StoreError> {
        self.run(move |q| q.tiles_per_second(job, now)).await
    }

    async fn tiles_per_second_of(&self, jobs: &[i64], now: f64) -> Result<Vec<f64>, StoreError> {
        // One call on the connection (SQLite is in-process: a query a job
        // costs no round trip).
        let jobs = jobs.to_vec();
        self.run(move |q| jobs.iter().map(|&j| q.tiles_per_second(j, now)).collect())
            .await
    }

    async fn worker_seen(&self, worker: WorkerId<'_>, now: f64) -> Result<(), StoreError> {
        let owned = OwnedWorker::of(worker);
        self.run(move |q| q.worker_seen(owned.id(), now)).await
    }

    async fn recent_workers(&self, now: f64) -> Result<Vec<SeenWorker>, StoreError> {
        self.run(move |q| q.recent_workers(now)).await
    }

    async fn workers(&self, page: Page<'_>, now: f64) -> Result<Vec<WorkerRecord>, StoreError> {
        let (after, limit) = (page.after.map(str::to_owned), page.limit);
        self.run(move |q| q.workers(after.as_deref(), limit, now))
            .await
    }

    async fn worker(&self, name: &str, now: f64) -> Result<Option<WorkerRecord>, StoreError> {
        let name = name.to_owned();
        self.run(move |q| q.worker(&name, now)).await
    }

    async fn request_drain(&self, name: &str, now: f64) -> Result<(), StoreError> {
        let name = name.to_owned();
        self.run(move |q| q.request_drain(&name, now)).await
    }

    async fn webhook_secret(&self, candidate: &str) -> Result<String, StoreError> {
        let candidate = candidate.to_owned();
        self.run(move |q| q.webhook_secret(&candidate)).await
    }

    async fn claim_deliveries(
        &self,
        replica: &str,
        now: f64,
        seconds: f64,
        limit: usize,
    ) -> Result<Vec<Delivery>, StoreError> {
        let replica = replica.to_owned();
        self.run(move |q| q.claim_deliveries(&replica, now, seconds, limit))
            .await
    }

    async fn record_attempt(
        &self,
        id: i64,
        replica: &str,
        result: &AttemptResult,
    ) -> Result<bool, StoreError> {
        let (replica, result) = (replica.to_owned(), result.clone());
        self.run(move |q| q.record_attempt(id, &replica, &result))
            .await
    }

    async fn deliveries(&self, job: i64) -> Result<Vec<Delivery>, StoreError> {
        self.run(move |q| q.deliveries(job)).await
    }

    async fn create_session(&self, session: &Session) -> Result<(), StoreError> {
        let session = session.clone();
        self.run(move |q| q.create_session(&session)).await
    }

    async fn session(&self, id: &str, now: f64) -> Result<Option<Session>, StoreError> {
        let id = id.to_owned();
        self.run(move |q| q.session(&id, now)).await
    }

    async fn delete_session(&self, id: &str) -> Result<(), StoreError> {
        let id = id.to_owned();
        self.run(move |q| q.delete_session(&id)).await
    }

    async fn publish(&self, events: &[NewEvent], now: f64) -> Result<(), StoreError> {
        let events = events.to_vec();
        self.run(move |q| q.publish(&events, now)).await?;
        self.published.notify_waiters();
        Ok(())
    }

    async fn events_after(&self, after: i64, limit: usize) -> Result<EventPage, StoreError> {
        self.run(move |q| q.events_after(after, limit)).await
    }

    async fn last_event(&self) -> Result<i64, StoreError> {
        self.run(|q| q.last_event()).await
    }

    async fn prune_live(&self, window: EventWindow, now: f64) -> Result<(), StoreError> {
        self.run(move |q| q.prune_live(window, now)).await
    }

    fn event_signal(&self) -> &tokio::sync::Notify {
        &self.published
    }

    async fn export(&self) -> Result<crate::store::snapshot::Snapshot, StoreError> {
        self.run(|q| q.export()).await
    }

    async fn import(
        &self,
        snapshot: &crate::store::snapshot::Snapshot,
    ) -> Result<crate::store::snapshot::ImportCounts, StoreError> {
        let snapshot = snapshot.clone();
        self.run(move |q| q.import(&snapshot)).await
    }

    async fn jobs_where(
        &self,
        filter: &crate::store::dashboard::JobFilter,
        before: Option<i64>,
        limit: usize,
    ) -> Result<Vec<JobRecord>, StoreError> {
        let filter = filter.clone();
        self.run(move |q| q.jobs_where(&filter, before, limit))
            .await
    }

    async fn overrides(&self, job: i64) -> Result<Option<String>, StoreError> {
        self.run(move |q| q.overrides(job)).await
    }

    async fn timeline(
        &self,
        job: i64,
    ) -> Result<Vec<crate::store::dashboard::FrameTimes>, StoreError> {
        self.run(move |q| q.timeline(job)).await
    }

    async fn farm(
        &self,
        now: f64,
        lease_seconds: f64,
    ) -> Result<crate::store::dashboard::FarmOverview, StoreError> {
        self.run(move |q| q.farm(now, lease_seconds)).await
    }
}
