//! The farm's durable state: jobs, their frames and tasks (a frame, or a
//! tile of one), the leases workers hold, the acceptance record of every
//! tile, and the workers seen. Everything coordinator replicas must agree
//! on lives here, never in one replica's memory.
//!
//! One trait, [`Store`], with two implementations side by side:
//! - [`SqliteStore`] (`sqlite:PATH`, the default): embedded, zero set-up,
//!   one coordinator. `rusqlite` over one connection with
//!   `synchronous = FULL` in WAL mode; its calls run on the blocking pool.
//! - [`PostgresStore`] (`postgres://…`): several replicas over one server.
//!   `tokio-postgres` with a `deadpool` pool; tasks are claimed with
//!   `FOR UPDATE SKIP LOCKED`, transactions are a few statements long and
//!   none is held while a worker renders, and wake-ups cross replicas by
//!   LISTEN/NOTIFY.
//!
//! Why these libraries rather than sqlx for both: the two stores differ in
//! exactly the places that matter (SQLite serialises every writer; on
//! PostgreSQL claiming needs row locks and `SKIP LOCKED`, and cross-replica
//! wake-ups need a dedicated LISTEN connection), so each store is written
//! in its own dialect against its own driver, with no compile-time
//! database and no `.sqlx/` data to keep fresh. The embedded store keeps
//! the SQLite code that has run the farm so far. What keeps the two from
//! drifting apart is one test suite ([`tests`]) that runs every case on
//! both.
//!
//! Fencing: every lease carries an epoch that grows each time the task is
//! leased; a heartbeat, tile, failure or release with any other epoch, or
//! for a job that is no longer runnable, is refused
//! ([`StoreError::Stale`]), so no tile is accepted twice. Expired leases
//! return their task to the queue. A task that fails `max_attempts` times
//! fails its job; a worker that has failed [`WORKER_FAILURE_LIMIT`] of a
//! job's tasks is given none of that job's tasks again, and a failed task
//! goes first to workers that have not failed it. A job runs on one
//! renderer build: the first worker to lease one of its tasks sets it.
//!
//! Times are seconds on a clock the caller supplies (so tests control it);
//! replicas on several machines need clocks in step to well within a lease
//! (NTP).
//!
//! Schemas are versioned ([`schema`]) and migrated on start.

pub mod check;
pub mod credential;
pub mod dashboard;
pub mod delivery;
pub mod events;
mod model;
pub(crate) mod postgres;
pub mod schema;
pub mod session;
pub mod snapshot;
mod sqlite;
mod waiters;

use async_trait::async_trait;

pub use delivery::{AttemptResult, Delivery, JobEnd, Next};
pub use events::{Event, EventPage, EventWindow, NewEvent};
pub use model::{
    Acceptance, Accepted, AcceptedBy, Acceptor, AttemptRecord, AttemptRow, CurrentTask, DoneTile,
    FrameRecord, JobRecord, Lease, LeaseHolder, Leased, MAX_LOG_BYTES, MAX_TAGS, NewJob, Outcome,
    Page, PendingFrame, SeenWorker, Standing, TaskCounts, TaskHistory, TaskPlace, TaskState,
    TileCost, TileReport, TileSplit, UploadTarget, WORKER_STATS_SECONDS, WorkerBuilds, WorkerId,
    WorkerRecord, WorkerState, bad_tag, bad_worker_name, capped_log,
};
pub use postgres::{DEFAULT_POOL, PostgresStore};
pub use session::Session;

/// What [`Store::mark_written`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Written {
    /// The frame's generation was marked written (not already, and not
    /// replaced by a requeue).
    pub marked: bool,
    /// Marking it ended the job.
    pub job_ended: bool,
}
pub use sqlite::SqliteStore;
pub use waiters::Waiters;

/// Failures of one job's tasks after which a worker is kept off the job.
pub const WORKER_FAILURE_LIMIT: i64 = 3;

/// How long the replica that accepts a frame's last tile has to store the
/// frame before any replica's sweep may take it over, seconds.
pub const ASSEMBLY_CLAIM_SECONDS: f64 = 30.0;

/// The window a job's tile rate and "workers seen" are measured over.
pub const RECENT_SECONDS: f64 = 60.0;

