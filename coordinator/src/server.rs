//! Starting the service: open the data folder, finish what a crash left,
//! bind, announce the address, serve until SIGINT/SIGTERM.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use tokio::net::TcpListener;

use crate::accept::recover;
use crate::auth::{Tokens, load_or_create};
use crate::queue::Queue;
use crate::routes::router;
use crate::state::{AppState, Settings, now};
use crate::storage::{DataDir, remove_temporaries, write_atomic};

/// What the coordinator needs to start.
#[derive(Debug, Clone)]
pub struct Config {
    pub data: PathBuf,
    pub listen: SocketAddr,
    pub client_token_file: Option<PathBuf>,
    pub worker_token_file: Option<PathBuf>,
    pub settings: Settings,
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
    Queue(#[from] crate::queue::QueueError),
    #[error("finishing frames left by the last run: {0}")]
    Recover(crate::error::ApiError),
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

/// Opens the state in `config.data` (creating it on first start).
pub fn open(config: &Config) -> Result<AppState, StartError> {
    let data_error = |source| StartError::Data {
        dir: config.data.clone(),
        source,
    };
    let data = DataDir::open(&config.data).map_err(data_error)?;
    remove_temporaries(data.root());
    let tokens = Tokens {
        client: token(
            config.client_token_file.as_deref(),
            "DUSK_CLIENT_TOKEN",
            data.root().join("client.token"),
        )?,
        worker: token(
            config.worker_token_file.as_deref(),
            "DUSK_WORKER_TOKEN",
            data.root().join("worker.token"),
        )?,
    };
    let mut queue = Queue::open(&data.database())?;
    let expired = queue.expire(now())?;
    let state = AppState::new(queue, data, tokens, config.settings);
    let recovered = recover(&state).map_err(StartError::Recover)?;
    if expired > 0 || recovered > 0 {
        tracing::info!(expired, recovered, "resumed after a restart");
    }
    Ok(state)
}

/// Runs the coordinator until a shutdown signal.
pub async fn run(config: Config) -> Result<(), StartError> {
    let state = open(&config)?;
    let listener = TcpListener::bind(config.listen)
        .await
        .map_err(|source| StartError::Listen {
            addr: config.listen,
            source,
        })?;
    let addr = listener.local_addr().map_err(StartError::Serve)?;
    // The first line of output is the address, for scripts.
    println!("{addr}");
    write_atomic(
        &state.data.root().join("address"),
        format!("{addr}\n").as_bytes(),
    )
    .map_err(|source| StartError::Data {
        dir: config.data.clone(),
        source,
    })?;
    tracing::info!(%addr, data = %config.data.display(), "coordinator listening");
    tokio::spawn(expire_leases(state.clone()));
    axum::serve(listener, router(state))
        .with_graceful_shutdown(shutdown_signal())
        .await
        .map_err(StartError::Serve)?;
    tracing::info!("coordinator stopped");
    Ok(())
}

/// Returns expired leases to the queue every second, so status and
/// metrics are current even when no worker asks for work.
async fn expire_leases(state: AppState) {
    let mut tick = tokio::time::interval(Duration::from_secs(1));
    loop {
        tick.tick().await;
        let result = state.blocking(|s| Ok(s.queue().expire(now())?)).await;
        match result {
            Ok(0) => {}
            Ok(n) => {
                tracing::info!(tasks = n, "leases expired; tasks queued again");
                state.work.notify_waiters();
            }
            Err(e) => tracing::error!("expiring leases: {e}"),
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
