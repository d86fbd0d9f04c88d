//! The shapes of the API's JSON answers, for the OpenAPI document only.
//!
//! The routes build their answers with `serde_json::json!` (routes/view.rs
//! and the handlers), so these types are never constructed: they say what
//! those answers hold, and the schemathesis run of `make test`
//! (tests/test_openapi.py) checks every answer of a live coordinator
//! against them, which is what keeps the two in step. Request bodies are
//! not here: their schemas are derived from the very types the routes
//! parse them into.

use std::collections::BTreeMap;

use utoipa::ToSchema;

/// Every error answer (API.md, "Errors").
#[derive(Debug, ToSchema)]
pub struct Error {
    pub error: ErrorDetail,
}

/// What went wrong: a stable code and a message for people.
#[derive(Debug, ToSchema)]
pub struct ErrorDetail {
    /// `bad_request`, `bad_scene`, `bad_frames`, `bad_asset`, `bad_tile`,
    /// `unauthorized`, `forbidden`, `not_lease_holder`, `not_found`,
    /// `method_not_allowed`, `stale_lease`, `conflict`, `too_large`,
    /// `headers_too_large`, `internal`, `unavailable`, `not_ready`, `busy`;
    /// later versions may add codes.
    #[schema(example = "not_found")]
    pub code: String,
    pub message: String,
}

/// `GET /v1/health`.
#[derive(Debug, ToSchema)]
pub struct Health {
    #[schema(example = "ok")]
    pub status: String,
    #[schema(example = "0.1.0")]
    pub version: String,
}

/// `GET /v1/ready`.
#[derive(Debug, ToSchema)]
pub struct Ready {
    #[schema(example = "ready")]
    pub status: String,
    pub replica: String,
    /// `sqlite` or `postgres`.
    pub store: String,
    pub objects: String,
}

/// A stored asset.
#[derive(Debug, ToSchema)]
pub struct AssetStored {
    pub sha256: String,
    pub bytes: u64,
}

/// A job's tasks by state.
#[derive(Debug, ToSchema)]
pub struct TaskCounts {
    pub queued: i64,
    pub leased: i64,
    pub done: i64,
    pub failed: i64,
    pub cancelled: i64,
}

/// The workers heard from in the last minute that could take a job's
/// tasks, and those that cannot.
#[derive(Debug, ToSchema)]
pub struct JobWorkers {
    pub compatible: i64,
    pub other_build: i64,
    pub missing_tags: i64,
}

/// A job (`GET /v1/jobs/{id}`; a list's jobs have no `frames`).
#[derive(Debug, ToSchema)]
pub struct Job {
    pub id: i64,
    pub name: String,
    pub priority: i64,
    /// `queued`, `running`, `paused`, `done`, `failed` or `cancelled`.
    pub state: String,
    #[schema(required = true)]
    pub error: Option<String>,
    #[schema(required = true)]
    pub notify: Option<String>,
    #[schema(required = true)]
    pub build: Option<String>,
    pub created: f64,
    #[schema(required = true)]
    pub submitted_by: Option<String>,
    #[schema(required = true)]
    pub started: Option<f64>,
    #[schema(required = true)]
    pub ended: Option<f64>,
    #[schema(required = true)]
    pub duration_seconds: Option<f64>,
    pub width: u32,
    pub height: u32,
    pub split: crate::submit::Split,
    pub frames_total: i64,
    pub frames_done: i64,
    pub tasks: TaskCounts,
    pub tiles_per_second: f64,
    #[schema(required = true)]
    pub eta_seconds: Option<f64>,
    pub workers: JobWorkers,
    pub requires: Vec<String>,
    /// `png`, `png16` or `exr`.
    pub format: String,
    #[schema(required = true)]
    pub warning: Option<String>,
    /// The first 1,000 frames (not in a list's jobs).
    #[schema(required = false)]
    pub frames: Vec<Frame>,
    /// The cursor of the frames after `frames` (not in a list's jobs).
    #[schema(required = false)]
    pub frames_next: Option<String>,
    /// How much of the job was verified by re-rendering (not in a list's
    /// jobs).
    #[schema(required = false)]
    pub verification: Option<Verification>,
}

/// How much of a job was verified by re-rendering (API.md,
/// "Verification of workers").
#[derive(Debug, ToSchema)]
pub struct Verification {
    pub sampled: i64,
    pub matched: i64,
    pub mismatched: i64,
    pub pending: i64,
    pub dropped: i64,
    pub convicted: i64,
    pub undecided: i64,
    pub suspect_frames: i64,
}

/// The evidence against a quarantined worker.
#[derive(Debug, ToSchema)]
pub struct Quarantine {
    pub job: i64,
    pub frame: u32,
    pub rect: [u32; 4],
    pub convicted: String,
    pub renders: Vec<QuarantineRender>,
}

/// One of the three renders of a tile a quarantine rests on.
#[derive(Debug, ToSchema)]
pub struct QuarantineRender {
    /// `accepted`, `check` or `decider`.
    pub role: String,
    pub worker: String,
    /// SHA-256 of the render's pixel values.
    pub digest: String,
}

