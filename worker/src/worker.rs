//! The worker loop: lease a task, load its job's scene, render, upload;
//! and what to do when a step goes wrong.
//!
//! Failures come in three kinds, each with its own answer:
//!
//! - **the job's** (the scene does not validate, a mesh is malformed, an
//!   asset is missing): `fail` the task with the renderer's whole message,
//!   so the coordinator can try another worker and, after its attempt
//!   limit, fail the job with a reason the user can act on;
//! - **the coordinator's or the network's** (no answer, a 5xx): retry with
//!   backoff; a task that still cannot be worked on is `release`d, since
//!   the job is not at fault;
//! - **the lease's** (stale: expired and re-leased, or the job cancelled):
//!   the task is no longer ours, so its result is dropped, never uploaded.
//!
//! The worker only stops when asked to (a signal, `--once`, a drain from
//! the farm) or when the coordinator refuses it outright (a wrong token):
//! retrying cannot fix that, and a supervisor should see the worker exit.
//!
//! A drain (`dusk drain`) arrives in answers the worker already gets: a
//! heartbeat's `"drain": true` while it renders, a lease request's
//! `{"drain": true}` otherwise. Either way it finishes the task in hand,
//! takes no other (one handed to it anyway is given back) and exits 0.
//! After a heartbeat's notice it still asks once more, so that the lease
//! answer records the drain as delivered.

use std::sync::Arc;
use std::time::{Duration, Instant};

use dusk_renderer::PrepareError;
use dusk_renderer::Rect;
use tracing::{debug, error, info, warn};

use crate::assets::{AssetCache, AssetError};
use crate::backoff::Backoff;
use crate::chain::full_message;
use crate::client::{Client, ClientError, Lease, LeaseAnswer};
use crate::frames::FrameCache;
use crate::heartbeat::Heartbeat;
use crate::log;
use crate::render::{self, Job, Rendered, SceneCache, TaskError};
use crate::shutdown::Shutdown;

/// Tries of a scene or asset download, a failure report or a release.
const ATTEMPTS: u32 = 5;
/// How long the coordinator may hold a lease request open waiting for
/// work: new work starts at once instead of after a backoff. (A signal
/// does not wait for it: see `shutdown`.)
const LONG_POLL: Duration = Duration::from_secs(5);
/// Tries of a tile upload: the tile is the expensive part, so keep trying
/// for about a default lease (0.5 + 1 + 2 + 4 + 8 + 10 + 10 s).
const UPLOAD_ATTEMPTS: u32 = 8;
/// Failure messages longer than this are cut (a message is for people).
const MAX_MESSAGE: usize = 4000;

/// Why the worker stopped on its own.
#[derive(Debug, thiserror::Error)]
pub enum FatalError {
    #[error("the coordinator does not accept this worker's token ({}); check --token-file or DUSK_WORKER_TOKEN", full_message(.0))]
    Unauthorized(ClientError),
    #[error("the coordinator refuses this worker ({}); check --coordinator", full_message(.0))]
    Refused(ClientError),
}

/// What stopped a task short of a rendered tile.
#[derive(Debug)]
enum Problem {
    /// The job's fault: report it with `fail`.
    Job(TaskError),
    /// The lease is stale or the task gone: drop everything.
    Lost,
    /// The coordinator, the network or this machine: give the task back.
    Unavailable(String),
}

/// Everything the loop needs.
#[derive(Debug)]
pub struct Worker {
    pub client: Client,
    pub name: String,
    pub build: String,
    /// The pools this worker is in (sent with every lease request).
    pub tags: Vec<String>,
    /// The machine's host name, for the farm's list of workers.
    pub host: Option<String>,
    /// A heartbeat said the farm asks this worker to drain.
    pub draining: bool,
    pub once: bool,
    pub pool: rayon::ThreadPool,
    pub assets: AssetCache,
    pub scenes: SceneCache,
    pub frames: FrameCache,
    pub shutdown: Shutdown,
}

