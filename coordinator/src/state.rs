//! The service's shared state: the store, the objects, the tokens, and
//! what one replica keeps in memory (only caches and its own counters:
//! anything replicas must agree on is in the store).

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::assembly::Assembler;
use crate::auth::Tokens;
use crate::events::Hub;
use crate::formats::FormatCache;
use crate::metrics::Metrics;
use crate::notify::NotifySettings;
use crate::objects::Objects;
use crate::store::{EventWindow, Store, StoreError, WorkerId};
use crate::submit::JobLimits;
use crate::web::WebFiles;

/// Size limits of request bodies, bytes.
#[derive(Debug, Clone, Copy)]
pub struct BodyLimits {
    pub job: usize,
    pub asset: usize,
    pub tile: usize,
}

impl Default for BodyLimits {
    fn default() -> Self {
        Self {
            job: 8 << 20,
            asset: 256 << 20,
            tile: 32 << 20,
        }
    }
}

/// Lease requests that may wait for work at once, by default (never more
/// than half the connections: `server::run` lowers it).
pub const DEFAULT_MAX_LEASE_WAITS: usize = 4096;

/// How the coordinator runs.
#[derive(Debug, Clone)]
pub struct Settings {
    pub lease_seconds: f64,
    pub bodies: BodyLimits,
    pub jobs: JobLimits,
    /// Connections to a PostgreSQL store, per replica (plus one LISTEN).
    pub database_pool: usize,
    /// Job-end notifications: default URL, allowlist, retries.
    pub notify: NotifySettings,
    /// Serve the dashboard's files from this folder instead of the
    /// binary's own (`--web-dir`, for working on the page).
    pub web_dir: Option<PathBuf>,
    /// Mark the session cookie `Secure` (set when serving HTTPS).
    pub secure_cookies: bool,
    /// Event streams this replica serves at once (`--max-event-streams`).
    pub max_event_streams: usize,
    /// How much of the event log is kept for replays.
    pub event_window: EventWindow,
    /// Lease requests that may wait for work at once (`--max-lease-waits`).
    pub max_lease_waits: usize,
    /// Refuse worker requests under a lease that carry no lease secret
    /// (`--require-lease-secrets`: every worker is of the protocol with
    /// secrets).
    pub require_lease_secrets: bool,
    /// Refuse the shared worker token except to register a worker
    /// (`--require-worker-credentials`: every worker has its own).
    pub require_worker_credentials: bool,
    /// Remove jobs that ended this many days ago (`--retain-days`; `None`
    /// keeps them until deleted).
    pub retain_days: Option<f64>,
    /// The fraction of accepted tiles rendered again by another worker to
    /// verify the workers (`--verify-fraction`; 0 turns it off).
    pub verify_fraction: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            lease_seconds: 30.0,
            bodies: BodyLimits::default(),
            jobs: JobLimits::default(),
            database_pool: crate::store::DEFAULT_POOL,
            notify: NotifySettings::default(),
            web_dir: None,
            secure_cookies: false,
            max_event_streams: 256,
            event_window: EventWindow::default(),
            max_lease_waits: DEFAULT_MAX_LEASE_WAITS,
            require_lease_secrets: false,
            retain_days: None,
            verify_fraction: 0.0,
            require_worker_credentials: false,
        }
    }
}

/// Everything a request handler needs.
#[derive(Debug)]
pub struct Shared {
    pub store: Arc<dyn Store>,
    pub objects: Objects,
    /// The data folder: tokens (unless given), `address`, logs.
    pub data: PathBuf,
    pub tokens: Tokens,
    pub settings: Settings,
    /// This replica's name, in acceptance records and assembly claims.
    pub replica: String,
    pub assembler: Assembler,
    /// Jobs' formats, read once from the store.
    pub formats: FormatCache,
    pub metrics: Metrics,
    /// The dashboard's files.
    pub web: WebFiles,
    /// The live events this replica publishes and streams.
    pub events: Hub,
    seen: SeenThrottle,
    /// Jobs' render plans, computed once (`GET /v1/jobs/{id}/plan`).
    pub plans: crate::plan::PlanCache,
    /// Turns to take in an asset upload (`routes::assets`).
    pub asset_uploads: tokio::sync::Semaphore,
    /// The lease requests waiting for work here, capped.
    pub lease_waits: crate::lease_waits::LeaseWaits,
    /// What this replica's connections did (for `/metrics`).
    pub connections: Arc<crate::server::connections::Counters>,
    /// The data folder's size and room left, as last sampled.
    pub disk: Arc<crate::disk::Usage>,
}

