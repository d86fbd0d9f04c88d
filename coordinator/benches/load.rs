//! The coordinator alone under a synthetic load: many simulated workers on
//! loopback leasing tiny tasks and uploading 16×16 tiles as fast as they
//! can, against a real server with its real database and objects (fsync
//! and all). Reports tasks completed per second, lease and upload latency
//! percentiles, and the cost of a task in database transactions, object
//! operations and bytes.
//!
//! ```sh
//! cargo bench -p dusk-coordinator --bench load -- [--workers 32] [--tasks 4000]
//!     [--tile N] [--size N] [--waiters N] [--stored N]
//!     [--database postgres://USER@HOST:PORT/DB] [--objects s3://BUCKET[/PREFIX]]
//!     [--replicas N] [--pg-set NAME=VALUE]... [--watch NAME=PID]... [--no-events] [--json]
//! ```
//!
//! Each simulated worker leases a task, sends it one heartbeat and
//! uploads its tile; lease, heartbeat and upload latencies are reported.
//!
//! - `--tile N`: the job's frames split into N×N tiles (`--tasks`
//!   counts frames then: `--tasks 10000 --size 64 --tile 16` is 160,000
//!   tasks, of tiles the coordinator's least size).
//! - `--size N`: frames of N×N pixels (16 by default).
//! - `--waiters N`: N more simulated workers, of a build no job is pinned
//!   to, wait for work the whole run (60 s long polls, asked again at
//!   once): idle workers, as a farm's are between jobs.
//! - `--stored N`: before the run, a job of N one-tile frames is submitted
//!   and cancelled, so its tasks are stored but never leasable.
//!
//! The peak resident memory of the process (coordinator and simulated
//! workers together) is reported at the end.
//!
//! The coordinator is served in-process: each replica is
//! `server::open(&config)` behind `routes::router` on its own loopback
//! port, all on one tokio runtime; the simulated workers run on a second
//! runtime in the same process (so on this 2-core machine the workers'
//! HTTP and the coordinator share the CPU, as do PostgreSQL and the S3
//! server when they are used). The periodic sweep
//! (`server::run`'s lease expiry and frame recovery, one transaction a
//! second) is not run; nothing expires in a run.
//!
//! - Default: today's embedded store, SQLite and objects in a temporary
//!   data folder.
//! - `--database postgres://…/DB`: a server to create a fresh database on
//!   (`CREATE DATABASE load_<pid>_<n>`, dropped at the end); the URL's own
//!   database is only used to create and watch it. Its transactions
//!   (`pg_stat_database.xact_commit`), write transactions (transaction ids
//!   used) and WAL flushes (`pg_stat_wal.wal_sync`, cluster-wide) are
//!   counted per task. `--pg-set NAME=VALUE` is applied with `ALTER
//!   DATABASE … SET` (superuser settings such as `synchronous_commit` or
//!   `commit_delay`, for profiling).
//! - `--objects s3://BUCKET[/PREFIX]`: objects in S3 under
//!   `PREFIX/load-<pid>-<n>`, deleted at the end; the endpoint comes from
//!   `AWS_ENDPOINT_URL`, credentials from `AWS_ACCESS_KEY_ID` and
//!   `AWS_SECRET_ACCESS_KEY`. `file:DIR` works too.
//! - `--replicas N`: N servers, each with its own data folder, sharing the
//!   token files, the database and the objects (a shared `file:` folder
//!   unless `--objects` says otherwise); simulated worker `w` talks to
//!   replica `w mod N`. Needs `--database postgres://…`.
//!
//! - Each replica writes and follows the dashboard's event log as a served
//!   one does (`events::hub::run`); `--no-events` leaves that out, to
//!   measure what the events cost.
//! - `--watch NAME=PID`: also count the CPU time of that process and its
//!   children (PostgreSQL's postmaster, the S3 server), beside the
//!   coordinator's and the simulated workers' own (which run on a tokio
//!   runtime of their own, told apart by thread name).
//!
//! The job is submitted, then every replica is closed and opened again
//! (so the database's statistics are flushed by the backends' exits and
//! the count starts after the submission), then the workers run. The time
//! is from the first lease to the last upload answered; the frames still
//! being written then are waited for and their lag reported separately.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use dusk_coordinator::accept::finish_pending;
use dusk_coordinator::routes::router;
use dusk_coordinator::server::connections;
use dusk_coordinator::server::{Config, open};
use dusk_coordinator::state::{AppState, Settings};
use serde_json::{Value, json};

