//! Starting the service: open the data folder, the store and the objects,
//! finish what a crash left, bind, announce the address, serve (plain HTTP,
//! or HTTPS with `--tls-cert`/`--tls-key`: [`tls`]) until SIGINT/SIGTERM.

pub mod connections;
pub mod tls;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use tokio::net::TcpListener;

use crate::accept::finish_pending;
use crate::auth::{Tokens, load_or_create};
use crate::objects::{ObjectError, Objects, S3Options, local::write_atomic};
use crate::routes::router;
use crate::state::{AppState, Settings, default_replica_name, now};
use crate::store::{self, StoreError};
pub use tls::{TlsError, TlsFiles};

/// What the coordinator needs to start.
#[derive(Debug, Clone)]
pub struct Config {
    pub data: PathBuf,
    pub listen: SocketAddr,
    pub client_token_file: Option<PathBuf>,
    pub worker_token_file: Option<PathBuf>,
    /// `sqlite:PATH` or `postgres://…` [default: `sqlite:DATA/dusk.sqlite`].
    pub database: Option<String>,
    /// `s3://BUCKET/PREFIX` [default: the data folder].
    pub objects: Option<String>,
    pub s3: S3Options,
    /// This replica's name [default: HOST-PID].
    pub replica: Option<String>,
    /// Serve HTTPS with this certificate and key [default: plain HTTP,
    /// e.g. behind a proxy that terminates TLS].
    pub tls: Option<TlsFiles>,
    /// Connections served at once [default: from the descriptor limit,
    /// [`connections::Limits::for_descriptors`]].
    pub max_connections: Option<usize>,
    /// The longest a client may take to send a request's headers.
    pub header_timeout: Duration,
    pub settings: Settings,
}

impl Config {
    /// A configuration with the defaults: everything in `data`.
    pub fn local(data: PathBuf, listen: SocketAddr, settings: Settings) -> Self {
        Self {
            data,
            listen,
            client_token_file: None,
            worker_token_file: None,
            database: None,
            objects: None,
            s3: S3Options::default(),
            replica: None,
            tls: None,
            max_connections: None,
            header_timeout: connections::Limits::default().header_timeout,
            settings,
        }
    }

    /// The database URL, the default resolved.
    pub fn database_url(&self) -> String {
        self.database
            .clone()
            .unwrap_or_else(|| format!("sqlite:{}", self.data.join("dusk.sqlite").display()))
    }
}