/// The state handed to axum (cheap to clone).
#[derive(Debug, Clone)]
pub struct AppState(pub Arc<Shared>);

impl std::ops::Deref for AppState {
    type Target = Shared;
    fn deref(&self) -> &Shared {
        &self.0
    }
}

impl AppState {
    pub fn new(
        store: Arc<dyn Store>,
        objects: Objects,
        data: PathBuf,
        tokens: Tokens,
        settings: Settings,
        replica: String,
    ) -> Self {
        let web = WebFiles::new(settings.web_dir.clone());
        let events = Hub::new(settings.max_event_streams);
        let lease_waits = crate::lease_waits::LeaseWaits::new(settings.max_lease_waits);
        Self(Arc::new(Shared {
            web,
            events,
            store,
            objects,
            data,
            tokens,
            settings,
            replica,
            assembler: Assembler::default(),
            formats: FormatCache::default(),
            metrics: Metrics::default(),
            seen: SeenThrottle::default(),
            plans: crate::plan::PlanCache::default(),
            connections: Arc::default(),
            disk: Arc::default(),
            lease_waits,
            asset_uploads: tokio::sync::Semaphore::new(crate::routes::assets::MAX_ASSET_UPLOADS),
        }))
    }
}

impl Shared {
    /// Records in the store that a worker asked for work, at most once
    /// every [`SEEN_EVERY`] seconds a worker from this replica (a store
    /// write per lease request would double the commits of a lease).
    pub async fn worker_seen(&self, worker: WorkerId<'_>, now: f64) -> Result<(), StoreError> {
        match self.seen.due(worker, now) {
            Seen::Recently => {}
            Seen::Due => self.store.worker_seen(worker, now).await?,
            Seen::Anew => {
                self.store.worker_seen(worker, now).await?;
                self.events
                    .publish(crate::events::worker(worker.name, "seen"));
            }
        }
        Ok(())
    }

    /// Forgets when this replica last recorded `worker` as seen, so its
    /// next lease request is recorded at once.
    pub fn forget_seen(&self, worker: &str) {
        self.seen.forget(worker);
    }
}

/// How often a replica records that a worker asked for work, seconds:
/// well inside the minute "workers seen" is measured over.
pub const SEEN_EVERY: f64 = 10.0;

/// Whether a lease request is worth recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seen {
    /// Recorded moments ago.
    Recently,
    /// Due to be recorded again.
    Due,
    /// Not heard from by this replica for a minute, or with another
    /// build: recorded, and the dashboard told.
    Anew,
}

/// When each worker was last recorded as seen, and with which build.
#[derive(Debug, Default)]
struct SeenThrottle {
    last: Mutex<HashMap<String, (f64, String)>>,
}

impl SeenThrottle {
    fn forget(&self, worker: &str) {
        let mut last = self.last.lock().unwrap_or_else(|p| p.into_inner());
        last.remove(worker);
    }

    fn due(&self, worker: WorkerId<'_>, now: f64) -> Seen {
        let mut last = self.last.lock().unwrap_or_else(|p| p.into_inner());
        if last.len() > 100_000 {
            last.clear();
        }
        let seen = match last.get(worker.name) {
            Some((at, build)) if now - at < SEEN_EVERY && build == worker.build => {
                return Seen::Recently;
            }
            Some((at, build))
                if now - at < crate::store::RECENT_SECONDS && build == worker.build =>
            {
                Seen::Due
            }
            _ => Seen::Anew,
        };
        last.insert(worker.name.to_string(), (now, worker.build.to_string()));
        seen
    }
}

/// Seconds since the Unix epoch.
pub fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// A name for this coordinator process: host and process id.
pub fn default_replica_name() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "coordinator".into());
    format!("{host}-{}", std::process::id())
}
