//! `dusk-coordinator`: the render farm's coordinator service;
//! `dusk-coordinator migrate`, which moves an embedded farm onto
//! PostgreSQL and S3; `webhook-secret`; and `token`, which issues and
//! revokes named credentials.

use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use std::time::Duration;

use dusk_coordinator::notify::NotifySettings;
use dusk_coordinator::notify::allow::Allowlist;
use dusk_coordinator::notify::backoff::Backoff;
use dusk_coordinator::objects::S3Options;
use dusk_coordinator::server::{Config, TlsFiles, run};
use dusk_coordinator::state::{BodyLimits, Settings};
use dusk_coordinator::submit::JobLimits;

/// The dusk render farm's coordinator: a durable job queue behind an HTTP
/// API (coordinator/API.md).
#[derive(Debug, Parser)]
#[command(version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    serve: Serve,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Copy an embedded farm (SQLite + data folder) to PostgreSQL and S3,
    /// and verify the copy. Safe to run again.
    Migrate(Migrate),
    /// Print the farm's webhook signing secret (made and stored on first
    /// use; every replica on the database signs with it).
    WebhookSecret(WebhookSecret),
    /// Named credentials: a client token of a person's own, or a
    /// worker's own credential; revoking one shuts out that one alone.
    #[command(subcommand)]
    Token(TokenCommand),
    /// Print the API's OpenAPI 3.1 document (as served at
    /// /v1/openapi.json and committed as coordinator/openapi.json).
    Openapi,
}

#[derive(Debug, Subcommand)]
enum TokenCommand {
    /// Issue a token for NAME and print it (only its hash is stored).
    Add(TokenName),
    /// Revoke NAME's token: refused by every replica within seconds.
    Revoke(TokenName),
    /// Every token issued, live and revoked.
    List(StoreFlags),
}

#[derive(Debug, Args)]
struct TokenName {
    /// Who it is for: a person (their submissions name them), or with
    /// --worker a worker (`dusk-worker --name`).
    name: String,
    /// A worker's credential rather than a client token.
    #[arg(long)]
    worker: bool,
    #[command(flatten)]
    store: StoreFlags,
}

/// Where the store is, for the commands that open it beside a coordinator
/// that may be serving it (`token`, `webhook-secret`).
#[derive(Debug, Args)]
struct StoreFlags {
    /// The data folder (for the default database).
    #[arg(long, env = "DUSK_DATA", value_name = "DIR")]
    data: Option<PathBuf>,
    /// The store: sqlite:PATH or postgres://… [default: sqlite:DATA/dusk.sqlite].
    #[arg(long, env = "DUSK_DATABASE", value_name = "URL")]
    database: Option<String>,
}

impl StoreFlags {
    async fn open(self) -> Result<std::sync::Arc<dyn dusk_coordinator::store::Store>, String> {
        let url = match (self.database, self.data) {
            (Some(url), _) => url,
            (None, Some(data)) => format!("sqlite:{}", data.join("dusk.sqlite").display()),
            (None, None) => return Err("--data DIR or --database URL is required".into()),
        };
        // Beside a coordinator that may be serving it: no startup recovery.
        dusk_coordinator::store::open_beside(&url)
            .await
            .map_err(|e| e.to_string())
    }
}

impl TokenCommand {
    async fn run(self) -> Result<(), String> {
        use dusk_coordinator::store::credential::{self, Added, CredentialKind};
        let now = dusk_coordinator::state::now();
        let kind = |worker: bool| {
            if worker {
                CredentialKind::Worker
            } else {
                CredentialKind::Client
            }
        };
        match self {
            Self::Add(t) => {
                if let Some(why) = dusk_coordinator::store::bad_worker_name(&t.name) {
                    return Err(format!("NAME: {why}"));
                }
                let store = t.store.open().await?;
                let token = credential::new_token();
                let hash = credential::hash(&token);
                match store
                    .add_credential(kind(t.worker), &t.name, &hash, (now, false))
                    .await
                    .map_err(|e| e.to_string())?
                {
                    Added::Added => {
                        println!("{token}");
                        Ok(())
                    }
                    _ => Err(format!(
                        "{} has a live token already: revoke it first",
                        t.name
                    )),
                }
            }
            Self::Revoke(t) => {
                let store = t.store.open().await?;
                if store
                    .revoke_credential(kind(t.worker), &t.name, now)
                    .await
                    .map_err(|e| e.to_string())?
                {
                    println!("revoked {}'s token", t.name);
                    Ok(())
                } else {
                    Err(format!("{} has no live token", t.name))
                }
            }
            Self::List(flags) => {
                let store = flags.open().await?;
                for c in store.credentials().await.map_err(|e| e.to_string())? {
                    let state = match c.revoked {
                        Some(at) => format!("revoked {}", stamp(at)),
                        None => "live".into(),
                    };
                    println!(
                        "{:<6}  {:<24}  issued {}  {state}",
                        c.kind.as_str(),
                        c.name,
                        stamp(c.created)
                    );
                }
                Ok(())
            }
        }
    }
}