/// What to run.
#[derive(Debug)]
struct Options {
    workers: usize,
    tasks: usize,
    tile: Option<usize>,
    /// The frames' side, pixels.
    size: usize,
    waiters: usize,
    stored: usize,
    database: Option<String>,
    objects: Option<String>,
    replicas: usize,
    pg_set: Vec<String>,
    /// Other processes whose CPU time to count: `NAME=PID`.
    watch: Vec<(String, u32)>,
    /// Run no event writer or reader (their cost, by difference).
    no_events: bool,
    json: bool,
}

fn usage(message: &str) -> ! {
    eprintln!(
        "load: {message}\nusage: load [--workers N] [--tasks N] [--tile N] [--size N] [--waiters N] \
         [--stored N] [--database URL] [--objects URL] \
         [--replicas N] [--pg-set NAME=VALUE]... [--watch NAME=PID]... [--no-events] [--json]"
    );
    std::process::exit(2);
}

impl Options {
    fn parse() -> Self {
        let mut o = Self {
            workers: 32,
            tasks: 4000,
            tile: None,
            size: 16,
            waiters: 0,
            stored: 0,
            database: None,
            objects: None,
            replicas: 1,
            pg_set: Vec::new(),
            watch: Vec::new(),
            no_events: false,
            json: false,
        };
        let mut args = std::env::args().skip(1);
        while let Some(flag) = args.next() {
            let mut value = || {
                args.next()
                    .unwrap_or_else(|| usage(&format!("{flag} needs a value")))
            };
            let number = |v: String| -> usize {
                v.parse()
                    .ok()
                    .filter(|n| *n > 0)
                    .unwrap_or_else(|| usage(&format!("{flag}: {v:?} is not a positive number")))
            };
            match flag.as_str() {
                "--workers" => o.workers = number(value()),
                "--tasks" => o.tasks = number(value()),
                "--tile" => o.tile = Some(number(value())),
                "--size" => o.size = number(value()),
                "--waiters" => o.waiters = number(value()),
                "--stored" => o.stored = number(value()),
                "--replicas" => o.replicas = number(value()),
                "--database" => o.database = Some(value()),
                "--objects" => o.objects = Some(value()),
                "--pg-set" => o.pg_set.push(value()),
                "--watch" => {
                    let v = value();
                    let watched = v
                        .split_once('=')
                        .and_then(|(n, p)| Some((n.to_string(), p.parse().ok()?)));
                    o.watch
                        .push(watched.unwrap_or_else(|| {
                            usage(&format!("--watch {v:?}: expected NAME=PID"))
                        }));
                }
                "--json" => o.json = true,
                "--no-events" => o.no_events = true,
                // What cargo bench passes to every bench.
                "--bench" => {}
                other => usage(&format!("unknown argument {other:?}")),
            }
        }
        let postgres = o.database.as_deref().is_some_and(is_postgres);
        if o.replicas > 1 && !postgres {
            usage("--replicas above 1 needs --database postgres://… (SQLite is one coordinator)");
        }
        if !o.pg_set.is_empty() && !postgres {
            usage("--pg-set needs --database postgres://…");
        }
        o
    }
}

fn is_postgres(url: &str) -> bool {
    url.starts_with("postgres://") || url.starts_with("postgresql://")
}

/// `url` naming database `name` instead of its own.
fn with_database(url: &str, name: &str) -> String {
    let (scheme, rest) = url.split_once("://").unwrap_or(("postgres", url));
    let (authority, tail) = rest.split_once('/').unwrap_or((rest, ""));
    let query = tail
        .split_once('?')
        .map(|(_, q)| format!("?{q}"))
        .unwrap_or_default();
    format!("{scheme}://{authority}/{name}{query}")
}

/// A name no other run uses: this process and a clock reading.
fn run_name() -> String {
    let n = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() % 1_000_000_000);
    format!("{}_{n}", std::process::id())
}

/// PostgreSQL's counters over a run.
#[derive(Debug, Default, Clone, Copy)]
struct PgStats {
    /// Transactions of the bench's database (`xact_commit + xact_rollback`;
    /// every statement outside an explicit transaction is one, reads and
    /// unnamed prepares included).
    transactions: i64,
    rollbacks: i64,
    /// Transaction ids handed out, cluster-wide: write transactions.
    xids: i64,
    /// WAL flushes (`pg_stat_wal.wal_sync`), records and bytes, cluster-wide.
    wal_syncs: i64,
    wal_records: i64,
    wal_bytes: i64,
}

