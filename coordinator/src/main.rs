//! `dusk-coordinator`: the render farm's coordinator service.

use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use dusk_coordinator::server::{Config, run};
use dusk_coordinator::state::{BodyLimits, Settings};
use dusk_coordinator::submit::JobLimits;

/// The dusk render farm's coordinator: a durable job queue behind an HTTP
/// API (coordinator/API.md).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Data folder: database, tokens, assets, tiles and frames.
    #[arg(long, env = "DUSK_DATA")]
    data: PathBuf,
    /// Address to listen on; port 0 picks a free one (printed on the
    /// first line of output and written to DATA/address).
    #[arg(long, default_value = "127.0.0.1:8470")]
    listen: SocketAddr,
    /// Client token file [default: DATA/client.token, created if missing].
    #[arg(long)]
    client_token_file: Option<PathBuf>,
    /// Worker token file [default: DATA/worker.token, created if missing].
    #[arg(long)]
    worker_token_file: Option<PathBuf>,
    /// Seconds a lease lasts without a heartbeat.
    #[arg(long, default_value_t = 30.0)]
    lease_seconds: f64,
    /// Attempts of a task before its job fails.
    #[arg(long, default_value_t = 3)]
    max_attempts: i64,
    /// Largest job submission body, bytes.
    #[arg(long, default_value_t = BodyLimits::default().job)]
    max_job_bytes: usize,
    /// Largest asset, bytes.
    #[arg(long, default_value_t = BodyLimits::default().asset)]
    max_asset_bytes: usize,
    /// Largest tile upload, bytes.
    #[arg(long, default_value_t = BodyLimits::default().tile)]
    max_tile_bytes: usize,
    /// Most frames in one job.
    #[arg(long, default_value_t = JobLimits::default().max_frames)]
    max_frames: usize,
    /// Most tasks (frames × tiles) in one job.
    #[arg(long, default_value_t = JobLimits::default().max_tasks)]
    max_tasks: usize,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    let args = Args::parse();
    if !(args.lease_seconds.is_finite() && args.lease_seconds > 0.0) {
        eprintln!("dusk-coordinator: --lease-seconds must be a positive number");
        return ExitCode::from(2);
    }
    let config = Config {
        data: args.data,
        listen: args.listen,
        client_token_file: args.client_token_file,
        worker_token_file: args.worker_token_file,
        settings: Settings {
            lease_seconds: args.lease_seconds,
            bodies: BodyLimits {
                job: args.max_job_bytes,
                asset: args.max_asset_bytes,
                tile: args.max_tile_bytes,
            },
            jobs: JobLimits {
                max_frames: args.max_frames,
                max_attempts: args.max_attempts.max(1),
                max_tasks: args.max_tasks,
                ..JobLimits::default()
            },
        },
    };
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("dusk-coordinator: cannot start the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(config)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dusk-coordinator: {e}");
            ExitCode::FAILURE
        }
    }
}
