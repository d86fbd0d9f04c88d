//! `dusk-worker`: one machine's share of a dusk render farm.
//!
//! ```text
//! dusk-worker --coordinator URL[,URL...] --token-file DIR/worker.token [--threads N]
//!             [--ca-file FILE] [--name NAME] [--cache DIR] [--cache-limit-mib MIB] [--once]
//! ```
//!
//! The worker leases tiles from the coordinator (`coordinator/API.md`),
//! renders them with the same library calls as `dusk-render`, and uploads
//! them as PNG. This file only reads the configuration and sets things up;
//! the loop is in [`worker`].

mod args;
mod assets;
mod backoff;
mod chain;
mod client;
mod credential;
mod failover;
#[cfg(debug_assertions)]
mod faults;
mod frames;
mod heartbeat;
mod log;
mod render;
mod shutdown;
mod tls;
mod worker;

use std::io::IsTerminal;
use std::process::ExitCode;

use clap::Parser;
use tracing_subscriber::EnvFilter;

use args::{Args, ArgsError};
use assets::{AssetCache, AssetError};
use chain::full_message;
use client::{BuildError, Client};
use credential::CredentialError;
use frames::{CACHED_FRAMES, FrameCache};
use render::{CACHED_JOBS, SceneCache};
use shutdown::Shutdown;
use tls::{CaError, load_ca_file};
use worker::{FatalError, Worker};

/// Why the worker could not start, or stopped on its own.
#[derive(Debug, thiserror::Error)]
enum StartError {
    #[error(transparent)]
    Args(#[from] ArgsError),
    #[error(transparent)]
    Client(#[from] BuildError),
    #[error(transparent)]
    Ca(#[from] CaError),
    #[error(transparent)]
    Cache(#[from] AssetError),
    #[error("cannot start {0} render threads: {1}")]
    Threads(u32, #[source] rayon::ThreadPoolBuildError),
    #[error("cannot handle signals: {0}")]
    Signals(#[source] ctrlc::Error),
    #[error("cannot start the thread that builds the sky's tables: {0}")]
    WarmUp(#[source] std::io::Error),
    #[error(transparent)]
    Fatal(#[from] FatalError),
    #[error(transparent)]
    Credential(#[from] CredentialError),
}

fn main() -> ExitCode {
    let args = Args::parse();
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        // Colour only on a terminal, never in a service's log file.
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .init();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            tracing::error!("{}", full_message(&err));
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), StartError> {
    let token = args.token()?;
    let bases = args.coordinator_urls()?;
    let ca = match &args.ca_file {
        Some(file) => load_ca_file(file)?,
        None => Vec::new(),
    };
    let roots = match &args.ca_file {
        Some(file) => format!("built-in + {} from {}", ca.len(), file.display()),
        None => "built-in".to_string(),
    };
    let shared = Client::with_ca(&bases, &token, ca)?;
    let name = args.worker_name();
    let client = match &args.credential_file {
        Some(file) => credential::obtain(&shared, &name, file)?,
        None => shared,
    };
    let threads = args.threads.unwrap_or(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads as usize)
        .thread_name(|i| format!("render-{i}"))
        .build()
        .map_err(|e| StartError::Threads(threads, e))?;
    let assets = AssetCache::open(
        &args.cache_dir(),
        args.cache_limit_mib.saturating_mul(1 << 20),
    )?;
    // The sky's process-wide transmittance table (about 0.1 s to build)
    // is the same for every job: a long-running worker builds it once, now,
    // while it waits for its first lease, rather than in that lease's time.
    // A sky-less job never waits for it.
    std::thread::Builder::new()
        .name("warm-up".into())
        .spawn(|| {
            dusk_renderer::sky::TransmittanceTable::shared();
        })
        .map_err(StartError::WarmUp)?;
    let shutdown = Shutdown::install(client.clone()).map_err(StartError::Signals)?;
    tracing::info!(
        name,
        coordinator = client.bases().join(","),
        build = dusk_renderer::BUILD,
        threads = pool.current_num_threads(),
        cache = %assets.dir().display(),
        tls_roots = roots,
        "worker started"
    );
    let mut worker = Worker {
        client,
        name,
        build: dusk_renderer::BUILD.to_string(),
        tags: args.tags.0.clone(),
        host: args::host_name(),
        draining: false,
        once: args.once,
        pool,
        assets,
        scenes: SceneCache::new(CACHED_JOBS),
        frames: FrameCache::new(CACHED_FRAMES),
        shutdown,
    };
    worker.run()?;
    Ok(())
}