impl Worker {
    /// Leases and works on tasks until stopped.
    pub fn run(&mut self) -> Result<(), FatalError> {
        let mut idle = Backoff::idle();
        let mut unreachable = Backoff::network();
        loop {
            if self.shutdown.requested() {
                info!("stopped");
                return Ok(());
            }
            let asked = Instant::now();
            let answer = self.client.lease(
                &self.name,
                &self.build,
                &self.tags,
                self.host.as_deref(),
                LONG_POLL,
            );
            match answer {
                Ok(LeaseAnswer::Drain) => {
                    info!("drained: the farm asked this worker to take no more tasks; exiting");
                    return Ok(());
                }
                Ok(LeaseAnswer::Task(lease)) => {
                    idle.reset();
                    if self.shutdown.requested() || self.draining {
                        self.give_back(&lease);
                        if self.draining {
                            info!("drained: exiting");
                        } else {
                            info!("stopped");
                        }
                        return Ok(());
                    }
                    let worked = self.task(&lease);
                    if self.once {
                        return Ok(());
                    }
                    if worked {
                        unreachable.reset();
                    } else {
                        // Given back for want of the coordinator or of this
                        // machine's disk: wait before taking work again.
                        self.shutdown.sleep(unreachable.next_delay());
                    }
                }
                Ok(LeaseAnswer::Nothing) if self.draining => {
                    info!("drained: exiting");
                    return Ok(());
                }
                Ok(LeaseAnswer::Nothing) => {
                    unreachable.reset();
                    if self.once {
                        info!("no task for this worker; exiting (--once)");
                        return Ok(());
                    }
                    // A coordinator that held the request for the whole
                    // long poll has waited for us; one that answered at
                    // once (an older one) gets the idle backoff.
                    if asked.elapsed() < LONG_POLL.mul_f64(0.8) {
                        let delay = idle.next_delay();
                        debug!("no task; asking again in {:.1} s", delay.as_secs_f64());
                        self.shutdown.sleep(delay);
                    }
                }
                Err(e) if e.is_auth() => return Err(FatalError::Unauthorized(e)),
                Err(e) if !e.is_retryable() => return Err(FatalError::Refused(e)),
                Err(e) => {
                    let delay = unreachable.next_delay();
                    warn!(
                        "{}; asking again in {:.1} s",
                        full_message(&e),
                        delay.as_secs_f64()
                    );
                    self.shutdown.sleep(delay);
                }
            }
        }
    }

    /// One leased task, from scene to upload (or failure report); false
    /// when it had to be given back unworked.
    fn task(&mut self, lease: &Lease) -> bool {
        let started = Instant::now();
        let [x, y, width, height] = lease.rect;
        let rect = Rect::new(x, y, width, height);
        debug!(
            task = lease.task,
            job = lease.job,
            frame = lease.frame,
            rect = %show(rect),
            epoch = lease.epoch,
            time = lease.time,
            "leased"
        );
        self.shutdown.set_current(Some(lease.held()));
        let beat = Heartbeat::start(self.client.clone(), lease.held(), lease.lease_seconds);
        let rendered = self.load(lease.job, &beat).and_then(|job| {
            if beat.lost() {
                return Err(Problem::Lost);
            }
            self.render(&job, lease, rect)
        });
        let worked = match rendered {
            _ if beat.lost() => {
                self.lost(lease);
                true
            }
            Ok(tile) => {
                self.upload(lease, rect, tile, started);
                true
            }
            Err(Problem::Job(e)) => {
                self.fail(lease, &full_message(&e));
                true
            }
            Err(Problem::Lost) => {
                self.lost(lease);
                true
            }
            Err(Problem::Unavailable(why)) => {
                warn!(
                    task = lease.task,
                    job = lease.job,
                    "cannot work on the task: {why}; giving it back"
                );
                self.give_back(lease);
                false
            }
        };
        self.draining |= beat.drain_asked();
        drop(beat);
        self.shutdown.set_current(None);
        worked
    }