impl std::ops::Sub for PgStats {
    type Output = Self;
    fn sub(self, b: Self) -> Self {
        Self {
            transactions: self.transactions - b.transactions,
            rollbacks: self.rollbacks - b.rollbacks,
            xids: self.xids - b.xids,
            wal_syncs: self.wal_syncs - b.wal_syncs,
            wal_records: self.wal_records - b.wal_records,
            wal_bytes: self.wal_bytes - b.wal_bytes,
        }
    }
}

/// A fresh database on a PostgreSQL server, and a connection to the
/// server's own database to create, watch and drop it.
struct FreshDatabase {
    admin: tokio_postgres::Client,
    name: String,
    url: String,
}

impl FreshDatabase {
    async fn create(server: &str, settings: &[String]) -> Self {
        let (admin, connection) = tokio_postgres::connect(server, tokio_postgres::NoTls)
            .await
            .unwrap_or_else(|e| panic!("connecting to {server}: {e}"));
        tokio::spawn(async move {
            if let Err(e) = connection.await {
                eprintln!("load: admin connection: {e}");
            }
        });
        let name = format!("load_{}", run_name());
        admin
            .batch_execute(&format!("CREATE DATABASE {name}"))
            .await
            .unwrap();
        for setting in settings {
            let (key, value) = setting
                .split_once('=')
                .unwrap_or_else(|| usage(&format!("--pg-set {setting:?}: expected NAME=VALUE")));
            admin
                .batch_execute(&format!(
                    "ALTER DATABASE {name} SET {key} = '{}'",
                    value.replace('\'', "''")
                ))
                .await
                .unwrap();
        }
        let url = with_database(server, &name);
        Self { admin, name, url }
    }

    /// The counters now. Call when no session of the database is open
    /// (a backend flushes its statistics when it exits, and otherwise up
    /// to 10 s late).
    async fn stats(&self) -> PgStats {
        let row = self
            .admin
            .query_one(
                "SELECT d.xact_commit + d.xact_rollback, d.xact_rollback,
                        pg_snapshot_xmax(pg_current_snapshot())::text::bigint,
                        w.wal_sync, w.wal_records, w.wal_bytes::bigint
                 FROM pg_stat_database d, pg_stat_wal w WHERE d.datname = $1",
                &[&self.name],
            )
            .await
            .unwrap();
        PgStats {
            transactions: row.get(0),
            rollbacks: row.get(1),
            xids: row.get(2),
            wal_syncs: row.get(3),
            wal_records: row.get(4),
            wal_bytes: row.get(5),
        }
    }

    /// Waits until no session of the database is open.
    async fn wait_closed(&self) {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let n: i64 = self
                .admin
                .query_one(
                    "SELECT COUNT(*) FROM pg_stat_activity WHERE datname = $1",
                    &[&self.name],
                )
                .await
                .unwrap()
                .get(0);
            if n == 0 {
                return;
            }
            assert!(
                Instant::now() < deadline,
                "{n} sessions of {} still open after 30 s",
                self.name
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    async fn drop_database(self) {
        self.admin
            .batch_execute(&format!("DROP DATABASE {} WITH (FORCE)", self.name))
            .await
            .unwrap();
    }
}

/// One coordinator replica served in-process.
struct Replica {
    state: AppState,
    url: String,
    stop: tokio::sync::oneshot::Sender<()>,
    serving: tokio::task::JoinHandle<()>,
    /// The event log's writer and reader, unless `--no-events`.
    events: Option<tokio::task::JoinHandle<()>>,
}

async fn start(configs: &[Config], events: bool) -> Vec<Replica> {
    let mut replicas = Vec::new();
    for config in configs {
        let state = open(config).await.unwrap();
        let events =
            events.then(|| tokio::spawn(dusk_coordinator::events::hub::run(state.clone())));
        let listener = tokio::net::TcpListener::bind(config.listen).await.unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let app = router(state.clone());
        let limits = connections::Limits::for_descriptors(connections::raise_descriptor_limit());
        let serving = tokio::spawn(connections::serve(
            listener,
            None,
            app,
            limits,
            state.connections.clone(),
            async {
                let _ = stopped.await;
            },
        ));
        replicas.push(Replica {
            state,
            url,
            stop,
            serving,
            events,
        });
    }
    replicas
}

/// Stops serving and drops the replicas' state (closing their databases).
async fn stop(replicas: Vec<Replica>) {
    for r in replicas {
        let _ = r.stop.send(());
        if let Some(events) = &r.events {
            events.abort();
        }
        let serving = r.serving;
        if tokio::time::timeout(Duration::from_secs(10), serving)
            .await
            .is_err()
        {
            eprintln!("load: a replica did not stop serving within 10 s");
        }
        drop(r.state);
    }
}

/// What one simulated worker saw.
#[derive(Debug, Default)]
struct WorkerLog {
    leases: Vec<Duration>,
    heartbeats: Vec<Duration>,
    uploads: Vec<Duration>,
    empty_leases: usize,
}

fn percentile(sorted: &[Duration], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i].as_secs_f64() * 1e3
}

/// The object operations of one task on this path, from the code
/// (`accept::accept_tile`, `accept::FinishFrame::run`, `objects::*`): a
/// one-tile frame is assembled by the replica that accepted its tile,
/// from its in-memory canvas, so no tile is read back.
fn object_ops(objects: &str) -> &'static str {
    if objects.starts_with("s3") {
        "4 S3 requests: PUT tile, PUT frame, LIST the frame's tiles, DELETE the tile"
    } else {
        "2 durable files (tile, frame: each write + fsync + rename + folder fsync = 2 fsyncs), \
         1 folder removal"
    }
}