/// What can go wrong with a store operation.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{store}: {message}")]
    Database {
        store: &'static str,
        message: String,
        /// Whether the transaction lost a race and may be run again.
        retry: bool,
    },
    /// The database cannot be reached (a connection or pool failure).
    #[error("{store} is unreachable: {message}")]
    Unavailable {
        store: &'static str,
        message: String,
    },
    /// The database's disk is full: the change was not made; it can be
    /// asked again once there is room.
    #[error("{store}: the disk is full: {message}")]
    Full {
        store: &'static str,
        message: String,
    },
    /// The database's schema is one this binary cannot work with.
    #[error("{0}")]
    Schema(String),
    #[error(
        "task {task}: lease epoch {epoch} is not the current lease (expired, reassigned or finished, or its job was cancelled)"
    )]
    Stale { task: i64, epoch: i64 },
    #[error("no job {0}")]
    NoSuchJob(i64),
    #[error("no task {0}")]
    NoSuchTask(i64),
    #[error("no worker {0:?} has asked for work")]
    NoSuchWorker(String),
    #[error("job {job} has no frame {frame}")]
    NoSuchFrame { job: i64, frame: u32 },
    #[error("job {0} has no frames")]
    EmptyJob(String),
    #[error("job {job} is {state}: {why}")]
    WrongState {
        job: i64,
        state: String,
        why: &'static str,
    },
}

/// The store the farm runs on. Every method is one short transaction (or a
/// read); no method waits on anything but the database.
#[async_trait]
pub trait Store: Send + Sync + std::fmt::Debug {
    /// `"sqlite"` or `"postgres"`.
    fn kind(&self) -> &'static str;

    /// This process's waiting lease requests, woken as tasks are freed
    /// (also on other replicas).
    fn waiters(&self) -> &Waiters;

    /// Whether the database answers (for `/v1/ready`).
    async fn ping(&self) -> Result<(), StoreError>;

    /// Queues a job's frames and tasks, preview-first. Returns the job id
    /// and whether it is new: a job with the same client token is returned
    /// instead of creating a second.
    async fn create_job(&self, job: &NewJob) -> Result<(i64, bool), StoreError>;
    /// A job's record.
    async fn job(&self, job: i64) -> Result<JobRecord, StoreError>;
    /// Up to `limit` jobs, newest first, of ids below `before` (all when
    /// `None`): one page of `GET /v1/jobs`, in a fixed number of reads.
    async fn jobs(&self, before: Option<i64>, limit: usize) -> Result<Vec<JobRecord>, StoreError> {
        self.jobs_where(&dashboard::JobFilter::default(), before, limit)
            .await
    }
    /// Up to `limit` of a job's frames in frame order, of numbers above
    /// `after` (from the first when `None`): one page, an index range
    /// read whatever the job's length.
    async fn frames(
        &self,
        job: i64,
        after: Option<u32>,
        limit: usize,
    ) -> Result<Vec<FrameRecord>, StoreError>;
    /// One frame of a job, if the job has it.
    async fn frame(&self, job: i64, frame: u32) -> Result<Option<FrameRecord>, StoreError>;
    /// The effective scene JSON of a job.
    async fn scene(&self, job: i64) -> Result<String, StoreError>;
    /// Changes a job's priority and/or name (also while it runs).
    async fn update(
        &self,
        job: i64,
        priority: Option<i64>,
        name: Option<&str>,
    ) -> Result<(), StoreError>;
    /// Cancels a queued, running or paused job: its queued and leased
    /// tasks become `cancelled`, never handed out or accepted again
    /// (leases are fenced by bumping their epoch).
    async fn cancel(&self, job: i64) -> Result<(), StoreError>;
    /// Pauses a queued or running job: nothing more is leased from it;
    /// tasks already leased finish and their tiles are kept.
    async fn pause(&self, job: i64) -> Result<(), StoreError>;
    /// Resumes a paused job: `running` again, or `queued` if no worker
    /// had started it.
    async fn resume(&self, job: i64) -> Result<(), StoreError>;
    /// Queues a failed or cancelled job's unfinished tasks again, with
    /// fresh attempt counts and no worker exclusions. Finished tiles stay.
    async fn retry(&self, job: i64) -> Result<(), StoreError>;
    /// Deletes a job with its frames, tasks and records.
    async fn delete(&self, job: i64) -> Result<(), StoreError>;
    /// Up to `limit` jobs that ended (done, failed or cancelled) before
    /// `before`, the longest ended first: what retention removes.
    async fn jobs_ended_before(&self, before: f64, limit: usize) -> Result<Vec<i64>, StoreError>;