/// Unix seconds as UTC `YYYY-MM-DD HH:MM`.
fn stamp(unix: f64) -> String {
    let secs = unix as i64;
    let (days, rest) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil from days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}",
        rest / 3600,
        rest % 3600 / 60
    )
}

#[derive(Debug, Args)]
struct WebhookSecret {
    #[command(flatten)]
    store: StoreFlags,
}

impl WebhookSecret {
    async fn run(self) -> Result<(), String> {
        let store = self.store.open().await?;
        println!(
            "{}",
            dusk_coordinator::notify::secret(store.as_ref()).await?
        );
        Ok(())
    }
}

/// Where the S3-compatible object storage is (for `--objects s3://…`).
#[derive(Debug, Args)]
struct S3Flags {
    /// The S3 endpoint URL [default: $AWS_ENDPOINT_URL, else AWS].
    /// Credentials and region come from AWS_ACCESS_KEY_ID,
    /// AWS_SECRET_ACCESS_KEY and AWS_REGION.
    #[arg(long, value_name = "URL")]
    s3_endpoint: Option<String>,
    /// Allow plain http to an S3 endpoint that is not on loopback.
    #[arg(long)]
    s3_allow_http: bool,
}

impl S3Flags {
    fn options(&self) -> S3Options {
        S3Options {
            endpoint: self.s3_endpoint.clone(),
            allow_http: self.s3_allow_http,
        }
    }
}

