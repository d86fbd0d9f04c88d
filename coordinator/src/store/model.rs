//! The records the store keeps and answers with, the same for every store.

use dusk_renderer::ErrorSums;

/// Where a task stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskState {
    Queued,
    Leased,
    Done,
    Failed,
    /// Its job was cancelled before the task was done.
    Cancelled,
}

impl TaskState {
    pub const ALL: [Self; 5] = [
        Self::Queued,
        Self::Leased,
        Self::Done,
        Self::Failed,
        Self::Cancelled,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Leased => "leased",
            Self::Done => "done",
            Self::Failed => "failed",
            Self::Cancelled => "cancelled",
        }
    }
}

/// How a job's frames are split into tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TileSplit {
    /// One task per frame.
    Frame,
    /// Square tiles of this many pixels a side (smaller at the edges).
    Tiles(u32),
}

impl TileSplit {
    /// The database's form: 0 for whole frames, else the tile side.
    pub fn to_column(self) -> u32 {
        match self {
            Self::Frame => 0,
            Self::Tiles(s) => s,
        }
    }

    pub fn from_column(tile: u32) -> Self {
        if tile == 0 {
            Self::Frame
        } else {
            Self::Tiles(tile)
        }
    }

    /// The tiles of a `width`×`height` frame, row by row: [x, y, w, h].
    pub fn tiles(self, width: u32, height: u32) -> Vec<[u32; 4]> {
        let size = match self {
            Self::Frame => return vec![[0, 0, width, height]],
            Self::Tiles(s) => s.max(1),
        };
        let mut out = Vec::new();
        for y in (0..height).step_by(size as usize) {
            for x in (0..width).step_by(size as usize) {
                out.push([x, y, size.min(width - x), size.min(height - y)]);
            }
        }
        out
    }
}

/// A job to queue.
#[derive(Debug, Clone)]
pub struct NewJob {
    pub name: String,
    pub priority: i64,
    /// Frame numbers with their times of day.
    pub frames: Vec<(u32, f64)>,
    pub width: u32,
    pub height: u32,
    pub split: TileSplit,
    pub max_attempts: i64,
    /// The effective scene JSON workers render.
    pub scene: String,
    /// The submitter's idempotency token.
    pub client_token: Option<String>,
    pub created: f64,
    /// Tags a worker must all have to be given the job's tasks (sorted,
    /// no repeats); empty: any worker.
    pub requires: Vec<String>,
    /// Where the job's end is POSTed (checked against the allowlist).
    pub notify: Option<String>,
    /// Who submitted it, as the submission says (`user@host` from the
    /// client), for people to read; not an identity.
    pub submitted_by: Option<String>,
    /// The overrides it was submitted with, a JSON object (kept for
    /// `GET /v1/jobs/{id}/plan`).
    pub overrides: Option<String>,
}

/// Task counts by state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TaskCounts {
    pub queued: i64,
    pub leased: i64,
    pub done: i64,
    pub failed: i64,
    pub cancelled: i64,
}

impl TaskCounts {
    /// Adds `n` tasks in the state named `state`.
    pub fn add(&mut self, state: &str, n: i64) {
        match state {
            "queued" => self.queued += n,
            "leased" => self.leased += n,
            "done" => self.done += n,
            "cancelled" => self.cancelled += n,
            _ => self.failed += n,
        }
    }

    pub fn get(&self, state: TaskState) -> i64 {
        match state {
            TaskState::Queued => self.queued,
            TaskState::Leased => self.leased,
            TaskState::Done => self.done,
            TaskState::Failed => self.failed,
            TaskState::Cancelled => self.cancelled,
        }
    }

    pub fn total(&self) -> i64 {
        self.queued + self.leased + self.done + self.failed + self.cancelled
    }
}

/// A job as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct JobRecord {
    pub id: i64,
    pub name: String,
    pub priority: i64,
    pub state: String,
    pub error: Option<String>,
    pub created: f64,
    pub width: u32,
    pub height: u32,
    pub split: TileSplit,
    pub build: Option<String>,
    pub tasks: TaskCounts,
    pub frames_total: i64,
    pub frames_done: i64,
    /// The tags a worker needs to be given the job's tasks.
    pub requires: Vec<String>,
    /// Where the job's end is POSTed.
    pub notify: Option<String>,
    pub submitted_by: Option<String>,
    /// Its first lease, and when it was last done, failed or cancelled
    /// (`None` while it can still run).
    pub started: Option<f64>,
    pub ended: Option<f64>,
}