    /// Renders the leased tile of `job`, from its frame's prepared state
    /// if an earlier tile left it.
    fn render(&mut self, job: &Job, lease: &Lease, rect: Rect) -> Result<Rendered, Problem> {
        let time = job.scene.frame_time(lease.frame);
        let held = self
            .frames
            .get(lease.job, job, time, &self.pool)
            .map_err(|e| Problem::Job(e.into()))?;
        if let Some(seconds) = held.built_seconds {
            debug!(
                job = lease.job,
                frame = lease.frame,
                seconds = format_args!("{seconds:.3}"),
                kept = self.frames.len(),
                prepared_so_far = self.frames.builds(),
                "frame prepared"
            );
        }
        let (frame, format) = (lease.frame, lease.format);
        render::render(job, &held, frame, rect, format, &self.pool, &self.origin())
            .map_err(Problem::Job)
    }

    /// The job's prepared scene: kept from an earlier task, or fetched
    /// with its meshes and prepared now.
    fn load(&mut self, job: u64, beat: &Heartbeat) -> Result<Arc<Job>, Problem> {
        if let Some(prepared) = self.scenes.get(job) {
            self.assets
                .mark_used(prepared.assets.iter().map(String::as_str));
            return Ok(prepared);
        }
        let started = Instant::now();
        let text = retry(ATTEMPTS, || beat.lost(), || self.client.scene(job)).map_err(|e| {
            if e.lease_lost() {
                Problem::Lost
            } else {
                Problem::Unavailable(full_message(&e))
            }
        })?;
        let scene = render::parse(&text).map_err(Problem::Job)?;
        let meshes = render::meshes(&scene);
        let names = || meshes.iter().map(|(sha256, _)| sha256.as_str());
        // Room for what is missing (the scene's own assets stay). The
        // second pass marks every asset used again just before loading,
        // and fetches again any that another worker deleted for space
        // during a long first pass; for an asset already verified it is
        // one file-time update.
        self.assets.make_room(names());
        for (sha256, path) in meshes.iter().chain(&meshes) {
            if beat.lost() {
                return Err(Problem::Lost);
            }
            self.fetch_asset(sha256, path, beat)?;
        }
        let prepared = match render::prepare(scene, self.assets.dir()) {
            Ok(prepared) => prepared,
            // Every mesh file here is a verified cache file, so failing to
            // read one is this machine's fault (deleted for space by
            // another worker after all, I/O, permissions), not the job's.
            Err(TaskError::Prepare(PrepareError::Read { file, source, .. })) => {
                if let Some(name) = file.file_name().and_then(|n| n.to_str()) {
                    self.assets.forget(name);
                }
                return Err(Problem::Unavailable(format!(
                    "cannot read the cached asset {}: {source}",
                    file.display()
                )));
            }
            Err(e) => return Err(Problem::Job(e)),
        };
        // The meshes are in memory now: room for the next job's.
        self.assets.make_room(names());
        for warning in &prepared.prepared.warnings {
            warn!(job, "scene: {warning}");
        }
        info!(
            job,
            meshes = meshes.len(),
            primitives = prepared.prepared.primitive_count(),
            seconds = format_args!("{:.3}", started.elapsed().as_secs_f64()),
            "scene prepared"
        );
        let prepared = Arc::new(prepared);
        for dropped in self.scenes.insert(job, Arc::clone(&prepared)) {
            self.frames.forget_job(dropped);
        }
        Ok(prepared)
    }

    /// Makes sure the cache holds the asset `sha256` (used at `path`).
    fn fetch_asset(&mut self, sha256: &str, path: &str, beat: &Heartbeat) -> Result<(), Problem> {
        let asset_problem = |source: AssetError| {
            if source.is_local() {
                Problem::Unavailable(full_message(&source))
            } else {
                Problem::Job(TaskError::Asset {
                    path: path.to_string(),
                    source,
                })
            }
        };
        if self.assets.lookup(sha256).map_err(asset_problem)?.is_some() {
            return Ok(());
        }
        let started = Instant::now();
        let bytes = retry(ATTEMPTS, || beat.lost(), || self.client.asset(sha256)).map_err(|e| {
            match e.status() {
                Some(404) => Problem::Job(TaskError::MissingAsset {
                    path: path.to_string(),
                    sha256: sha256.to_string(),
                }),
                _ => Problem::Unavailable(full_message(&e)),
            }
        })?;
        self.assets.store(sha256, &bytes).map_err(asset_problem)?;
        debug!(
            asset = sha256,
            bytes = bytes.len(),
            seconds = format_args!("{:.3}", started.elapsed().as_secs_f64()),
            "asset downloaded"
        );
        Ok(())
    }