/// The fields of a `/proc/…/stat` line after the command name (the first
/// is field 3, the state).
fn stat_fields(path: &str) -> Option<Vec<u64>> {
    let line = std::fs::read_to_string(path).ok()?;
    let rest = line.rsplit_once(')')?.1;
    Some(
        rest.split_whitespace()
            .map(|f| f.parse().unwrap_or(0))
            .collect(),
    )
}

/// Clock ticks a second of `/proc` times (`sysconf(_SC_CLK_TCK)`, 100 on
/// Linux everywhere that matters here).
const TICKS: f64 = 100.0;

/// CPU seconds used so far by `pid` (all its threads), its reaped
/// children and its live children: a PostgreSQL cluster's postmaster
/// counts its backends, also those that have exited.
fn tree_cpu(pid: u32) -> Option<f64> {
    let own = stat_fields(&format!("/proc/{pid}/stat"))?;
    // utime, stime, cutime, cstime: fields 14-17.
    let mut ticks: u64 = own.get(11..15)?.iter().sum();
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let name = entry.file_name();
        let Some(child) = name
            .to_str()
            .filter(|n| n.bytes().all(|b| b.is_ascii_digit()))
        else {
            continue;
        };
        if let Some(f) = stat_fields(&format!("/proc/{child}/stat"))
            && f.get(1) == Some(&u64::from(pid))
        {
            ticks += f.get(11..13).map_or(0, |t| t.iter().sum());
        }
    }
    Some(ticks as f64 / TICKS)
}

/// The thread-name prefix of the simulated workers' runtime.
const SIM_THREADS: &str = "load-sim";

/// CPU seconds used so far by this process, and by its simulated workers'
/// threads among them.
fn own_cpu() -> (f64, f64) {
    let total = stat_fields("/proc/self/stat")
        .and_then(|f| f.get(11..13).map(|t| t.iter().sum::<u64>()))
        .unwrap_or(0);
    let mut sim = 0;
    for entry in std::fs::read_dir("/proc/self/task")
        .into_iter()
        .flatten()
        .flatten()
    {
        let dir = entry.path();
        let comm = std::fs::read_to_string(dir.join("comm")).unwrap_or_default();
        if comm.starts_with(SIM_THREADS) {
            sim += stat_fields(&dir.join("stat").to_string_lossy())
                .and_then(|f| f.get(11..13).map(|t| t.iter().sum::<u64>()))
                .unwrap_or(0);
        }
    }
    (total as f64 / TICKS, sim as f64 / TICKS)
}

/// CPU seconds by part: the coordinator (this process but the simulated
/// workers), the simulated workers, and each watched process tree.
fn cpu_now(watch: &[(String, u32)]) -> Vec<(String, f64)> {
    let (total, sim) = own_cpu();
    let mut parts = vec![
        ("coordinator".to_string(), total - sim),
        ("simulated workers".to_string(), sim),
    ];
    for (name, pid) in watch {
        parts.push((name.clone(), tree_cpu(*pid).unwrap_or(f64::NAN)));
    }
    parts
}