/// One frame of a job.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRecord {
    pub frame: u32,
    pub time: f64,
    pub tiles_total: u32,
    pub tiles_done: u32,
    /// Whether the assembled frame of its current generation is stored.
    pub written: bool,
    /// How many times it was requeued (its tiles are rendered again and
    /// its image stored under a new key each time).
    pub generation: i64,
    /// The newest generation whose image is stored (what the frame route
    /// serves), if any.
    pub written_generation: Option<i64>,
    /// Whether one of its tasks failed for good (`state` `failed`).
    pub failed: bool,
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    pub error: ErrorSums,
}

/// Who is asking for work: a worker's name, its renderer build, its tags
/// (its pools), the host it says it runs on, and whether it obeys a drain
/// answer (workers older than drain neither send a host nor obey).
#[derive(Debug, Clone, Copy)]
pub struct WorkerId<'a> {
    pub name: &'a str,
    pub build: &'a str,
    pub tags: &'a [String],
    pub host: Option<&'a str>,
    pub drains: bool,
}

/// What a lease request gets.
#[derive(Debug, Clone, PartialEq)]
pub enum Leased {
    /// A task.
    Task(Lease),
    /// Nothing this worker may take just now.
    Nothing,
    /// The worker was asked to drain: it gets no task and should exit. The
    /// drain is delivered (recorded as such) by this answer.
    Drain,
    /// A check ([`super::check`]): an accepted tile to render again, its
    /// `task` a check id. To the worker it is an ordinary lease.
    Check(Lease),
    /// The worker is quarantined: it gets nothing.
    Quarantined,
}

impl Leased {
    /// The task, if one was leased.
    pub fn task(self) -> Option<Lease> {
        match self {
            Self::Task(lease) => Some(lease),
            Self::Nothing | Self::Drain | Self::Check(_) | Self::Quarantined => None,
        }
    }

    /// The lease a worker renders, a task's or a check's.
    pub fn work(self) -> Option<Lease> {
        match self {
            Self::Task(lease) | Self::Check(lease) => Some(lease),
            Self::Nothing | Self::Drain | Self::Quarantined => None,
        }
    }
}

/// A worker as last seen asking for work.
#[derive(Debug, Clone, PartialEq)]
pub struct SeenWorker {
    pub name: String,
    pub build: String,
    pub tags: Vec<String>,
    pub last_seen: f64,
}

/// Where a page of a list starts and how long it is: the rows after the
/// key `after` (all from the first when `None`), at most `limit`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Page<'a> {
    pub after: Option<&'a str>,
    pub limit: usize,
}

/// A worker as `GET /v1/workers` shows it: what its lease requests said,
/// the task it holds, and what it has done.
#[derive(Debug, Clone, PartialEq)]
pub struct WorkerRecord {
    pub name: String,
    pub build: String,
    /// The host it named (workers older than the field send none).
    pub host: Option<String>,
    pub tags: Vec<String>,
    /// Its last lease request (recorded at most every few seconds).
    pub last_seen: f64,
    /// Whether it obeys a drain answer.
    pub drains: bool,
    /// When a drain was asked, until it is delivered.
    pub drain_requested: Option<f64>,
    /// When a drain answer was last delivered to it.
    pub drained: Option<f64>,
    /// Tiles accepted from it and tasks it failed, ever (counted by
    /// coordinators of schema 4 and later).
    pub tiles_done: i64,
    pub failures: i64,
    /// The live lease it holds (the latest, should it hold two).
    pub task: Option<CurrentTask>,
    /// Tiles accepted from it over the last [`WORKER_STATS_SECONDS`].
    pub recent_tiles: i64,
    /// Their mean render time (wall seconds), when known.
    pub recent_seconds_per_tile: Option<f64>,
    /// When a check's third render convicted it ([`super::check`]): it
    /// gets no leases until the quarantine is lifted.
    pub quarantined: Option<f64>,
    /// Why: the tile, the three renders and their workers (JSON).
    pub quarantine_evidence: Option<String>,
}

/// The window a worker's mean seconds per tile is measured over.
pub const WORKER_STATS_SECONDS: f64 = 3600.0;