    /// Uploads a rendered tile, retrying transport failures (the
    /// coordinator accepts a tile at most once, and answers a retry of an
    /// upload it took with `already_accepted`, so a duplicate is safe).
    /// Only the upload's own answer says whether the lease is lost: a
    /// heartbeat refused after a coordinator restart may mean the tile went
    /// in just before it.
    fn upload(&self, lease: &Lease, rect: Rect, tile: Rendered, started: Instant) {
        let Rendered {
            bytes,
            format,
            mut report,
            time,
            prepare_seconds,
            encode_seconds,
            frame_reused,
        } = tile;
        let uploading = Instant::now();
        if !lease.logs {
            report.log = None;
        }
        let result = retry(
            UPLOAD_ATTEMPTS,
            || false,
            || {
                self.client
                    .upload_tile(&lease.held(), &report, (format, &bytes))
            },
        );
        match result {
            Ok(accepted) => info!(
                task = lease.task,
                job = lease.job,
                frame = lease.frame,
                rect = %show(rect),
                time = format_args!("{time:.4}"),
                render_seconds = format_args!("{:.3}", report.wall_seconds),
                cpu_seconds = format_args!("{:.3}", report.cpu_seconds),
                prepare_seconds = format_args!("{prepare_seconds:.3}"),
                encode_seconds = format_args!("{encode_seconds:.4}"),
                upload_seconds = format_args!("{:.4}", uploading.elapsed().as_secs_f64()),
                frame_reused,
                seconds = format_args!("{:.3}", started.elapsed().as_secs_f64()),
                frame_done = accepted.frame_done,
                already_accepted = accepted.already_accepted,
                "tile uploaded"
            ),
            Err(e) if e.lease_lost() => self.lost(lease),
            Err(e) if e.is_retryable() => error!(
                task = lease.task,
                job = lease.job,
                "cannot upload the tile ({}); it will be rendered again when the lease expires",
                full_message(&e)
            ),
            // The coordinator will not take this tile (not its size, too
            // large): retrying the same bytes cannot help.
            Err(e) => self.fail(lease, &full_message(&e)),
        }
    }

    /// Reports a task that cannot be rendered.
    fn fail(&self, lease: &Lease, message: &str) {
        let message = self.without_local_paths(message);
        let message = cut(&message, MAX_MESSAGE);
        warn!(
            task = lease.task,
            job = lease.job,
            frame = lease.frame,
            "task failed: {message}"
        );
        let log = lease
            .logs
            .then(|| log::failed(&self.origin(), lease.frame, lease.time, message));
        let reported = retry(
            ATTEMPTS,
            || false,
            || {
                self.client
                    .fail(&lease.held(), &self.name, (message, log.as_deref()))
            },
        );
        match reported {
            Ok(()) => {}
            Err(e) if e.lease_lost() => {
                debug!(task = lease.task, "failure not reported: lease lost")
            }
            Err(e) => warn!(
                task = lease.task,
                "cannot report the failure ({}); the lease will expire",
                full_message(&e)
            ),
        }
    }

    /// `message` with this machine's asset cache folder left out: a mesh is
    /// named by its asset (`mesh asset df3e…`), which means the same on
    /// every worker, never by a path here.
    fn without_local_paths(&self, message: &str) -> String {
        let dir = self.assets.dir().display().to_string();
        message
            .replace(&format!("{dir}/"), "asset ")
            .replace(&dir, "the worker's asset cache")
    }