/// Submits a job of `frames` frames of `size`×`size` of `scene` (split
/// into tiles of `tile`, if given); its id.
async fn submit(
    http: &reqwest::Client,
    (url, token): (&str, &str),
    scene: &Value,
    (frames, size): (usize, usize),
    tile: Option<usize>,
) -> i64 {
    let mut body = json!({
        "scene": scene,
        "overrides": {"width": size, "height": size, "numFrames": frames, "timeIncrement": 0.001},
        "name": "load",
    });
    if let Some(tile) = tile {
        body["split"] = json!({ "tile": tile });
    }
    let submitted: Value = http
        .post(format!("{url}/v1/jobs"))
        .bearer_auth(token)
        .json(&body)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    submitted["id"]
        .as_i64()
        .unwrap_or_else(|| panic!("{submitted}"))
}

/// A grey PNG of every tile size a `size`×`size` frame split into
/// `tile`s has.
fn tile_pngs(
    tile: Option<usize>,
    size: usize,
) -> std::sync::Arc<std::collections::HashMap<(u64, u64), Vec<u8>>> {
    let size = size as u32;
    let t = tile.map_or(size, |t| t as u32).min(size);
    let sizes = [t, size - (size / t) * t].into_iter().filter(|&n| n > 0);
    let mut pngs = std::collections::HashMap::new();
    for w in sizes.clone() {
        for h in sizes.clone() {
            let pixels = vec![40; (w * h * 3) as usize];
            let png = dusk_renderer::film::encode_png(w, h, &pixels).unwrap();
            pngs.insert((u64::from(w), u64::from(h)), png);
        }
    }
    std::sync::Arc::new(pngs)
}