/// `POST /v1/workers/register`'s answer: the worker's own credential.
#[derive(Debug, ToSchema)]
pub struct Registered {
    pub worker: String,
    /// 64 hex digits, shown this once.
    pub credential: String,
}

/// `DELETE /v1/workers/{name}/credential`'s answer.
#[derive(Debug, ToSchema)]
pub struct Revoked {
    pub worker: String,
    pub revoked: bool,
}

/// A frame of a job.
#[derive(Debug, ToSchema)]
pub struct Frame {
    pub frame: u32,
    pub time: f64,
    /// `done`, `failed`, `cancelled`, `rendering` or `pending`.
    pub state: String,
    pub done: bool,
    pub generation: i64,
    pub tiles_done: i64,
    pub tiles_total: i64,
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    #[schema(required = true)]
    pub rmse: Option<f64>,
    pub url: String,
    pub thumbnail_url: String,
}

/// `GET /v1/jobs`.
#[derive(Debug, ToSchema)]
pub struct JobPage {
    pub jobs: Vec<Job>,
    #[schema(required = true)]
    pub next: Option<String>,
}

/// `GET /v1/jobs/{id}/frames`.
#[derive(Debug, ToSchema)]
pub struct FramePage {
    pub job: i64,
    pub frames: Vec<Frame>,
    #[schema(required = true)]
    pub next: Option<String>,
}

/// `POST /v1/jobs/{id}/requeue`.
#[derive(Debug, ToSchema)]
pub struct Requeued {
    pub job: i64,
    pub frames: Vec<u32>,
    pub tasks_queued: i64,
    pub state: String,
    #[schema(required = true)]
    pub warning: Option<String>,
}

/// `GET /v1/jobs/{id}/plan`.
#[derive(Debug, ToSchema)]
pub struct Plan {
    pub job: i64,
    pub plan: String,
    /// The submission's overrides as given, or null for a job from before
    /// schema 8.
    #[schema(value_type = Option<Object>, required = true)]
    pub overrides: Option<serde_json::Value>,
}

/// A frame in `GET /v1/jobs/{id}/timeline`.
#[derive(Debug, ToSchema)]
pub struct TimelineFrame {
    pub frame: u32,
    pub time: f64,
    #[schema(required = true)]
    pub dispatch: Option<i64>,
    #[schema(required = true)]
    pub first_leased: Option<f64>,
    #[schema(required = true)]
    pub finished: Option<f64>,
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    #[schema(required = true)]
    pub rmse: Option<f64>,
    pub state: String,
}

/// `GET /v1/jobs/{id}/timeline`.
#[derive(Debug, ToSchema)]
pub struct Timeline {
    pub job: i64,
    pub frames: Vec<TimelineFrame>,
}

/// One delivery of a job's end.
#[derive(Debug, ToSchema)]
pub struct Delivery {
    pub delivery: i64,
    pub url: String,
    /// The job's state the event reports.
    pub state: String,
    /// `pending`, `delivered` or `failed`.
    pub outcome: String,
    pub attempts: i64,
    #[schema(required = true)]
    pub next_attempt: Option<f64>,
    #[schema(required = true)]
    pub last_status: Option<i64>,
    #[schema(required = true)]
    pub last_error: Option<String>,
    #[schema(required = true)]
    pub delivered_at: Option<f64>,
    pub finished_at: f64,
}

/// `GET /v1/jobs/{id}/notifications`.
#[derive(Debug, ToSchema)]
pub struct Notifications {
    pub job: i64,
    #[schema(required = true)]
    pub notify: Option<String>,
    pub notifications: Vec<Delivery>,
}

/// One lease of a task, in `GET /v1/jobs/{id}/frames/{frame}/attempts`.
#[derive(Debug, ToSchema)]
pub struct Attempt {
    pub attempt: i64,
    pub epoch: i64,
    pub worker: String,
    pub started: f64,
    #[schema(required = true)]
    pub ended: Option<f64>,
    #[schema(required = true)]
    pub seconds: Option<f64>,
    /// `running`, `done`, `failed`, `released`, `lapsed` or `cancelled`.
    pub outcome: String,
    #[schema(required = true)]
    pub message: Option<String>,
    #[schema(required = true)]
    pub log: Option<String>,
    #[schema(required = true)]
    pub wall_seconds: Option<f64>,
    #[schema(required = true)]
    pub cpu_seconds: Option<f64>,
    #[schema(required = true)]
    pub rmse: Option<f64>,
}

/// A task of a frame, with its attempts.
#[derive(Debug, ToSchema)]
pub struct TaskAttempts {
    pub task: i64,
    pub tile: i64,
    /// `[x, y, width, height]`.
    pub rect: [u32; 4],
    pub state: String,
    pub failures: i64,
    #[schema(required = true)]
    pub last_error: Option<String>,
    pub attempts: Vec<Attempt>,
}

