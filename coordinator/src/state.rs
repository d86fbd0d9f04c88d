//! The service's shared state and the one way handlers touch the queue:
//! on the blocking thread pool, since SQLite calls (with their fsyncs)
//! must not stall the async runtime.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{SystemTime, UNIX_EPOCH};

use tokio::sync::Notify;

use crate::assembly::Assembler;
use crate::auth::Tokens;
use crate::error::ApiError;
use crate::metrics::Metrics;
use crate::queue::Queue;
use crate::storage::DataDir;
use crate::submit::JobLimits;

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

/// How the coordinator runs.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub lease_seconds: f64,
    pub bodies: BodyLimits,
    pub jobs: JobLimits,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            lease_seconds: 30.0,
            bodies: BodyLimits::default(),
            jobs: JobLimits::default(),
        }
    }
}

/// Everything a request handler needs.
#[derive(Debug)]
pub struct Shared {
    queue: Mutex<Queue>,
    pub data: DataDir,
    pub tokens: Tokens,
    pub settings: Settings,
    pub assembler: Assembler,
    pub metrics: Metrics,
    /// Woken whenever tasks become available (a job queued or retried, a
    /// task released, failed or expired), for workers waiting on a lease.
    pub work: Notify,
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
    pub fn new(queue: Queue, data: DataDir, tokens: Tokens, settings: Settings) -> Self {
        Self(Arc::new(Shared {
            queue: Mutex::new(queue),
            data,
            tokens,
            settings,
            assembler: Assembler::default(),
            metrics: Metrics::default(),
            work: Notify::new(),
        }))
    }

    /// Runs `f` on the blocking pool.
    pub async fn blocking<T, F>(&self, f: F) -> Result<T, ApiError>
    where
        T: Send + 'static,
        F: FnOnce(&Shared) -> Result<T, ApiError> + Send + 'static,
    {
        let state = self.clone();
        tokio::task::spawn_blocking(move || f(&state))
            .await
            .map_err(|e| ApiError::internal("a request handler panicked", e))?
    }
}

impl Shared {
    /// The queue, locked. A panic while it was held leaves SQLite's state
    /// consistent (every change is a transaction), so poisoning is ignored.
    pub fn queue(&self) -> MutexGuard<'_, Queue> {
        self.queue.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Seconds since the Unix epoch.
pub fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}