/// Pins the job to this build, as its first lease does, so that the idle
/// workers (of another build) never get its tasks: one lease, released.
async fn pin_build(url: &str, token: &str) {
    let http = reqwest::Client::new();
    let lease: Value = http
        .post(format!("{url}/v1/lease"))
        .bearer_auth(token)
        .json(&json!({"worker": "pin", "build": dusk_renderer::BUILD}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let released = http
        .post(format!("{url}/v1/tasks/{}/release", lease["task"]))
        .bearer_auth(token)
        .json(&json!({"epoch": lease["epoch"]}))
        .send()
        .await
        .unwrap();
    assert!(
        released.status().is_success(),
        "releasing the pinning lease"
    );
}

/// `n` simulated idle workers, of a build no job is pinned to, each
/// asking for work with 60 s long polls until aborted.
fn idle_waiters(
    sim: &tokio::runtime::Handle,
    urls: &[String],
    token: &str,
    n: usize,
) -> Vec<tokio::task::JoinHandle<()>> {
    let http = reqwest::Client::new();
    (0..n)
        .map(|w| {
            let (http, token) = (http.clone(), token.to_string());
            let url = urls[w % urls.len()].clone();
            sim.spawn(async move {
                loop {
                    let asked = http
                        .post(format!("{url}/v1/lease"))
                        .bearer_auth(&token)
                        .json(&json!({
                            "worker": format!("idle-{w}"),
                            "build": "an-idle-build",
                            "wait_seconds": 60
                        }))
                        .send()
                        .await;
                    if let Ok(r) = asked
                        && r.status() != reqwest::StatusCode::NO_CONTENT
                    {
                        fail(&format!("an idle worker's lease: {}", r.status()));
                    }
                }
            })
        })
        .collect()
}

/// The peak resident memory of this process so far, MiB (`VmHWM`).
fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// Stops the run on a simulated worker's failure, without a backtrace
/// from every worker.
fn fail(what: &str) -> ! {
    eprintln!("load: {what}");
    std::process::exit(1);
}

fn main() {
    let o = Options::parse();
    let base = std::env::temp_dir().join(format!("dusk-load-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    // The simulated workers run on a runtime of their own, as a separate
    // process would, so that the coordinator's CPU time can be told from
    // theirs (by thread name).
    let sim = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name(SIM_THREADS)
        .build()
        .unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("load-coordinator")
        .build()
        .unwrap();
    rt.block_on(run(o, base, sim.handle().clone()));
}

async fn run(o: Options, base: PathBuf, sim: tokio::runtime::Handle) {
    let fresh = match o.database.as_deref() {
        Some(url) if is_postgres(url) => Some(FreshDatabase::create(url, &o.pg_set).await),
        _ => None,
    };
    let database = match &fresh {
        Some(f) => Some(f.url.clone()),
        None => o.database.clone(),
    };
    let objects = match o.objects.as_deref() {
        Some(url) if url.starts_with("s3://") => Some(format!(
            "{}/load-{}",
            url.trim_end_matches('/'),
            run_name().replace('_', "-")
        )),
        Some(url) => Some(url.to_string()),
        None if o.replicas > 1 => Some(format!("file:{}", base.join("objects").display())),
        None => None,
    };
    let objects_label = objects.clone().unwrap_or_else(|| "data folder".into());
    let configs: Vec<Config> = (0..o.replicas)
        .map(|i| {
            let data = if o.replicas == 1 {
                base.clone()
            } else {
                base.join(format!("replica-{i}"))
            };
            let mut config =
                Config::local(data, "127.0.0.1:0".parse().unwrap(), Settings::default());
            config.client_token_file = Some(base.join("client.token"));
            config.worker_token_file = Some(base.join("worker.token"));
            config.database = database.clone();
            config.objects = objects.clone();
            config.replica = Some(format!("load-{i}"));
            config
        })
        .collect();

    // Submit, then close and open again, so the count starts here.
    let replicas = start(&configs, !o.no_events).await;
    let read = |f: &str| {
        std::fs::read_to_string(base.join(f))
            .unwrap()
            .trim()
            .to_string()
    };
    let (client_token, worker_token) = (read("client.token"), read("worker.token"));
    let scene_file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/minimal.json");
    let scene: Value = serde_json::from_str(&std::fs::read_to_string(scene_file).unwrap()).unwrap();
    let http = reqwest::Client::new();
    if o.stored > 0 {
        let at = (replicas[0].url.as_str(), client_token.as_str());
        let stored = submit(&http, at, &scene, (o.stored, 16), None).await;
        let cancelled = http
            .post(format!("{}/v1/jobs/{stored}/cancel", replicas[0].url))
            .bearer_auth(&client_token)
            .send()
            .await
            .unwrap();
        assert!(cancelled.status().is_success(), "cancelling job {stored}");
    }
    let at = (replicas[0].url.as_str(), client_token.as_str());
    let job = submit(&http, at, &scene, (o.tasks, o.size), o.tile).await;
    let tiles_per_frame = o.tile.map_or(1, |t| o.size.div_ceil(t).pow(2));
    let total_tasks = o.tasks * tiles_per_frame;
    drop(http);
    stop(replicas).await;
    if let Some(f) = &fresh {
        f.wait_closed().await;
    }
    let before = match &fresh {
        Some(f) => Some(f.stats().await),
        None => None,
    };
    let replicas = start(&configs, !o.no_events).await;
    let urls: Vec<String> = replicas.iter().map(|r| r.url.clone()).collect();

    if o.waiters > 0 {
        pin_build(&urls[0], &worker_token).await;
    }
    let waiting = idle_waiters(&sim, &urls, &worker_token, o.waiters);
    if o.waiters > 0 {
        let deadline = Instant::now() + Duration::from_secs(60);
        while replicas
            .iter()
            .map(|r| r.state.lease_waits.waiting())
            .sum::<usize>()
            < o.waiters
        {
            assert!(
                Instant::now() < deadline,
                "the idle workers never all waited"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
    let tiles = tile_pngs(o.tile, o.size);
    let uploaded = std::sync::Arc::new(AtomicU64::new(0));
    let http = reqwest::Client::new();
    let cpu_before = cpu_now(&o.watch);
    let started = Instant::now();
    let mut handles = Vec::new();
    for w in 0..o.workers {
        let run_started = started;
        let url = urls[w % urls.len()].clone();
        let (http, token, tiles, uploaded) = (
            http.clone(),
            worker_token.clone(),
            tiles.clone(),
            uploaded.clone(),
        );
        handles.push(sim.spawn(async move {
            let mut log = WorkerLog::default();
            loop {
                let t = Instant::now();
                let r = http
                    .post(format!("{url}/v1/lease"))
                    .bearer_auth(&token)
                    .json(&json!({"worker": format!("sim-{w}"), "build": dusk_renderer::BUILD}))
                    .send()
                    .await
                    .unwrap_or_else(|e| fail(&format!("lease: {e}")));
                log.leases.push(t.elapsed());
                if r.status() == reqwest::StatusCode::NO_CONTENT {
                    log.empty_leases += 1;
                    return log;
                }
                if !r.status().is_success() {
                    fail(&format!("lease: {}", r.text().await.unwrap_or_default()));
                }
                let lease: Value = r.json().await.unwrap_or_else(|e| fail(&format!("lease: {e}")));
                let leased = t.elapsed();
                let t = Instant::now();
                let beat = http
                    .post(format!("{url}/v1/tasks/{}/heartbeat", lease["task"]))
                    .bearer_auth(&token)
                    .json(&json!({"epoch": lease["epoch"]}))
                    .send()
                    .await
                    .unwrap_or_else(|e| fail(&format!("heartbeat: {e}")));
                if !beat.status().is_success() {
                    fail(&format!("heartbeat: {}", beat.text().await.unwrap_or_default()));
                }
                log.heartbeats.push(t.elapsed());
                let tile = &tiles[&(lease["rect"][2].as_u64().unwrap_or(16), lease["rect"][3].as_u64().unwrap_or(16))];
                let t = Instant::now();
                let put = http
                    .put(format!(
                        "{url}/v1/tasks/{}/tile?epoch={}&wall_seconds=0&cpu_seconds=0&variance=0&pixels=0&passes=1",
                        lease["task"], lease["epoch"]
                    ))
                    .bearer_auth(&token)
                    .body(tile.clone())
                    .send()
                    .await
                    .unwrap_or_else(|e| fail(&format!("upload: {e}")));
                let status = put.status();
                let answer = put.text().await.unwrap_or_default();
                log.uploads.push(t.elapsed());
                if !status.is_success() {
                    fail(&format!(
                        "upload: {status}: {answer} (the lease took {leased:?}, the upload {:?}; \
                         {:.1} s into the run)",
                        t.elapsed(),
                        run_started.elapsed().as_secs_f64()
                    ));
                }
                uploaded.fetch_add(tile.len() as u64, Ordering::Relaxed);
            }
        }));
    }
    let (mut leases, mut uploads, mut beats, mut empty) = (Vec::new(), Vec::new(), Vec::new(), 0);
    for h in handles {
        let log = h.await.unwrap();
        leases.extend(log.leases);
        uploads.extend(log.uploads);
        beats.extend(log.heartbeats);
        empty += log.empty_leases;
    }
    let wall = started.elapsed().as_secs_f64();
    for w in waiting {
        w.abort();
    }
    // The frames still being written after the last answer. A frame whose
    // writing failed (s3s-fs answers some LISTs 500 under concurrent
    // deletes) is finished by the replicas' sweep once its claim lapses,
    // as `server::run`'s would.
    let mut polls = 0;
    let mut swept = 0;
    loop {
        polls += 1;
        let record = replicas[0].state.store.job(job).await.unwrap();
        if record.state == "done" {
            break;
        }
        if polls % 20 == 0 {
            for r in &replicas {
                match finish_pending(&r.state, false).await {
                    Ok(n) => swept += n,
                    Err(e) => eprintln!("load: sweep: {e}"),
                }
            }
        }
        assert!(
            record.state == "running" && started.elapsed() < Duration::from_secs(600),
            "job {job} is {} after {:.0} s",
            record.state,
            started.elapsed().as_secs_f64()
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let written = started.elapsed().as_secs_f64();
    let cpu: Vec<(String, f64)> = cpu_now(&o.watch)
        .into_iter()
        .zip(cpu_before)
        .map(|((name, after), (_, before))| (name, after - before))
        .collect();
    drop(http);
    leases.sort_unstable();
    uploads.sort_unstable();
    beats.sort_unstable();
    assert_eq!(uploads.len(), total_tasks, "every task uploaded once");
    let bytes = uploaded.load(Ordering::Relaxed) as f64 / total_tasks as f64;

    // The objects left (the frames) go: S3 keeps them otherwise. Best
    // effort: s3s-fs answers a LIST 500 when an object under the prefix is
    // deleted while it walks (the last frames' tiles may still be going).
    if objects.as_deref().is_some_and(|u| u.starts_with("s3://"))
        && let Err(e) = replicas[0].state.objects.delete_prefix("jobs/").await
    {
        eprintln!("load: deleting the run's objects: {e} (left in place)");
    }
    stop(replicas).await;
    let pg = match &fresh {
        Some(f) => {
            f.wait_closed().await;
            Some(f.stats().await - before.unwrap_or_default())
        }
        None => None,
    };

    let tasks = total_tasks as f64;
    let per = |n: i64| n as f64 / tasks;
    let store = if fresh.is_some() {
        "postgres"
    } else {
        "sqlite"
    };
    let split = o.tile.map_or_else(
        || format!("{0}×{0} frames", o.size),
        |t| format!("{} frames of {1}×{1} in {t}×{t} tiles", o.tasks, o.size),
    );
    println!(
        "{} idle workers waiting throughout; {} tasks of a cancelled job stored; \
         peak resident memory (coordinator and simulated workers) {:.0} MiB",
        o.waiters,
        o.stored,
        peak_rss_mib()
    );
    println!(
        "heartbeat latency p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms ({} heartbeats)",
        percentile(&beats, 0.5),
        percentile(&beats, 0.99),
        percentile(&beats, 1.0),
        beats.len()
    );
    println!(
        "{} simulated workers, {} tasks ({split}), {store}, objects {objects_label}, {} replica(s): \
         {:.0} tasks leased+completed/s ({:.2} s; frames all written {:.0} ms after the last answer, \
         {swept} of them by the sweep); \
         lease latency p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms ({} leases, {empty} empty); \
         upload latency p50 {:.2} ms, p99 {:.2} ms",
        o.workers,
        total_tasks,
        o.replicas,
        tasks / wall,
        wall,
        (written - wall) * 1e3,
        percentile(&leases, 0.5),
        percentile(&leases, 0.99),
        percentile(&leases, 1.0),
        leases.len(),
        percentile(&uploads, 0.5),
        percentile(&uploads, 0.99),
    );
    println!(
        "per task: {bytes:.0} bytes uploaded (the tile; objects written: tile + frame, {:.0} bytes); objects: {}",
        2.0 * bytes,
        object_ops(&objects_label)
    );
    let cpu_ms: Vec<String> = cpu
        .iter()
        .map(|(name, seconds)| format!("{name} {:.2}", seconds * 1e3 / tasks))
        .collect();
    println!(
        "CPU ms per task, first lease to last frame written ({:.2} ms of wall time a task, \
         {} cores): {}",
        written * 1e3 / tasks,
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        cpu_ms.join(", ")
    );
    match pg {
        Some(pg) => println!(
            "per task (postgres, counted; includes the start of {} replica(s), {} worker records, \
             {empty} empty leases and {polls} job polls): {:.2} transactions ({:.3} rolled back), \
             {:.2} write transactions, {:.2} WAL flushes, {:.1} WAL records, {:.0} WAL bytes",
            o.replicas,
            o.workers,
            per(pg.transactions),
            per(pg.rollbacks),
            per(pg.xids),
            per(pg.wal_syncs),
            per(pg.wal_records),
            per(pg.wal_bytes),
        ),
        None => println!(
            "per task (sqlite, from the code): 3 write commits (lease, accept, frame written), \
             each a WAL fsync (synchronous = FULL); reads: task place, live check, done tiles"
        ),
    }
    if o.json {
        let pg_json = pg.map(|pg| {
            json!({
                "transactions_per_task": per(pg.transactions),
                "rollbacks_per_task": per(pg.rollbacks),
                "write_transactions_per_task": per(pg.xids),
                "wal_flushes_per_task": per(pg.wal_syncs),
                "wal_records_per_task": per(pg.wal_records),
                "wal_bytes_per_task": per(pg.wal_bytes),
            })
        });
        println!(
            "{}",
            json!({
                "workers": o.workers,
                "tasks": total_tasks,
                "waiters": o.waiters,
                "stored": o.stored,
                "heartbeat_p50_ms": percentile(&beats, 0.5),
                "heartbeat_p99_ms": percentile(&beats, 0.99),
                "peak_rss_mib": peak_rss_mib(),
                "replicas": o.replicas,
                "store": store,
                "objects": objects_label,
                "seconds": wall,
                "tasks_per_second": tasks / wall,
                "frames_written_lag_ms": (written - wall) * 1e3,
                "frames_finished_by_sweep": swept,
                "lease_p50_ms": percentile(&leases, 0.5),
                "lease_p99_ms": percentile(&leases, 0.99),
                "lease_max_ms": percentile(&leases, 1.0),
                "upload_p50_ms": percentile(&uploads, 0.5),
                "upload_p99_ms": percentile(&uploads, 0.99),
                "leases": leases.len(),
                "empty_leases": empty,
                "bytes_uploaded_per_task": bytes,
                "object_ops_per_task": object_ops(&objects_label),
                "wall_ms_per_task_to_written": written * 1e3 / tasks,
                "cpu_ms_per_task": cpu
                    .iter()
                    .map(|(name, seconds)| (name.clone(), json!(seconds * 1e3 / tasks)))
                    .collect::<serde_json::Map<String, Value>>(),
                "postgres": pg_json,
            })
        );
    }
    if let Some(f) = fresh {
        f.drop_database().await;
    }
    std::fs::remove_dir_all(&base).unwrap();
}