/// A live lease a worker holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentTask {
    pub task: i64,
    pub job: i64,
    pub frame: u32,
    pub rect: [u32; 4],
    /// The tile's index in its frame, row by row (as [`TileSplit::tiles`]).
    pub tile: u32,
    pub epoch: i64,
    /// When the lease began (unknown for a lease an older coordinator
    /// granted, and for a check's: checks keep no lease start).
    pub since: Option<f64>,
    pub lease_expires: f64,
    /// Whether the lease is a check's ([`super::check`]): `task` is the
    /// check's id, and its tile was accepted already.
    pub check: bool,
}

/// Where a worker stands, from its record and the time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorkerState {
    Idle,
    Rendering,
    Draining,
    Offline,
    /// Given no leases: a check convicted it of a wrong tile.
    Quarantined,
}

impl WorkerState {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Rendering => "rendering",
            Self::Draining => "draining",
            Self::Offline => "offline",
            Self::Quarantined => "quarantined",
        }
    }
}

impl WorkerRecord {
    /// When it was last heard from: its last lease request, or the last
    /// heartbeat (or lease) of the task it holds, which set the lease's
    /// expiry a lease period ahead.
    pub fn heard(&self, lease_seconds: f64) -> f64 {
        let beat = self
            .task
            .map_or(f64::MIN, |t| t.lease_expires - lease_seconds);
        self.last_seen.max(beat)
    }

    /// Its state at `now`: a worker holding a live lease is rendering (or
    /// draining, when asked to); one not heard from for a lease period, or
    /// told to drain and not heard from since, is offline; else idle (or
    /// draining while a drain waits for its next lease request).
    pub fn state(&self, now: f64, lease_seconds: f64) -> WorkerState {
        if self.quarantined.is_some() {
            return WorkerState::Quarantined;
        }
        WorkerState::of(
            self.last_seen,
            (self.drain_requested, self.drained),
            self.task.map(|t| t.lease_expires),
            (now, lease_seconds),
        )
    }
}

impl WorkerState {
    /// [`WorkerRecord::state`] from the fields it reads: the last lease
    /// request, when a drain was asked and delivered, the expiry of the
    /// live lease held (if any), and the time with the lease period.
    pub fn of(
        last_seen: f64,
        (drain_requested, drained): (Option<f64>, Option<f64>),
        lease_expires: Option<f64>,
        (now, lease_seconds): (f64, f64),
    ) -> Self {
        if lease_expires.is_none() {
            let exited = drained.is_some_and(|d| d >= last_seen);
            if exited || now - last_seen > lease_seconds {
                return Self::Offline;
            }
        }
        match (drain_requested, lease_expires) {
            (Some(_), _) => Self::Draining,
            (None, Some(_)) => Self::Rendering,
            (None, None) => Self::Idle,
        }
    }
}

impl TileSplit {
    /// The index of the tile at `(x, y)` in a frame `width` wide, row by
    /// row, as [`Self::tiles`] orders them.
    pub fn tile_index(self, width: u32, x: u32, y: u32) -> u32 {
        match self {
            Self::Frame => 0,
            Self::Tiles(side) => {
                let side = side.max(1);
                (y / side) * width.div_ceil(side) + x / side
            }
        }
    }
}

/// A task leased to a worker.
#[derive(Debug, Clone, PartialEq)]
pub struct Lease {
    pub task: i64,
    pub job: i64,
    pub frame: u32,
    pub time: f64,
    /// The tile: x, y, width, height.
    pub rect: [u32; 4],
    pub epoch: i64,
    /// Proves the holder: its heartbeats, upload, failure and release
    /// carry it (random, 32 hex digits).
    pub secret: String,
}

/// A new lease secret: 128 random bits as 32 hex digits.
pub fn lease_secret() -> String {
    random_hex(16)
}

/// `bytes` random bytes from the system, in hex: the secrets and tokens
/// the coordinator makes.
pub fn random_hex(bytes: usize) -> String {
    let mut buffer = vec![0u8; bytes];
    getrandom::fill(&mut buffer).expect("the system's random numbers");
    buffer.iter().map(|b| format!("{b:02x}")).collect()
}

/// Who holds a task's live lease, as the store has it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LeaseHolder {
    pub epoch: i64,
    pub worker: String,
    /// `None` for a lease made before secrets (schema 8).
    pub secret: Option<String>,
}

/// What a worker reports with a tile.
#[derive(Debug, Clone, PartialEq)]
pub struct TileReport {
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    pub error: ErrorSums,
    /// The worker's render log for this attempt (capped by the caller at
    /// [`MAX_LOG_BYTES`]); workers from before logs send none.
    pub log: Option<String>,
}

