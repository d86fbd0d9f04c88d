//! The shared store: PostgreSQL, any number of coordinator replicas.
//!
//! Rules every method keeps:
//! - A transaction is a few statements and holds no lock while anything
//!   but the database works: no tile is decoded, stored or rendered inside
//!   one. The default isolation (READ COMMITTED) is enough because every
//!   check-and-change either locks the rows it checks (`FOR UPDATE`,
//!   `SKIP LOCKED` when claiming tasks or frames) or is one statement whose
//!   `WHERE` is re-checked on the row it changes.
//! - Fencing is the SQLite store's: a lease is live while its task is
//!   `leased` under its epoch and its job runnable, checked in the same
//!   statement that changes the task.
//! - Sweeps (`expire`, `claim_pending_frames`) change only rows that still
//!   match once locked, so every replica may run them at once.
//! - A transaction that loses a race PostgreSQL detects (serialization
//!   failure, deadlock, a unique key taken meanwhile) is run again, up to
//!   [`ATTEMPTS`] times.
//! - Tasks freed (queued, retried, released, failed back, expired) are
//!   announced with `pg_notify('dusk_work', N)` inside the transaction,
//!   so the announcement goes out exactly when they become visible; every
//!   replica's LISTEN connection ([`listen`]) wakes N of its waiters.
//!
//! Pool: `--database-pool` connections per replica (16 by default) plus
//! one LISTEN connection, so N replicas need N × 17 of the server's
//! `max_connections` (100 by default) besides other clients.

mod attempts;
mod checks;
mod credentials;
mod dashboard;
mod deliveries;
mod events;
mod jobs;
mod leases;
mod listen;
mod sessions;
mod snapshot;
mod tiles;
mod workers;

use std::time::Duration;

use async_trait::async_trait;
use deadpool_postgres::{Manager, ManagerConfig, Pool, RecyclingMethod, Runtime};
use tokio_postgres::NoTls;
use tokio_postgres::error::SqlState;

use super::schema::{self, VERSION_TABLE};
use super::{
    Acceptance, AcceptedBy, Acceptor, AttemptResult, Delivery, DoneTile, EventPage, EventWindow,
    FrameRecord, JobRecord, Leased, NewEvent, NewJob, Page, PendingFrame, SeenWorker, Session,
    Store, StoreError, TaskCounts, TaskHistory, TileReport, UploadTarget, Waiters, WorkerId,
    WorkerRecord, Written,
};

const STORE: &str = "postgres";

/// How often a transaction that lost a race is tried in all.
pub(crate) const ATTEMPTS: u32 = 6;

/// Connections per replica unless `--database-pool` says otherwise.
pub const DEFAULT_POOL: usize = 16;

/// The channel freed tasks are announced on.
const CHANNEL: &str = "dusk_work";

/// The advisory lock migrations run under ("dusk" in ASCII).
const MIGRATION_LOCK: i64 = 0x6475_736b;

/// SQLSTATEs that say the server cannot serve us right now, not that the
/// statement was wrong: it is shutting down, restarting or starting up
/// (57P01-57P03), out of connections (53300), or the connection failed
/// (class 08). Worth retrying, perhaps on another replica: 503, not 500.
fn server_unavailable(code: &SqlState) -> bool {
    code.code().starts_with("08")
        || [
            SqlState::ADMIN_SHUTDOWN,
            SqlState::CRASH_SHUTDOWN,
            SqlState::CANNOT_CONNECT_NOW,
            SqlState::TOO_MANY_CONNECTIONS,
        ]
        .contains(code)
}

impl From<tokio_postgres::Error> for StoreError {
    fn from(e: tokio_postgres::Error) -> Self {
        match e.code() {
            Some(code) if *code == SqlState::DISK_FULL => Self::Full {
                store: STORE,
                message: e
                    .as_db_error()
                    .map_or_else(|| e.to_string(), |d| d.to_string()),
            },
            Some(code) if server_unavailable(code) => Self::Unavailable {
                store: STORE,
                message: e
                    .as_db_error()
                    .map_or_else(|| e.to_string(), |d| d.to_string()),
            },
            Some(code) => Self::Database {
                store: STORE,
                message: e
                    .as_db_error()
                    .map_or_else(|| e.to_string(), |d| d.to_string()),
                retry: [
                    SqlState::T_R_SERIALIZATION_FAILURE,
                    SqlState::T_R_DEADLOCK_DETECTED,
                    SqlState::UNIQUE_VIOLATION,
                ]
                .contains(code),
            },
            // No SQLSTATE: the connection broke or could not be made.
            None => Self::Unavailable {
                store: STORE,
                message: e.to_string(),
            },
        }
    }
}