/// A failure to start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error("data folder {}: {source}", dir.display())]
    Data {
        dir: PathBuf,
        source: std::io::Error,
    },
    #[error("token file {}: {source}", file.display())]
    Token {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("database: {0}")]
    Store(#[from] StoreError),
    #[error("objects: {0}")]
    Objects(#[from] ObjectError),
    #[error(transparent)]
    Tls(#[from] TlsError),
    #[error("cannot listen on {addr}: {source}")]
    Listen {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("serving: {0}")]
    Serve(std::io::Error),
}

fn token(explicit: Option<&Path>, env: &str, default: PathBuf) -> Result<String, StartError> {
    if let Ok(value) = std::env::var(env)
        && !value.trim().is_empty()
    {
        return Ok(value.trim().to_string());
    }
    let file = explicit.map_or(default, Path::to_path_buf);
    load_or_create(&file).map_err(|source| StartError::Token { file, source })
}

/// Opens the state `config` names (creating the data folder and an
/// embedded database on first start), and finishes frames left unwritten.
pub async fn open(config: &Config) -> Result<AppState, StartError> {
    crate::private::own_folder(&config.data).map_err(|source| StartError::Data {
        dir: config.data.clone(),
        source,
    })?;
    let tokens = Tokens::new(
        token(
            config.client_token_file.as_deref(),
            "DUSK_CLIENT_TOKEN",
            config.data.join("client.token"),
        )?,
        token(
            config.worker_token_file.as_deref(),
            "DUSK_WORKER_TOKEN",
            config.data.join("worker.token"),
        )?,
    );
    crate::spool::clear(&config.data);
    let store = store::open_with(&config.database_url(), config.settings.database_pool).await?;
    let objects = Objects::open(config.objects.as_deref(), &config.data, &config.s3)?;
    let replica = config.replica.clone().unwrap_or_else(default_replica_name);
    let expired = store.expire(now()).await?;
    let state = AppState::new(
        store,
        objects,
        config.data.clone(),
        tokens,
        config.settings.clone(),
        replica,
    );
    // A frame that cannot be finished now (the storage is down) is left to
    // the sweep: a replica must start even while a dependency blips.
    let recovered = match finish_pending(&state, true).await {
        Ok(n) => n,
        Err(e) => {
            tracing::warn!("finishing frames left by the last run: {e} (the sweep retries)");
            0
        }
    };
    if expired > 0 || recovered > 0 {
        tracing::info!(expired, recovered, "resumed after a restart");
    }
    Ok(state)
}

/// Runs the coordinator until a shutdown signal.
pub async fn run(mut config: Config) -> Result<(), StartError> {
    // Before anything is opened: a bad certificate should stop a start
    // at once, not after migrations.
    let tls = config.tls.as_ref().map(TlsFiles::load).transpose()?;
    let limits = connection_limits(&config);
    // Waiting lease requests hold connections: never most of them.
    let waits = &mut config.settings.max_lease_waits;
    *waits = (*waits).min(limits.max_connections / 2).max(1);
    tracing::info!(
        max_connections = limits.max_connections,
        header_timeout_seconds = limits.header_timeout.as_secs_f64(),
        max_lease_waits = *waits,
        "connection limits"
    );
    let state = open(&config).await?;
    let listener = TcpListener::bind(config.listen)
        .await
        .map_err(|source| StartError::Listen {
            addr: config.listen,
            source,
        })?;
    let addr = listener.local_addr().map_err(StartError::Serve)?;
    // The address file is what the client reads: with TLS it carries the
    // scheme, so that `dusk --data DIR` speaks HTTPS. The first line of
    // output is the bare address, for scripts, printed once the file is
    // there.
    let scheme = if tls.is_some() { "https" } else { "http" };
    let address = if tls.is_some() {
        format!("https://{addr}\n")
    } else {
        format!("{addr}\n")
    };
    write_atomic(&config.data.join("address"), address.as_bytes()).map_err(|source| {
        StartError::Data {
            dir: config.data.clone(),
            source,
        }
    })?;
    println!("{addr}");
    tracing::info!(
        %addr,
        scheme,
        data = %config.data.display(),
        database = %store::redact(&config.database_url()),
        objects = %state.objects.describe(),
        replica = %state.replica,
        "coordinator listening"
    );
    tokio::spawn(sweep(state.clone()));
    let sampler = crate::disk::Sampler {
        dir: state.data.clone(),
        usage: state.disk.clone(),
    };
    tokio::spawn(sampler.run());
    tokio::spawn(crate::notify::run(state.clone()));
    tokio::spawn(crate::events::hub::run(state.clone()));
    let events = state.clone();
    let stopping = async move {
        shutdown_signal().await;
        events.events.close();
    };
    let counters = state.connections.clone();
    let app = router(state);
    let tls = tls.map(tokio_rustls::TlsAcceptor::from);
    connections::serve(listener, tls, app, limits, counters, stopping).await;
    tracing::info!("coordinator stopped");
    Ok(())
}

/// The bounds on connections: the descriptor limit raised as far as it
/// goes, and the connections it allows (or `--max-connections`, if fewer).
fn connection_limits(config: &Config) -> connections::Limits {
    let descriptors = connections::raise_descriptor_limit();
    let allowed = connections::Limits::for_descriptors(descriptors);
    let max_connections = match config.max_connections {
        Some(asked) if asked > allowed.max_connections => {
            tracing::warn!(
                asked,
                descriptors,
                allowed = allowed.max_connections,
                "--max-connections is more than the descriptor limit allows; using the lower"
            );
            allowed.max_connections
        }
        Some(asked) => asked,
        None => allowed.max_connections,
    };
    connections::Limits {
        max_connections,
        header_timeout: config.header_timeout,
        ..allowed
    }
}

/// How often the sweep looks for frames whose assembly claim lapsed.
const FINISH_EVERY: u32 = 5;

/// How often the sweep prunes the event log and expired sessions.
const PRUNE_EVERY: u32 = 10;

/// Every second, returns expired leases to the queue (so status and
/// metrics are current even when no worker asks for work); every few
/// seconds, finishes frames no replica is storing. Every replica runs it;
/// both steps are safe to run at once.
async fn sweep(state: AppState) {
    let mut tick = tokio::time::interval(Duration::from_secs(1));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    for round in 0u32.. {
        tick.tick().await;
        match state.store.expire(now()).await {
            Ok(0) => {}
            Ok(n) => {
                tracing::info!(tasks = n, "leases expired; tasks queued again");
                // Which tiles lapsed is not said: pages reload.
                state.events.publish(crate::events::resync("leases lapsed"));
            }
            Err(e) => tracing::error!("expiring leases: {e}"),
        }
        match state.store.drop_lapsed_checks(now()).await {
            Ok(0) => {}
            Ok(n) => {
                state.metrics.checks_dropped(n);
                tracing::info!(checks = n, "checks dropped: their leases lapsed too often");
            }
            Err(e) => tracing::error!("dropping lapsed checks: {e}"),
        }
        if round % PRUNE_EVERY == 0
            && let Err(e) = state
                .store
                .prune_live(state.settings.event_window, now())
                .await
        {
            tracing::warn!("pruning dashboard events and sessions: {e}");
        }
        if round % PRUNE_EVERY == 0
            && let Some(days) = state.settings.retain_days
        {
            match crate::retention::sweep(&state, days, now()).await {
                Ok(0) => {}
                Ok(n) => tracing::info!(jobs = n, "retention removed finished jobs"),
                Err(e) => tracing::warn!("retention: {e} (the next sweep retries)"),
            }
        }
        if round % FINISH_EVERY == 0 {
            match finish_pending(&state, false).await {
                Ok(0) => {}
                Ok(n) => tracing::info!(frames = n, "finished frames left unwritten"),
                Err(e) => tracing::error!("finishing frames left unwritten: {e}"),
            }
        }
    }
}

async fn shutdown_signal() {
    let interrupt = tokio::signal::ctrl_c();
    let mut terminate =
        tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
    tokio::select! {
        _ = interrupt => {}
        _ = async {
            match terminate.as_mut() {
                Some(s) => { s.recv().await; }
                None => std::future::pending::<()>().await,
            }
        } => {}
    }
}