/// The longest render log kept for one attempt, bytes (a log is a few
/// lines: the renderer's report and its warnings).
pub const MAX_LOG_BYTES: usize = 8 << 10;

/// `text` cut to at most [`MAX_LOG_BYTES`] on a character boundary.
pub fn capped_log(text: &str) -> &str {
    let mut end = text.len().min(MAX_LOG_BYTES);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    &text[..end]
}

/// What became of one lease of a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The lease is live: the worker is rendering.
    Running,
    /// Its tile was accepted.
    Done,
    /// The worker reported a failure.
    Failed,
    /// The worker gave the task back (it was stopped).
    Released,
    /// The lease ran out before a tile came (the worker died, hung or was
    /// cut off).
    Lapsed,
    /// The job was cancelled during the attempt.
    Cancelled,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Running => "running",
            Self::Done => "done",
            Self::Failed => "failed",
            Self::Released => "released",
            Self::Lapsed => "lapsed",
            Self::Cancelled => "cancelled",
        }
    }

    /// An attempt's outcome from its row: the recorded one, or, while none
    /// is recorded, `running` if its lease is still the task's live one
    /// and `lapsed` if not (a lease granted by an older binary, or one
    /// whose expiry no sweep has recorded yet).
    pub fn of(recorded: Option<&str>, lease_live: bool) -> Self {
        match recorded {
            Some("done") => Self::Done,
            Some("failed") => Self::Failed,
            Some("released") => Self::Released,
            Some("cancelled") => Self::Cancelled,
            Some(_) => Self::Lapsed,
            None if lease_live => Self::Running,
            None => Self::Lapsed,
        }
    }
}

/// One lease of a task: who, when, and what became of it.
#[derive(Debug, Clone, PartialEq)]
pub struct AttemptRecord {
    pub epoch: i64,
    pub worker: String,
    pub started: f64,
    /// When it ended, if it has (a lapsed lease's end is when a sweep
    /// found it lapsed).
    pub ended: Option<f64>,
    pub outcome: Outcome,
    /// The failure message of a failed attempt.
    pub message: Option<String>,
    /// The worker's render log, if it sent one.
    pub log: Option<String>,
    /// What a `done` attempt measured (the heat map's colours).
    pub cost: Option<TileCost>,
}

/// What rendering a tile took and how noisy it came out, as its worker
/// reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TileCost {
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    /// The tile's estimated RMSE, if its sampling gives one.
    pub rmse: Option<f64>,
}

impl TileCost {
    /// The cost a tile report gives.
    pub fn of(report: &TileReport) -> Self {
        Self {
            wall_seconds: report.wall_seconds,
            cpu_seconds: report.cpu_seconds,
            rmse: report.error.rmse(),
        }
    }

    /// From the row's `wall_seconds`, `cpu_seconds` and `rmse` (none when
    /// the attempt recorded no cost).
    pub fn from_columns(wall: Option<f64>, cpu: Option<f64>, rmse: Option<f64>) -> Option<Self> {
        Some(Self {
            wall_seconds: wall?,
            cpu_seconds: cpu.unwrap_or(0.0),
            rmse,
        })
    }
}

/// An `attempts` row as read, before its outcome is settled.
#[derive(Debug, Clone, PartialEq)]
pub struct AttemptRow {
    pub task: i64,
    pub epoch: i64,
    pub worker: String,
    pub started: f64,
    pub ended: Option<f64>,
    pub outcome: Option<String>,
    pub message: Option<String>,
    pub log: Option<String>,
    pub cost: Option<TileCost>,
}

impl TaskHistory {
    /// A frame's histories from its tasks in tile order, each with the
    /// epoch of its live lease if it has one, and the frame's attempt rows
    /// (what both stores read): indexes set, attempts given to their task
    /// in epoch order, outcomes settled.
    pub fn gather(tasks: Vec<(TaskHistory, Option<i64>)>, mut rows: Vec<AttemptRow>) -> Vec<Self> {
        rows.sort_by_key(|r| (r.task, r.epoch));
        tasks
            .into_iter()
            .enumerate()
            .map(|(index, (mut history, live_epoch))| {
                history.index = index;
                history.attempts = rows
                    .iter()
                    .filter(|r| r.task == history.task)
                    .map(|r| AttemptRecord {
                        epoch: r.epoch,
                        worker: r.worker.clone(),
                        started: r.started,
                        ended: r.ended,
                        outcome: Outcome::of(r.outcome.as_deref(), live_epoch == Some(r.epoch)),
                        message: r.message.clone(),
                        log: r.log.clone(),
                        cost: r.cost,
                    })
                    .collect();
                history
            })
            .collect()
    }
}