#[derive(Debug, Args)]
struct Serve {
    /// Data folder: tokens (unless given), DATA/address, logs; and the
    /// database and objects unless --database / --objects say otherwise.
    #[arg(long, env = "DUSK_DATA", value_name = "DIR")]
    data: Option<PathBuf>,
    /// Address to listen on; port 0 picks a free one (printed on the
    /// first line of output and written to DATA/address).
    #[arg(long, default_value = "127.0.0.1:8470")]
    listen: SocketAddr,
    /// Serve HTTPS with this certificate (PEM: the server's certificate,
    /// then any intermediates); needs --tls-key. Without both, plain HTTP
    /// (e.g. behind a proxy that terminates TLS).
    #[arg(long, env = "DUSK_TLS_CERT", value_name = "FILE", requires = "tls_key")]
    tls_cert: Option<PathBuf>,
    /// The private key of --tls-cert (PEM: PKCS#8, PKCS#1 or SEC1).
    #[arg(long, env = "DUSK_TLS_KEY", value_name = "FILE", requires = "tls_cert")]
    tls_key: Option<PathBuf>,
    /// The store: sqlite:PATH or postgres://USER[:PASS]@HOST:PORT/DB
    /// [default: sqlite:DATA/dusk.sqlite].
    #[arg(long, env = "DUSK_DATABASE", value_name = "URL")]
    database: Option<String>,
    /// Connections to a PostgreSQL store, per replica (one more is kept
    /// for LISTEN): N replicas need N × (this + 1) of the server's
    /// max_connections.
    #[arg(long, env = "DUSK_DATABASE_POOL", value_name = "N", default_value_t = 16,
          value_parser = clap::value_parser!(u64).range(1..=1000))]
    database_pool: u64,
    /// Where assets, tiles and frames live: s3://BUCKET/PREFIX
    /// [default: the data folder].
    #[arg(long, env = "DUSK_OBJECTS", value_name = "URL")]
    objects: Option<String>,
    #[command(flatten)]
    s3: S3Flags,
    /// This replica's name in acceptance records and logs [default:
    /// HOST-PID].
    #[arg(long, env = "DUSK_REPLICA", value_name = "NAME")]
    replica: Option<String>,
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
    #[command(flatten)]
    notify: NotifyFlags,
    /// Serve the dashboard's files from this folder, read at each request,
    /// instead of the ones built into the binary (for working on the page).
    #[arg(long, env = "DUSK_WEB_DIR", value_name = "DIR")]
    web_dir: Option<PathBuf>,
    /// Most dashboard event streams (`GET /v1/events`) this replica serves
    /// at once; past it a stream is refused with 503.
    #[arg(long, value_name = "N", default_value_t = 256,
          value_parser = clap::value_parser!(u64).range(1..=100_000))]
    max_event_streams: u64,
    /// Most HTTP connections open at once [default: what the descriptor
    /// limit, raised to its hard limit, leaves after a reserve; at most
    /// 10,000]. At the limit the longest-idle connection is closed to make
    /// room; a new one is refused only when every connection is busy.
    #[arg(long, env = "DUSK_MAX_CONNECTIONS", value_name = "N",
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    max_connections: Option<u64>,
    /// The longest a client may take to send a request's headers (or to
    /// start its next request on a kept-alive connection), seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0)]
    header_timeout: f64,
    /// Most lease requests waiting for work (long polls) at once; past it
    /// a lease request that finds no task is answered 503 busy at once
    /// [default: 4,096, or half of --max-connections if fewer].
    #[arg(long, env = "DUSK_MAX_LEASE_WAITS", value_name = "N",
          default_value_t = dusk_coordinator::state::DEFAULT_MAX_LEASE_WAITS as u64,
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    max_lease_waits: u64,
    /// Refuse heartbeats, uploads, failures and releases that carry no
    /// lease secret (workers before secrets send none): the last step of
    /// upgrading a farm's workers (deploy/README.md).
    #[arg(long, env = "DUSK_REQUIRE_LEASE_SECRETS")]
    require_lease_secrets: bool,
    /// Refuse the shared worker token except to register: every worker
    /// acts with a credential of its own (deploy/README.md, "Upgrading
    /// workers to their own credentials").
    #[arg(long, env = "DUSK_REQUIRE_WORKER_CREDENTIALS")]
    require_worker_credentials: bool,
    /// Remove jobs that ended (done, failed or cancelled) more than this
    /// many days ago, with their frames [default: keep them until
    /// deleted].
    #[arg(long, env = "DUSK_RETAIN_DAYS", value_name = "DAYS")]
    retain_days: Option<f64>,
    /// The fraction of accepted tiles rendered again by a different
    /// worker of the same build and compared byte for byte; a worker
    /// whose tiles a third render disagrees with is quarantined
    /// (0 turns verification off).
    #[arg(
        long,
        env = "DUSK_VERIFY_FRACTION",
        value_name = "F",
        default_value_t = 0.02
    )]
    verify_fraction: f64,
    /// How long dashboard events are kept for a page that reconnects to
    /// replay, seconds (at most 50,000 events are kept); a page away for
    /// longer reloads instead.
    #[arg(long, value_name = "SECONDS", default_value_t = 3600.0)]
    events_keep_seconds: f64,
}

/// Job-end notifications (coordinator/API.md, "Notifications").
#[derive(Debug, Args)]
struct NotifyFlags {
    /// Where the end of a job that names no notify URL is POSTed.
    #[arg(long, env = "DUSK_NOTIFY_DEFAULT", value_name = "URL")]
    notify_default: Option<String>,
    /// Hosts (names or IP addresses, comma-separated) notify URLs may
    /// name besides loopback, which is always allowed.
    #[arg(
        long,
        env = "DUSK_NOTIFY_ALLOW",
        value_name = "HOST[,HOST]",
        default_value = ""
    )]
    notify_allow: String,
    /// The delay before a failed delivery's first retry, milliseconds;
    /// doubled at each retry.
    #[arg(long, value_name = "MS", default_value_t = 30_000,
          value_parser = clap::value_parser!(u64).range(1..))]
    notify_retry_base_ms: u64,
    /// Attempts of a delivery before it is given up.
    #[arg(long, value_name = "N", default_value_t = 8,
          value_parser = clap::value_parser!(u32).range(1..=30))]
    notify_attempts: u32,
    /// The most one delivery attempt may take, seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 10,
          value_parser = clap::value_parser!(u64).range(1..=300))]
    notify_timeout: u64,
}

impl NotifyFlags {
    fn settings(self) -> Result<NotifySettings, String> {
        let settings = NotifySettings {
            default_url: None,
            allow: std::sync::Arc::new(Allowlist::parse(&self.notify_allow)),
            backoff: Backoff {
                base: Duration::from_millis(self.notify_retry_base_ms),
                max_attempts: self.notify_attempts,
            },
            timeout: Duration::from_secs(self.notify_timeout),
        };
        let default_url = match self.notify_default.as_deref() {
            None | Some("") => None,
            Some(url) => settings
                .destination(Some(url))
                .map_err(|e| format!("--notify-default: {e}"))?,
        };
        Ok(NotifySettings {
            default_url,
            ..settings
        })
    }
}