impl From<deadpool_postgres::PoolError> for StoreError {
    fn from(e: deadpool_postgres::PoolError) -> Self {
        match e {
            deadpool_postgres::PoolError::Backend(e) => e.into(),
            other => Self::Unavailable {
                store: STORE,
                message: other.to_string(),
            },
        }
    }
}

/// Runs `$body` in a transaction `$tx` of `$store`, committing it, and
/// runs it again (on a new transaction) when it lost a race. `$body` may
/// use `?` and `return`: both leave the transaction, which rolls back.
macro_rules! transaction {
    ($store:expr, |$tx:ident| $body:block) => {{
        let mut attempt = 1;
        loop {
            let result: Result<_, StoreError> = async {
                let mut client = $store.pool.get().await?;
                let $tx = client.transaction().await?;
                let out = $body;
                $tx.commit().await?;
                Ok(out)
            }
            .await;
            match result {
                Err(e) if e.may_retry() && attempt < $crate::store::postgres::ATTEMPTS => {
                    attempt += 1;
                    tokio::time::sleep(std::time::Duration::from_millis(u64::from(attempt) * 2))
                        .await;
                }
                other => break other,
            }
        }
    }};
}
pub(super) use transaction;

/// The shared store.
#[derive(Debug)]
pub struct PostgresStore {
    pool: Pool,
    waiters: std::sync::Arc<Waiters>,
    /// Notified by the LISTEN connection when any replica publishes.
    published: std::sync::Arc<tokio::sync::Notify>,
    listener: tokio::task::JoinHandle<()>,
}

impl PostgresStore {
    /// Runs `once` (one statement, committed on its own) on a pooled
    /// connection, and again when it lost a race, like [`transaction`].
    async fn retrying<T, F, Fut>(&self, once: F) -> Result<T, StoreError>
    where
        F: Fn(deadpool_postgres::Object) -> Fut,
        Fut: std::future::Future<Output = Result<T, StoreError>>,
    {
        let mut attempt = 1;
        loop {
            match once(self.pool.get().await?).await {
                Err(e) if e.may_retry() && attempt < ATTEMPTS => {
                    attempt += 1;
                    tokio::time::sleep(Duration::from_millis(u64::from(attempt) * 2)).await;
                }
                other => return other,
            }
        }
    }
}

impl Drop for PostgresStore {
    fn drop(&mut self) {
        self.listener.abort();
    }
}

impl PostgresStore {
    /// Connects to `url` with the default pool size, migrating its schema.
    pub async fn connect(url: &str) -> Result<Self, StoreError> {
        Self::connect_with(url, DEFAULT_POOL).await
    }

    /// Connects with `pool` connections (plus one for LISTEN).
    pub async fn connect_with(url: &str, pool: usize) -> Result<Self, StoreError> {
        let config: tokio_postgres::Config = url
            .parse()
            .map_err(|e| StoreError::Schema(format!("--database {}: {e}", super::redact(url))))?;
        let manager = Manager::from_config(
            config.clone(),
            NoTls,
            ManagerConfig {
                recycling_method: RecyclingMethod::Fast,
            },
        );
        let pool = Pool::builder(manager)
            .max_size(pool.max(1))
            .runtime(Runtime::Tokio1)
            .wait_timeout(Some(Duration::from_secs(10)))
            .create_timeout(Some(Duration::from_secs(5)))
            .recycle_timeout(Some(Duration::from_secs(5)))
            .build()
            .map_err(|e| StoreError::Schema(format!("database pool: {e}")))?;
        let unreachable = |e: StoreError| match e {
            StoreError::Unavailable { message, .. } => StoreError::Unavailable {
                store: STORE,
                message: format!("cannot connect to {}: {message}", super::redact(url)),
            },
            other => other,
        };
        migrate(&pool).await.map_err(unreachable)?;
        let waiters = std::sync::Arc::new(Waiters::default());
        let published = std::sync::Arc::new(tokio::sync::Notify::new());
        let listener = tokio::spawn(listen::run(config, waiters.clone(), published.clone()));
        Ok(Self {
            pool,
            waiters,
            published,
            listener,
        })
    }
}

impl StoreError {
    /// Whether the transaction lost a race and may be run again.
    fn may_retry(&self) -> bool {
        matches!(self, Self::Database { retry: true, .. })
    }
}