    /// Returns expired leases to the queue; how many. Idempotent, and safe
    /// when every replica runs it at once.
    async fn expire(&self, now: f64) -> Result<usize, StoreError>;
    /// Leases the next task for `worker` for `seconds`: the highest-priority
    /// job first (oldest among equals), then the task's preview rank; tasks
    /// this worker has failed go last; jobs it has failed too often, jobs
    /// started by another renderer build and jobs requiring a tag the
    /// worker lacks are skipped. A worker that obeys drain answers and was
    /// asked to drain gets [`Leased::Drain`] instead, which delivers the
    /// drain (recorded as `drained` at `now`).
    async fn lease(
        &self,
        worker: WorkerId<'_>,
        now: f64,
        seconds: f64,
    ) -> Result<Leased, StoreError>;
    /// Extends a live lease to `now + seconds`; whether the worker holding
    /// it is asked to drain.
    async fn heartbeat(
        &self,
        task: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<bool, StoreError>;
    /// The task's last lease: its epoch, the worker it went to, and its
    /// secret, whatever the task's state since (`None`: no such task).
    async fn lease_holder(&self, task: i64) -> Result<Option<LeaseHolder>, StoreError>;
    /// Gives a live lease back at `now` without counting a failure.
    async fn release(&self, task: i64, epoch: i64, now: f64) -> Result<(), StoreError>;
    /// Records a failed attempt; the task is queued again, or after
    /// `max_attempts` it fails and so does its job, with `message`.
    async fn fail(
        &self,
        task: i64,
        epoch: i64,
        worker: &str,
        message: &str,
    ) -> Result<(), StoreError> {
        let now = crate::state::now();
        self.fail_with_log(task, epoch, worker, (message, None), now)
            .await
    }
    /// [`Self::fail`] at `now`, keeping the worker's render log of the
    /// attempt with its message.
    async fn fail_with_log(
        &self,
        task: i64,
        epoch: i64,
        worker: &str,
        report: (&str, Option<&str>),
        now: f64,
    ) -> Result<(), StoreError>;
    /// A frame's tasks, in tile order, each with every attempt at it
    /// (two reads, whatever the frame's tiles and attempts).
    async fn attempts(&self, job: i64, frame: u32) -> Result<Vec<TaskHistory>, StoreError>;

    /// Where a task belongs, whatever its state, and how lease `epoch`
    /// stands on it, without changing it: what an upload reads before it
    /// decodes and stores its tile.
    async fn upload_target(&self, task: i64, epoch: i64) -> Result<UploadTarget, StoreError>;
    /// Whether the task was accepted under lease `epoch` (so an upload
    /// under it again is a retry whose answer was lost).
    async fn accepted_under(&self, task: i64, epoch: i64) -> Result<bool, StoreError>;
    /// Marks a leased task done, adds its report to its frame exactly
    /// (integer error sums) and leaves its acceptance record. When it is
    /// the frame's last tile, `by.replica` claims the frame's assembly.
    /// The caller has already stored the tile where assembly will find it.
    async fn accept_tile(
        &self,
        task: i64,
        epoch: i64,
        report: &TileReport,
        by: Acceptor<'_>,
    ) -> Result<AcceptedBy, StoreError>;
    /// The accepted tiles of a frame.
    async fn done_tiles(&self, job: i64, frame: u32) -> Result<Vec<DoneTile>, StoreError>;
    /// The acceptance records of a job's tiles, by task.
    async fn acceptances(&self, job: i64) -> Result<Vec<Acceptance>, StoreError>;
    /// Claims, for `replica`, the frames whose tiles are all in but whose
    /// image is not stored and whose assembly claim has lapsed (its
    /// replica died mid-assembly, or a store blip lost the write); with
    /// `own`, also those `replica` itself holds (it was restarted).
    async fn claim_pending_frames(
        &self,
        replica: &str,
        now: f64,
        own: bool,
    ) -> Result<Vec<PendingFrame>, StoreError>;
    /// Records that generation `generation` of a frame's image is stored
    /// (nothing, if a requeue has replaced that generation); the job ends
    /// when no frame is left that can still be done (`done` when all are
    /// written). Says whether this call marked the frame and whether it
    /// ended the job.
    async fn mark_written(
        &self,
        job: i64,
        frame: u32,
        generation: i64,
    ) -> Result<Written, StoreError>;
    /// Renders `frames` of a job again, in any job state, under a new
    /// generation each: their tasks are queued afresh (live leases fenced,
    /// failures and attempt counts forgotten) and the job runs again (a
    /// paused one stays paused); the frame's image of the generation before
    /// stays served until the new one is written. How many tasks were
    /// queued; [`StoreError::NoSuchFrame`] for a frame the job lacks (and
    /// then nothing changes).
    async fn requeue(&self, job: i64, frames: &[u32], now: f64) -> Result<usize, StoreError>;

    // Verification of workers by re-rendering ([`check`]).

    /// Queues a check of an accepted tile, unless
    /// [`check::MAX_QUEUED_CHECKS`] are queued already; whether it was.
    async fn add_check(&self, check: &check::NewCheck) -> Result<bool, StoreError>;
    /// A check's last lease and where its tile lies, with whether lease
    /// `epoch` is live (`None`: no such check).
    async fn check_lease(
        &self,
        check: i64,
        epoch: i64,
    ) -> Result<Option<check::CheckLease>, StoreError>;
    /// Extends a check's live lease to `now + seconds`; whether its
    /// worker is asked to drain.
    async fn check_heartbeat(
        &self,
        check: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<bool, StoreError>;
    /// Ends a check's live lease: a render is compared with the accepted
    /// tile (a mismatch queues the third render; the third render's
    /// verdict quarantines the worker it convicts, fences its leases and
    /// requeues every frame holding its accepted tiles, flagged suspect,
    /// all in one transaction); a release or failure queues the check
    /// again (dropped after [`check::MAX_CHECK_ATTEMPTS`] failures). The
    /// verdict, for a render; [`check::Verdict::Dropped`] for the failure
    /// that drops it; `None` when it is queued again.
    async fn end_check(
        &self,
        check: i64,
        epoch: i64,
        end: &check::CheckEnd,
        now: f64,
    ) -> Result<Option<check::Verdict>, StoreError>;
    /// How much of a job was verified.
    async fn verification(&self, job: i64) -> Result<check::Verification, StoreError>;
    /// Drops the checks whose lease lapsed for the last time
    /// ([`check::MAX_CHECK_ATTEMPTS`]); how many. The sweep runs it (a
    /// lease request only queues lapsed checks again), so each drop is
    /// counted once, by the replica that made it.
    async fn drop_lapsed_checks(&self, now: f64) -> Result<usize, StoreError>;
    /// Checks not yet ended (queued or leased), over every job.
    async fn checks_pending(&self) -> Result<i64, StoreError>;
    /// Lets a quarantined worker lease again; whether it was quarantined
    /// ([`StoreError::NoSuchWorker`] for a worker never seen).
    async fn lift_quarantine(&self, name: &str) -> Result<bool, StoreError>;

    // Named credentials ([`credential`]).

    /// Stores a credential (its token's hash) for `name`, unless the name
    /// has a live one of that kind, or (with `never_issued`) had one ever.
    async fn add_credential(
        &self,
        kind: credential::CredentialKind,
        name: &str,
        hash: &str,
        (now, never_issued): (f64, bool),
    ) -> Result<credential::Added, StoreError>;
    /// Revokes `name`'s live credential of `kind`; whether it had one.
    async fn revoke_credential(
        &self,
        kind: credential::CredentialKind,
        name: &str,
        now: f64,
    ) -> Result<bool, StoreError>;
    /// The live credential whose token hashes to `hash`, if any.
    async fn credential(&self, hash: &str) -> Result<Option<credential::Credential>, StoreError>;
    /// Every credential ever issued, live and revoked, by kind and name.
    async fn credentials(&self) -> Result<Vec<credential::CredentialRecord>, StoreError>;

    /// Task counts by state over all jobs, and tasks queued in runnable
    /// jobs (the queue depth).
    async fn task_totals(&self) -> Result<(TaskCounts, i64), StoreError>;
    /// Jobs by state over all jobs.
    async fn job_totals(&self) -> Result<Vec<(String, i64)>, StoreError>;
    /// Tiles a second accepted for `job` over the last [`RECENT_SECONDS`],
    /// whichever replica accepted them.
    async fn tiles_per_second(&self, job: i64, now: f64) -> Result<f64, StoreError>;
    /// [`Self::tiles_per_second`] of several jobs, in their order, in one
    /// read.
    async fn tiles_per_second_of(&self, jobs: &[i64], now: f64) -> Result<Vec<f64>, StoreError>;
    /// Records that a worker asked for work.
    async fn worker_seen(&self, worker: WorkerId<'_>, now: f64) -> Result<(), StoreError>;
    /// The workers seen in the last [`RECENT_SECONDS`], by name.
    async fn recent_workers(&self, now: f64) -> Result<Vec<SeenWorker>, StoreError>;
    /// A page of every worker ever seen, by name (bytewise), each with its
    /// live lease at `now` and its tiles since `now - WORKER_STATS_SECONDS`:
    /// one read, whatever the page's length.
    async fn workers(&self, page: Page<'_>, now: f64) -> Result<Vec<WorkerRecord>, StoreError>;
    /// One worker, as [`Self::workers`] shows it; `None` if never seen.
    async fn worker(&self, name: &str, now: f64) -> Result<Option<WorkerRecord>, StoreError>;
    /// Asks a worker to drain (kept until a lease answer delivers it; a
    /// second ask keeps the first's time). [`StoreError::NoSuchWorker`]
    /// for a worker never seen.
    async fn request_drain(&self, name: &str, now: f64) -> Result<(), StoreError>;

    /// The farm's webhook signing secret: `candidate` is stored if no
    /// secret is yet (the first replica to ask wins the race), and the
    /// stored secret is returned.
    async fn webhook_secret(&self, candidate: &str) -> Result<String, StoreError>;
    /// Claims for `replica`, until `now + seconds`, up to `limit` pending
    /// deliveries due at `now` whose claim (if any) has lapsed, counting
    /// an attempt of each. Replicas claiming at once take different ones.
    async fn claim_deliveries(
        &self,
        replica: &str,
        now: f64,
        seconds: f64,
        limit: usize,
    ) -> Result<Vec<Delivery>, StoreError>;
    /// Records how an attempt of a delivery `replica` claimed went, and
    /// drops the claim; `false` (nothing changed) if the claim was lost.
    async fn record_attempt(
        &self,
        id: i64,
        replica: &str,
        result: &AttemptResult,
    ) -> Result<bool, StoreError>;
    /// A job's deliveries, oldest first.
    async fn deliveries(&self, job: i64) -> Result<Vec<Delivery>, StoreError>;

    /// Stores a dashboard sign-in session.
    async fn create_session(&self, session: &Session) -> Result<(), StoreError>;
    /// The session whose cookie hashes to `id`, if it is live at `now`.
    async fn session(&self, id: &str, now: f64) -> Result<Option<Session>, StoreError>;
    /// Ends a session (nothing, if there is none).
    async fn delete_session(&self, id: &str) -> Result<(), StoreError>;

    /// Appends `events` to the event log, in order, in one transaction,
    /// and wakes the event streams of every replica ([`Self::event_signal`]).
    async fn publish(&self, events: &[NewEvent], now: f64) -> Result<(), StoreError>;
    /// Up to `limit` events with ids above `after`, oldest first, and
    /// whether some of those were pruned.
    async fn events_after(&self, after: i64, limit: usize) -> Result<EventPage, StoreError>;
    /// The id of the newest event ever published (0 if none was).
    async fn last_event(&self) -> Result<i64, StoreError>;
    /// Deletes the events outside `window` and the sessions expired at
    /// `now`. Safe when every replica runs it at once.
    async fn prune_live(&self, window: EventWindow, now: f64) -> Result<(), StoreError>;
    /// Notified whenever events are published, on any replica.
    fn event_signal(&self) -> &tokio::sync::Notify;

    /// Every row of every job (for `migrate`).
    async fn export(&self) -> Result<snapshot::Snapshot, StoreError>;
    /// Copies a snapshot's jobs that this store lacks, with all their
    /// rows, in one transaction; jobs it has are left as they are.
    async fn import(
        &self,
        snapshot: &snapshot::Snapshot,
    ) -> Result<snapshot::ImportCounts, StoreError>;

    // The dashboard's reads ([`dashboard`]).

    /// [`Self::jobs`] of the jobs that match `filter`.
    async fn jobs_where(
        &self,
        filter: &dashboard::JobFilter,
        before: Option<i64>,
        limit: usize,
    ) -> Result<Vec<JobRecord>, StoreError>;
    /// The overrides a job was submitted with, a JSON object (`None` for
    /// a job submitted before schema 8 kept them).
    async fn overrides(&self, job: i64) -> Result<Option<String>, StoreError>;
    /// A job's frames in frame order, each with its dispatch position,
    /// first lease and finish: one read, whatever the frame count.
    async fn timeline(&self, job: i64) -> Result<Vec<dashboard::FrameTimes>, StoreError>;
    /// The farm at `now` (workers' states by `lease_seconds`): a fixed
    /// number of reads over index ranges and the workers' table.
    async fn farm(
        &self,
        now: f64,
        lease_seconds: f64,
    ) -> Result<dashboard::FarmOverview, StoreError>;
}

/// The tile rate from `n` acceptances, the first at `first`.
pub(crate) fn rate(n: i64, first: Option<f64>, now: f64) -> f64 {
    match first {
        Some(first) if n >= 2 => (n - 1) as f64 / (now - first).max(1e-3),
        _ => 0.0,
    }
}

/// Who opens a store, and so what opening it may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Opening {
    /// The coordinator that serves it. The embedded store has one
    /// coordinator, so at open it takes back what that coordinator's last
    /// run held (the frames it was assembling).
    Serve,
    /// A command run beside a coordinator that may be serving it
    /// (`dusk-coordinator token`, `webhook-secret`): it migrates the schema
    /// if need be, and touches nothing a running coordinator holds.
    Beside,
}

/// Opens the store a `--database` URL names: `sqlite:PATH` or
/// `postgres://USER[:PASS]@HOST:PORT/DB` (with the default pool), to
/// serve it.
pub async fn open(url: &str) -> Result<std::sync::Arc<dyn Store>, StoreError> {
    open_with(url, DEFAULT_POOL).await
}

/// Like [`open`], with `pool` connections to a PostgreSQL store.
pub async fn open_with(url: &str, pool: usize) -> Result<std::sync::Arc<dyn Store>, StoreError> {
    open_as(url, pool, Opening::Serve).await
}

/// Opens the store at `url` for a command beside a running coordinator
/// ([`Opening::Beside`]).
pub async fn open_beside(url: &str) -> Result<std::sync::Arc<dyn Store>, StoreError> {
    open_as(url, DEFAULT_POOL, Opening::Beside).await
}

async fn open_as(
    url: &str,
    pool: usize,
    opening: Opening,
) -> Result<std::sync::Arc<dyn Store>, StoreError> {
    if let Some(path) = url.strip_prefix("sqlite:") {
        let path = path.strip_prefix("//").unwrap_or(path);
        Ok(std::sync::Arc::new(
            SqliteStore::open_as(std::path::Path::new(path), opening).await?,
        ))
    } else if url.starts_with("postgres://") || url.starts_with("postgresql://") {
        Ok(std::sync::Arc::new(
            PostgresStore::connect_with(url, pool).await?,
        ))
    } else {
        Err(StoreError::Schema(format!(
            "--database {:?}: expected sqlite:PATH or postgres://USER[:PASS]@HOST:PORT/DB",
            redact(url)
        )))
    }
}

/// A database URL with its password replaced, for messages and logs.
pub fn redact(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    let Some((userinfo, host)) = rest.rsplit_once('@') else {
        return url.to_string();
    };
    match userinfo.split_once(':') {
        Some((user, _)) => format!("{scheme}://{user}:***@{host}"),
        None => url.to_string(),
    }
}

#[cfg(test)]
mod tests;