/// `GET /v1/jobs/{id}/frames/{frame}/attempts`.
#[derive(Debug, ToSchema)]
pub struct FrameAttempts {
    pub job: i64,
    pub frame: u32,
    pub time: f64,
    pub state: String,
    pub generation: i64,
    pub tasks: Vec<TaskAttempts>,
}

/// The live lease a worker holds.
#[derive(Debug, ToSchema)]
pub struct WorkerTask {
    pub task: i64,
    pub job: i64,
    pub frame: u32,
    pub tile: i64,
    pub rect: [u32; 4],
    /// When the lease began; `null` for a check's, and for a lease an
    /// older coordinator granted.
    #[schema(required = true)]
    pub since: Option<f64>,
    /// Whether the lease is a check's (its tile rendered again to verify
    /// a worker; `task` is the check's id). Absent from coordinators
    /// older than the field.
    pub check: Option<bool>,
}

/// A worker, as `GET /v1/workers` shows it.
#[derive(Debug, ToSchema)]
pub struct Worker {
    pub name: String,
    pub build: String,
    #[schema(required = true)]
    pub host: Option<String>,
    pub tags: Vec<String>,
    /// `rendering`, `idle`, `draining`, `offline` or `quarantined` (later
    /// versions may add states).
    pub state: String,
    #[schema(required = true)]
    pub task: Option<WorkerTask>,
    pub last_seen: f64,
    pub tiles_done: i64,
    pub failures: i64,
    pub tiles_last_hour: i64,
    #[schema(required = true)]
    pub seconds_per_tile: Option<f64>,
    #[schema(required = true)]
    pub drain_requested: Option<f64>,
    #[schema(required = true)]
    pub drained: Option<f64>,
    /// When a check convicted it (null if never, or lifted).
    #[schema(required = false)]
    pub quarantined: Option<f64>,
    #[schema(required = false)]
    pub quarantine: Option<Quarantine>,
}

/// `GET /v1/workers`.
#[derive(Debug, ToSchema)]
pub struct WorkerPage {
    pub workers: Vec<Worker>,
    #[schema(required = true)]
    pub next: Option<String>,
}

/// The farm's tasks: queued, queued in runnable jobs, leased.
#[derive(Debug, ToSchema)]
pub struct FarmTasks {
    pub queued: i64,
    pub runnable: i64,
    pub leased: i64,
}

/// Every worker ever seen, by state.
#[derive(Debug, ToSchema)]
pub struct FarmWorkers {
    pub idle: i64,
    pub rendering: i64,
    pub draining: i64,
    pub drained: i64,
    pub offline: i64,
    #[schema(required = false)]
    pub quarantined: i64,
}

/// A frame stored lately.
#[derive(Debug, ToSchema)]
pub struct RecentFrame {
    pub job: i64,
    pub name: String,
    pub frame: u32,
    pub finished: f64,
    pub thumbnail_url: String,
}

/// `GET /v1/farm`.
#[derive(Debug, ToSchema)]
pub struct Farm {
    /// Jobs by state, every state present.
    pub jobs: BTreeMap<String, i64>,
    pub tasks: FarmTasks,
    pub workers: FarmWorkers,
    /// `[minute start (unix seconds), tiles accepted]`, oldest first.
    pub tiles_per_minute: Vec<[i64; 2]>,
    pub recent_frames: Vec<RecentFrame>,
}

/// A task leased to a worker (`POST /v1/lease`).
#[derive(Debug, serde::Serialize, ToSchema)]
pub struct Lease {
    pub task: i64,
    pub job: i64,
    pub frame: u32,
    pub time: f64,
    /// `[x, y, width, height]`.
    pub rect: [u32; 4],
    pub epoch: i64,
    pub lease_secret: String,
    pub lease_seconds: f64,
    /// The format to upload the tile in: `png`, `png16` or `exr`.
    pub format: String,
    /// This coordinator keeps render logs.
    pub logs: bool,
}

/// The answer to a drained worker's lease request: exit.
#[derive(Debug, serde::Serialize, ToSchema)]
pub struct Drain {
    pub drain: bool,
}

/// `POST /v1/lease`: a task, or the drain answer.
#[derive(Debug, serde::Serialize, ToSchema)]
#[serde(untagged)]
pub enum LeaseAnswer {
    Lease(Lease),
    Drain(Drain),
}

/// `POST /v1/tasks/{task}/heartbeat`.
#[derive(Debug, ToSchema)]
pub struct Heartbeat {
    pub lease_seconds: f64,
    /// Finish this task and take no other.
    pub drain: bool,
}

/// `PUT /v1/tasks/{task}/tile`.
#[derive(Debug, ToSchema)]
pub struct TileAccepted {
    pub frame_done: bool,
    pub already_accepted: bool,
}

/// `{}`: done.
#[derive(Debug, ToSchema)]
pub struct Empty {}

/// A dashboard session (`POST`/`GET /v1/session`).
#[derive(Debug, ToSchema)]
pub struct Session {
    #[schema(example = "client")]
    pub role: String,
    pub csrf: String,
    pub expires: f64,
}