#[derive(Debug, Args)]
struct Migrate {
    /// The embedded farm's data folder (its dusk.sqlite and objects).
    #[arg(long)]
    data: PathBuf,
    /// The PostgreSQL database to copy into.
    #[arg(long, value_name = "URL")]
    to_database: String,
    /// The objects to copy into: s3://BUCKET/PREFIX.
    #[arg(long, value_name = "URL")]
    to_objects: String,
    #[command(flatten)]
    s3: S3Flags,
}

impl Serve {
    fn config(self) -> Result<Config, String> {
        let Some(data) = self.data else {
            return Err("--data DIR is required (see --help)".into());
        };
        if !(self.verify_fraction.is_finite() && (0.0..=1.0).contains(&self.verify_fraction)) {
            return Err("--verify-fraction must be between 0 and 1".into());
        }
        if !(self.header_timeout.is_finite() && (0.1..=3600.0).contains(&self.header_timeout)) {
            return Err("--header-timeout must be between 0.1 and 3600 seconds".into());
        }
        if self
            .retain_days
            .is_some_and(|d| !(d.is_finite() && d >= 0.0))
        {
            return Err("--retain-days must be a number of days, 0 or more".into());
        }
        if !(self.lease_seconds.is_finite() && self.lease_seconds > 0.0) {
            return Err("--lease-seconds must be a positive number".into());
        }
        let secure_cookies = self.tls_cert.is_some();
        Ok(Config {
            s3: self.s3.options(),
            data,
            listen: self.listen,
            client_token_file: self.client_token_file,
            worker_token_file: self.worker_token_file,
            database: self.database,
            objects: self.objects,
            replica: self.replica,
            max_connections: self.max_connections.map(|n| n as usize),
            header_timeout: Duration::from_secs_f64(self.header_timeout),
            tls: match (self.tls_cert, self.tls_key) {
                (Some(cert), Some(key)) => Some(TlsFiles { cert, key }),
                (None, None) => None,
                _ => return Err("--tls-cert and --tls-key go together".into()),
            },
            settings: Settings {
                lease_seconds: self.lease_seconds,
                bodies: BodyLimits {
                    job: self.max_job_bytes,
                    asset: self.max_asset_bytes,
                    tile: self.max_tile_bytes,
                },
                jobs: JobLimits {
                    max_frames: self.max_frames,
                    max_attempts: self.max_attempts.max(1),
                    max_tasks: self.max_tasks,
                    ..JobLimits::default()
                },
                database_pool: self.database_pool as usize,
                notify: self.notify.settings()?,
                web_dir: self.web_dir,
                secure_cookies,
                max_event_streams: self.max_event_streams as usize,
                max_lease_waits: self.max_lease_waits as usize,
                require_lease_secrets: self.require_lease_secrets,
                require_worker_credentials: self.require_worker_credentials,
                retain_days: self.retain_days,
                verify_fraction: self.verify_fraction,
                event_window: dusk_coordinator::store::EventWindow {
                    seconds: self.events_keep_seconds.max(1.0),
                    ..Default::default()
                },
            },
        })
    }
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    let cli = Cli::parse();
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
    let result = match (cli.command, cli.serve) {
        (Some(Command::Migrate(m)), _) => runtime.block_on(async {
            let options = m.s3.options();
            dusk_coordinator::migrate::run(&m.data, &m.to_database, &m.to_objects, &options)
                .await
                .map(|report| println!("{report}"))
                .map_err(|e| e.to_string())
        }),
        (Some(Command::WebhookSecret(w)), _) => runtime.block_on(w.run()),
        (Some(Command::Token(t)), _) => runtime.block_on(t.run()),
        (Some(Command::Openapi), _) => dusk_coordinator::routes::openapi::json()
            .map(|text| print!("{text}"))
            .map_err(|e| format!("the OpenAPI document: {e}")),
        (None, serve) => match serve.config() {
            Ok(config) => runtime.block_on(run(config)).map_err(|e| e.to_string()),
            Err(e) => {
                eprintln!("dusk-coordinator: {e}");
                return ExitCode::from(2);
            }
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dusk-coordinator: {e}");
            ExitCode::FAILURE
        }
    }
}