    /// Who renders, for the render logs.
    fn origin(&self) -> log::Origin<'_> {
        log::Origin {
            worker: &self.name,
            build: &self.build,
            host: self.host.as_deref(),
            threads: self.pool.current_num_threads(),
        }
    }

    /// Gives a task back unrendered.
    fn give_back(&self, lease: &Lease) {
        match retry(ATTEMPTS, || false, || self.client.release(&lease.held())) {
            Ok(()) => info!(task = lease.task, job = lease.job, "task released"),
            Err(e) if e.lease_lost() => {}
            Err(e) => warn!(
                task = lease.task,
                "cannot release the task ({}); its lease will expire",
                full_message(&e)
            ),
        }
    }

    fn lost(&self, lease: &Lease) {
        warn!(
            task = lease.task,
            job = lease.job,
            frame = lease.frame,
            "the lease is no longer ours (expired and re-leased, or the job was cancelled); result dropped"
        );
    }
}

/// Calls `f` until it succeeds, fails in a way no retry can fix, has been
/// tried `attempts` times, or `give_up` says the answer no longer matters;
/// the waits between tries double.
fn retry<T>(
    attempts: u32,
    give_up: impl Fn() -> bool,
    f: impl FnMut() -> Result<T, ClientError>,
) -> Result<T, ClientError> {
    retry_with(Backoff::network(), attempts, give_up, f)
}

fn retry_with<T>(
    mut backoff: Backoff,
    attempts: u32,
    give_up: impl Fn() -> bool,
    mut f: impl FnMut() -> Result<T, ClientError>,
) -> Result<T, ClientError> {
    let mut attempt = 1;
    loop {
        match f() {
            Err(e) if e.is_retryable() && attempt < attempts && !give_up() => {
                let delay = backoff.next_delay();
                warn!(
                    "{}; trying again in {:.1} s ({attempt}/{})",
                    full_message(&e),
                    delay.as_secs_f64(),
                    attempts - 1
                );
                std::thread::sleep(delay);
                attempt += 1;
            }
            result => return result,
        }
    }
}

/// A rectangle as the renderer's messages write it: x,y,width,height.
fn show(r: Rect) -> String {
    format!("{},{},{},{}", r.x, r.y, r.width, r.height)
}

/// At most `max` bytes of `text`, cut at a character boundary.
fn cut(text: &str, max: usize) -> &str {
    if text.len() <= max {
        return text;
    }
    let mut end = max;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    &text[..end]
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;

    #[test]
    fn retry_stops_on_success_on_a_final_error_and_after_its_attempts() {
        let error = |status| ClientError::Unexpected {
            call: "GET /x".into(),
            status,
            detail: String::new(),
        };
        let fast = || Backoff::new(Duration::from_millis(1), Duration::from_millis(1));
        let mut calls = 0;
        let r = retry_with(
            fast(),
            5,
            || false,
            || {
                calls += 1;
                if calls < 2 {
                    Err(error(503))
                } else {
                    Ok(calls)
                }
            },
        );
        assert_eq!(r.unwrap(), 2);

        let mut calls = 0;
        let r: Result<(), _> = retry_with(
            fast(),
            5,
            || false,
            || {
                calls += 1;
                Err(error(400))
            },
        );
        assert!(r.is_err());
        assert_eq!(calls, 1, "a 400 is not retried");

        let mut calls = 0;
        let r: Result<(), _> = retry_with(
            fast(),
            2,
            || false,
            || {
                calls += 1;
                Err(error(500))
            },
        );
        assert!(r.is_err());
        assert_eq!(calls, 2);

        let mut calls = 0;
        let r: Result<(), _> = retry_with(
            fast(),
            5,
            || true,
            || {
                calls += 1;
                Err(error(500))
            },
        );
        assert!(r.is_err());
        assert_eq!(calls, 1, "no retry once the answer no longer matters");
    }

    #[test]
    fn messages_are_cut_at_a_character() {
        assert_eq!(cut("abc", 10), "abc");
        assert_eq!(cut("a×b", 2), "a");
        assert_eq!(show(Rect::new(128, 0, 64, 32)), "128,0,64,32");
    }
}