/// A task of a frame with every attempt at it, oldest first.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskHistory {
    pub task: i64,
    /// Its index in the frame: tiles in row-major order from the top left,
    /// from 0 (what `dusk log --tile N` names).
    pub index: usize,
    pub rect: [u32; 4],
    pub state: String,
    /// Failed attempts counted against `max_attempts`.
    pub failures: i64,
    pub last_error: Option<String>,
    pub attempts: Vec<AttemptRecord>,
}

/// Which coordinator accepts a tile, and when.
#[derive(Debug, Clone, Copy)]
pub struct Acceptor<'a> {
    /// The replica's name (it also claims the frame's assembly when the
    /// tile is the frame's last).
    pub replica: &'a str,
    pub now: f64,
}

/// An accepted tile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Accepted {
    pub job: i64,
    pub frame: u32,
    /// Whether it was the frame's last tile (the acceptor then holds the
    /// frame's assembly claim).
    pub frame_complete: bool,
}

/// Who rendered an accepted tile.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AcceptedBy {
    pub accepted: Accepted,
    pub worker: String,
}

/// The record every accepted tile leaves: unique per (task, epoch).
#[derive(Debug, Clone, PartialEq)]
pub struct Acceptance {
    pub task: i64,
    pub epoch: i64,
    pub worker: String,
    pub replica: String,
    pub accepted_at: f64,
}

/// A task's place: job, frame, tile rectangle, and the frame's size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskPlace {
    pub task: i64,
    pub job: i64,
    pub frame: u32,
    pub rect: [u32; 4],
    /// The frame's width and height.
    pub size: (u32, u32),
    /// The frame's generation (how many times it was requeued).
    pub generation: i64,
}

/// How a lease stands on its task when a tile is uploaded under it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Standing {
    /// The task is leased under this epoch and its job is runnable.
    Live,
    /// The task was accepted under this epoch: the upload is a retry
    /// whose answer was lost.
    Accepted,
    /// Another epoch holds the task, or it is queued, failed or its job
    /// is not runnable.
    Stale,
}

/// What an upload finds in one read: where its task belongs and how its
/// lease stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UploadTarget {
    pub place: TaskPlace,
    pub standing: Standing,
}

/// An accepted tile of a frame, with the lease epoch it was stored under.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DoneTile {
    pub task: i64,
    pub epoch: i64,
    pub rect: [u32; 4],
}

/// A frame whose every tile is in but whose image is not yet stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PendingFrame {
    pub job: i64,
    pub frame: u32,
    pub size: (u32, u32),
    pub generation: i64,
}

/// Workers heard from recently, by whether they can take a job's tasks.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct WorkerBuilds {
    /// Of the job's build (or any, while it has none) and with every tag
    /// it requires.
    pub compatible: usize,
    /// Of another build.
    pub other: usize,
    /// Of the job's build but lacking a tag it requires.
    pub untagged: usize,
    /// The required tags that some worker of the right build lacks.
    pub missing: Vec<String>,
}

impl WorkerBuilds {
    /// Sorts `workers` by whether they can serve a job of `build` that
    /// requires `requires`.
    pub fn of(workers: &[SeenWorker], build: Option<&str>, requires: &[String]) -> Self {
        let mut out = Self::default();
        let mut missing = std::collections::BTreeSet::new();
        for w in workers.iter().filter(|w| !w.build.is_empty()) {
            if build.is_some_and(|b| b != w.build) {
                out.other += 1;
                continue;
            }
            let lacking: Vec<&String> = requires.iter().filter(|t| !w.tags.contains(t)).collect();
            if lacking.is_empty() {
                out.compatible += 1;
            } else {
                out.untagged += 1;
                missing.extend(lacking.into_iter().cloned());
            }
        }
        out.missing = missing.into_iter().collect();
        out
    }
}