/// Brings the schema to this binary's version, once even when replicas
/// start together (or refuses it).
async fn migrate(pool: &Pool) -> Result<(), StoreError> {
    let mut client = pool.get().await?;
    let tx = client.transaction().await?;
    tx.execute("SELECT pg_advisory_xact_lock($1)", &[&MIGRATION_LOCK])
        .await?;
    tx.batch_execute(VERSION_TABLE).await?;
    let row = tx
        .query_opt(
            "SELECT version, compatible_from FROM dusk_schema ORDER BY version DESC LIMIT 1",
            &[],
        )
        .await?;
    let (version, compatible_from): (i64, i64) = row.map_or((0, 0), |r| (r.get(0), r.get(1)));
    let plan = schema::plan(STORE, version, compatible_from)?;
    for migration in &plan {
        tx.batch_execute(migration.postgres).await?;
        tx.execute(
            "INSERT INTO dusk_schema VALUES ($1, $2, $3)",
            &[
                &migration.version,
                &migration.compatible_from,
                &crate::state::now(),
            ],
        )
        .await?;
    }
    tx.commit().await?;
    if !plan.is_empty() {
        tracing::info!(
            from = version,
            to = schema::SCHEMA_VERSION,
            "postgres schema migrated"
        );
    }
    Ok(())
}

/// A BIGINT column as a u32 (frame numbers, pixel sizes: in range by
/// construction).
fn u32_of(v: i64) -> u32 {
    u32::try_from(v).unwrap_or(u32::MAX)
}

/// Announces `tasks` freed tasks to every replica when `tx` commits.
async fn announce(tx: &deadpool_postgres::Transaction<'_>, tasks: usize) -> Result<(), StoreError> {
    if tasks > 0 {
        tx.execute("SELECT pg_notify($1, $2)", &[&CHANNEL, &tasks.to_string()])
            .await?;
    }
    Ok(())
}

#[async_trait]
impl Store for PostgresStore {
    fn kind(&self) -> &'static str {
        STORE
    }

    fn waiters(&self) -> &Waiters {
        &self.waiters
    }

    async fn ping(&self) -> Result<(), StoreError> {
        let client = self.pool.get().await?;
        client.query_one("SELECT 1", &[]).await?;
        Ok(())
    }

    async fn create_job(&self, job: &NewJob) -> Result<(i64, bool), StoreError> {
        self.create_job(job).await
    }

    async fn job(&self, job: i64) -> Result<JobRecord, StoreError> {
        self.job(job).await
    }

    async fn frames(
        &self,
        job: i64,
        after: Option<u32>,
        limit: usize,
    ) -> Result<Vec<FrameRecord>, StoreError> {
        self.frames(job, after, limit).await
    }

    async fn frame(&self, job: i64, frame: u32) -> Result<Option<FrameRecord>, StoreError> {
        self.frame(job, frame).await
    }

    async fn scene(&self, job: i64) -> Result<String, StoreError> {
        self.scene(job).await
    }

    async fn update(
        &self,
        job: i64,
        priority: Option<i64>,
        name: Option<&str>,
    ) -> Result<(), StoreError> {
        self.update(job, priority, name).await
    }

    async fn cancel(&self, job: i64) -> Result<(), StoreError> {
        self.cancel(job).await
    }

    async fn pause(&self, job: i64) -> Result<(), StoreError> {
        self.pause(job).await
    }

    async fn resume(&self, job: i64) -> Result<(), StoreError> {
        self.resume(job).await
    }

    async fn retry(&self, job: i64) -> Result<(), StoreError> {
        self.retry(job).await
    }

    async fn delete(&self, job: i64) -> Result<(), StoreError> {
        self.delete(job).await
    }

    async fn jobs_ended_before(&self, before: f64, limit: usize) -> Result<Vec<i64>, StoreError> {
        self.jobs_ended_before(before, limit).await
    }

    async fn expire(&self, now: f64) -> Result<usize, StoreError> {
        self.expire(now).await
    }

    async fn lease(
        &self,
        worker: WorkerId<'_>,
        now: f64,
        seconds: f64,
    ) -> Result<Leased, StoreError> {
        self.lease(worker, now, seconds).await
    }

    async fn heartbeat(
        &self,
        task: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<bool, StoreError> {
        self.heartbeat(task, epoch, now, seconds).await
    }

    async fn release(&self, task: i64, epoch: i64, now: f64) -> Result<(), StoreError> {
        self.release(task, epoch, now).await
    }

    async fn fail_with_log(
        &self,
        task: i64,
        epoch: i64,
        worker: &str,
        report: (&str, Option<&str>),
        now: f64,
    ) -> Result<(), StoreError> {
        self.fail(task, epoch, worker, report, now).await
    }

    async fn attempts(&self, job: i64, frame: u32) -> Result<Vec<TaskHistory>, StoreError> {
        self.attempts(job, frame).await
    }

    async fn add_check(&self, check: &crate::store::check::NewCheck) -> Result<bool, StoreError> {
        self.add_check(check).await
    }

    async fn check_lease(
        &self,
        check: i64,
        epoch: i64,
    ) -> Result<Option<crate::store::check::CheckLease>, StoreError> {
        self.check_lease(check, epoch).await
    }

    async fn check_heartbeat(
        &self,
        check: i64,
        epoch: i64,
        now: f64,
        seconds: f64,
    ) -> Result<bool, StoreError> {
        self.check_heartbeat(check, epoch, now, seconds).await
    }

    async fn end_check(
        &self,
        check: i64,
        epoch: i64,
        end: &crate::store::check::CheckEnd,
        now: f64,
    ) -> Result<Option<crate::store::check::Verdict>, StoreError> {
        self.end_check(check, epoch, end, now).await
    }

    async fn verification(
        &self,
        job: i64,
    ) -> Result<crate::store::check::Verification, StoreError> {
        self.verification(job).await
    }

    async fn drop_lapsed_checks(&self, now: f64) -> Result<usize, StoreError> {
        self.drop_lapsed_checks(now).await
    }

    async fn checks_pending(&self) -> Result<i64, StoreError> {
        self.checks_pending().await
    }

    async fn lift_quarantine(&self, name: &str) -> Result<bool, StoreError> {
        self.lift_quarantine(name).await
    }

    async fn add_credential(
        &self,
        kind: crate::store::credential::CredentialKind,
        name: &str,
        hash: &str,
        at: (f64, bool),
    ) -> Result<crate::store::credential::Added, StoreError> {
        self.add_credential(kind, name, hash, at).await
    }

    async fn revoke_credential(
        &self,
        kind: crate::store::credential::CredentialKind,
        name: &str,
        now: f64,
    ) -> Result<bool, StoreError> {
        self.revoke_credential(kind, name, now).await
    }

    async fn credential(
        &self,
        hash: &str,
    ) -> Result<Option<crate::store::credential::Credential>, StoreError> {
        self.credential(hash).await
    }

    async fn credentials(
        &self,
    ) -> Result<Vec<crate::store::credential::CredentialRecord>, StoreError> {
        self.credentials().await
    }

    async fn lease_holder(
        &self,
        task: i64,
    ) -> Result<Option<crate::store::LeaseHolder>, StoreError> {
        self.lease_holder(task).await
    }

    async fn upload_target(&self, task: i64, epoch: i64) -> Result<UploadTarget, StoreError> {
        self.upload_target(task, epoch).await
    }

    async fn accepted_under(&self, task: i64, epoch: i64) -> Result<bool, StoreError> {
        self.accepted_under(task, epoch).await
    }

    async fn accept_tile(
        &self,
        task: i64,
        epoch: i64,
        report: &TileReport,
        by: Acceptor<'_>,
    ) -> Result<AcceptedBy, StoreError> {
        self.accept_tile(task, epoch, report, by).await
    }

    async fn done_tiles(&self, job: i64, frame: u32) -> Result<Vec<DoneTile>, StoreError> {
        self.done_tiles(job, frame).await
    }

    async fn acceptances(&self, job: i64) -> Result<Vec<Acceptance>, StoreError> {
        self.acceptances(job).await
    }

    async fn claim_pending_frames(
        &self,
        replica: &str,
        now: f64,
        own: bool,
    ) -> Result<Vec<PendingFrame>, StoreError> {
        self.claim_pending_frames(replica, now, own).await
    }

    async fn mark_written(
        &self,
        job: i64,
        frame: u32,
        generation: i64,
    ) -> Result<Written, StoreError> {
        self.mark_written(job, frame, generation).await
    }

    async fn requeue(&self, job: i64, frames: &[u32], now: f64) -> Result<usize, StoreError> {
        self.requeue(job, frames, now).await
    }

    async fn task_totals(&self) -> Result<(TaskCounts, i64), StoreError> {
        self.task_totals().await
    }

    async fn job_totals(&self) -> Result<Vec<(String, i64)>, StoreError> {
        self.job_totals().await
    }

    async fn tiles_per_second(&self, job: i64, now: f64) -> Result<f64, StoreError> {
        self.tiles_per_second(job, now).await
    }

    async fn tiles_per_second_of(&self, jobs: &[i64], now: f64) -> Result<Vec<f64>, StoreError> {
        self.tiles_per_second_of(jobs, now).await
    }

    async fn worker_seen(&self, worker: WorkerId<'_>, now: f64) -> Result<(), StoreError> {
        self.worker_seen(worker, now).await
    }

    async fn recent_workers(&self, now: f64) -> Result<Vec<SeenWorker>, StoreError> {
        self.recent_workers(now).await
    }

    async fn workers(&self, page: Page<'_>, now: f64) -> Result<Vec<WorkerRecord>, StoreError> {
        self.workers(page, now).await
    }

    async fn worker(&self, name: &str, now: f64) -> Result<Option<WorkerRecord>, StoreError> {
        self.worker(name, now).await
    }

    async fn request_drain(&self, name: &str, now: f64) -> Result<(), StoreError> {
        self.request_drain(name, now).await
    }

    async fn webhook_secret(&self, candidate: &str) -> Result<String, StoreError> {
        self.webhook_secret(candidate).await
    }

    async fn claim_deliveries(
        &self,
        replica: &str,
        now: f64,
        seconds: f64,
        limit: usize,
    ) -> Result<Vec<Delivery>, StoreError> {
        self.claim_deliveries(replica, now, seconds, limit).await
    }

    async fn record_attempt(
        &self,
        id: i64,
        replica: &str,
        result: &AttemptResult,
    ) -> Result<bool, StoreError> {
        self.record_attempt(id, replica, result).await
    }

    async fn deliveries(&self, job: i64) -> Result<Vec<Delivery>, StoreError> {
        self.deliveries(job).await
    }

    async fn create_session(&self, session: &Session) -> Result<(), StoreError> {
        self.create_session(session).await
    }

    async fn session(&self, id: &str, now: f64) -> Result<Option<Session>, StoreError> {
        self.session(id, now).await
    }

    async fn delete_session(&self, id: &str) -> Result<(), StoreError> {
        self.delete_session(id).await
    }

    async fn publish(&self, events: &[NewEvent], now: f64) -> Result<(), StoreError> {
        self.publish(events, now).await
    }

    async fn events_after(&self, after: i64, limit: usize) -> Result<EventPage, StoreError> {
        self.events_after(after, limit).await
    }

    async fn last_event(&self) -> Result<i64, StoreError> {
        self.last_event().await
    }

    async fn prune_live(&self, window: EventWindow, now: f64) -> Result<(), StoreError> {
        self.prune_live(window, now).await
    }

    fn event_signal(&self) -> &tokio::sync::Notify {
        &self.published
    }

    async fn export(&self) -> Result<crate::store::snapshot::Snapshot, StoreError> {
        self.export().await
    }

    async fn import(
        &self,
        snapshot: &crate::store::snapshot::Snapshot,
    ) -> Result<crate::store::snapshot::ImportCounts, StoreError> {
        self.import(snapshot).await
    }

    async fn jobs_where(
        &self,
        filter: &crate::store::dashboard::JobFilter,
        before: Option<i64>,
        limit: usize,
    ) -> Result<Vec<JobRecord>, StoreError> {
        PostgresStore::jobs_where(self, filter, before, limit).await
    }

    async fn overrides(&self, job: i64) -> Result<Option<String>, StoreError> {
        PostgresStore::overrides(self, job).await
    }

    async fn timeline(
        &self,
        job: i64,
    ) -> Result<Vec<crate::store::dashboard::FrameTimes>, StoreError> {
        PostgresStore::timeline(self, job).await
    }

    async fn farm(
        &self,
        now: f64,
        lease_seconds: f64,
    ) -> Result<crate::store::dashboard::FarmOverview, StoreError> {
        PostgresStore::farm(self, now, lease_seconds).await
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_server_going_down_or_starting_up_is_unavailable_not_a_fault() {
        for code in [
            SqlState::ADMIN_SHUTDOWN,
            SqlState::CRASH_SHUTDOWN,
            SqlState::CANNOT_CONNECT_NOW,
            SqlState::TOO_MANY_CONNECTIONS,
            SqlState::CONNECTION_FAILURE,
            SqlState::CONNECTION_EXCEPTION,
        ] {
            assert!(server_unavailable(&code), "{}", code.code());
        }
        for code in [
            SqlState::UNIQUE_VIOLATION,
            SqlState::T_R_SERIALIZATION_FAILURE,
            SqlState::SYNTAX_ERROR,
            SqlState::UNDEFINED_TABLE,
        ] {
            assert!(!server_unavailable(&code), "{}", code.code());
        }
    }
}