/// Why a tag is not one, or `None` for a good tag: 1 to 63 of lowercase
/// letters, digits, `.`, `_`, `-`, starting with a letter or digit.
pub fn bad_tag(tag: &str) -> Option<String> {
    let ok = (1..=63).contains(&tag.len())
        && tag.bytes().enumerate().all(|(i, b)| {
            b.is_ascii_lowercase()
                || b.is_ascii_digit()
                || (i > 0 && matches!(b, b'.' | b'_' | b'-'))
        });
    (!ok).then(|| {
        format!(
            "tag {tag:?}: tags are 1 to 63 lowercase letters, digits, '.', '_' or '-', starting with a letter or digit"
        )
    })
}

/// The most tags a worker may have or a job may require.
pub const MAX_TAGS: usize = 32;

/// Why a worker name is not one, or `None` for a good name: 1 to 128
/// printable ASCII characters, no space or `"` (what `dusk-worker --name`
/// takes). A name is a label in `/metrics`, a key in the store and text
/// in every listing, so nothing in it may break a line or a quote.
pub fn bad_worker_name(name: &str) -> Option<String> {
    let ok =
        (1..=128).contains(&name.len()) && name.bytes().all(|b| b.is_ascii_graphic() && b != b'"');
    (!ok).then(|| {
        format!(
            "worker {:?}: a worker's name is 1 to 128 printable ASCII characters without spaces or quotes",
            name.chars().take(140).collect::<String>()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worker_names_are_printable_ascii_without_spaces_or_quotes() {
        for good in ["w0", "render-7.farm:1234", "host_a@b", &"x".repeat(128)] {
            assert_eq!(bad_worker_name(good), None, "{good}");
        }
        for bad in [
            "",
            "x\ny",
            "a b",
            "q\"",
            "tab\t",
            "é",
            &"x".repeat(129),
            "\u{1b}[31m",
        ] {
            assert!(bad_worker_name(bad).is_some(), "{bad:?}");
        }
    }

    fn record() -> WorkerRecord {
        WorkerRecord {
            name: "w".into(),
            build: "b".into(),
            host: None,
            tags: Vec::new(),
            last_seen: 100.0,
            drains: true,
            drain_requested: None,
            drained: None,
            tiles_done: 0,
            failures: 0,
            task: None,
            recent_tiles: 0,
            recent_seconds_per_tile: None,
            quarantined: None,
            quarantine_evidence: None,
        }
    }

    fn task(lease_expires: f64) -> CurrentTask {
        CurrentTask {
            task: 1,
            job: 1,
            frame: 0,
            rect: [0, 0, 1, 1],
            tile: 0,
            epoch: 1,
            since: None,
            lease_expires,
            check: false,
        }
    }

    #[test]
    fn a_worker_is_idle_rendering_draining_or_offline() {
        let idle = record();
        assert_eq!(idle.state(110.0, 30.0), WorkerState::Idle);
        assert_eq!(idle.state(131.0, 30.0), WorkerState::Offline);
        // Heartbeats keep a rendering worker heard from.
        let rendering = WorkerRecord {
            task: Some(task(190.0)),
            ..record()
        };
        assert_eq!(rendering.heard(30.0), 160.0);
        assert_eq!(rendering.state(170.0, 30.0), WorkerState::Rendering);
        let asked = WorkerRecord {
            drain_requested: Some(150.0),
            ..rendering.clone()
        };
        assert_eq!(asked.state(170.0, 30.0), WorkerState::Draining);
        let idle_asked = WorkerRecord {
            drain_requested: Some(105.0),
            ..record()
        };
        assert_eq!(idle_asked.state(110.0, 30.0), WorkerState::Draining);
        assert_eq!(idle_asked.state(200.0, 30.0), WorkerState::Offline);
        // Told to drain: offline at once, until it asks for work again.
        let drained = WorkerRecord {
            drained: Some(100.0),
            ..record()
        };
        assert_eq!(drained.state(101.0, 30.0), WorkerState::Offline);
        let back = WorkerRecord {
            last_seen: 120.0,
            ..drained
        };
        assert_eq!(back.state(121.0, 30.0), WorkerState::Idle);
    }

    #[test]
    fn tiles_are_numbered_row_by_row() {
        let split = TileSplit::Tiles(64);
        for (i, [x, y, _, _]) in split.tiles(200, 130).into_iter().enumerate() {
            assert_eq!(split.tile_index(200, x, y) as usize, i);
        }
        assert_eq!(TileSplit::Frame.tile_index(200, 0, 0), 0);
    }
}
