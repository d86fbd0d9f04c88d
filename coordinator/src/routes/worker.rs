//! The worker protocol: lease, heartbeat, upload, fail, release; a job's
//! scene; and the metrics endpoint.

use std::time::Duration;

use axum::Json;
use axum::body::Body;
use axum::extract::{Path, RawQuery, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use dusk_renderer::ErrorSums;
use serde::Deserialize;
use serde_json::json;
use tokio::time::Instant;

use super::{body, holder};
use crate::accept::{TileOutcome, accept_tile};
use crate::auth::{AnyAuth, WorkerAuth};
use crate::error::{ApiError, BUSY_RETRY_SECONDS};
use crate::events;
use crate::formats;
use crate::state::{AppState, now};
use crate::store::check::{CheckEnd, is_check};
use crate::store::{
    Leased, MAX_TAGS, StoreError, TaskState, TileReport, Waiters, WorkerId, bad_tag,
    bad_worker_name, capped_log,
};

/// Small JSON bodies of the worker protocol.
const SMALL: usize = 64 << 10;

#[utoipa::path(
    get,
    path = "/v1/jobs/{id}/scene",
    tag = "worker protocol",
    security(("worker_token" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    responses(
        (status = 200, description = "The job's effective scene (the renderer's scene JSON)", body = Object),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn scene(
    _: WorkerAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<impl IntoResponse, ApiError> {
    let id = body::id("job", &raw)?;
    let scene = state.store.scene(id).await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], scene))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"worker": "w1", "build": "b", "features": ["drain", "formats"]}))]
struct LeaseRequest {
    /// 1 to 128 printable ASCII characters without spaces or `"`.
    #[schema(pattern = "^[!#-~]{1,128}$")]
    worker: String,
    /// The worker's renderer build, 1 to 128 bytes without control
    /// characters.
    #[schema(min_length = 1, max_length = 128)]
    build: String,
    /// The worker's pools: it is given only jobs whose required tags it
    /// all has (optional: a worker without tags, or of a protocol from
    /// before tags, sends none).
    #[serde(default)]
    #[schema(max_items = 32)]
    tags: Vec<String>,
    /// Long poll: how long to hold the request open for work to appear.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 60)]
    wait_seconds: f64,
    /// The machine the worker runs on, for `GET /v1/workers` (optional:
    /// workers from before it send none).
    #[serde(default)]
    #[schema(max_length = 255)]
    host: Option<String>,
    /// The protocol features the worker understands; unknown ones are
    /// ignored. `drain`: it obeys a `{"drain": true}` lease answer;
    /// `formats`: it renders tiles in the lease's `format`.
    #[serde(default)]
    #[schema(max_items = 32)]
    features: Vec<String>,
}

/// The most features a lease request may name.
const MAX_FEATURES: usize = 32;

/// The longest long poll.
const MAX_WAIT: f64 = 60.0;

#[utoipa::path(
    post,
    path = "/v1/lease",
    tag = "worker protocol",
    security(("worker_token" = [])),
    request_body = LeaseRequest,
    responses(
        (status = 200, description = "A task, or (to a worker that listed `drain`) the drain answer", body = crate::routes::openapi::schemas::LeaseAnswer),
        (status = 204, description = "Nothing this worker may take (within the wait)"),
        (status = 400, description = "A malformed or wrong-typed body", body = crate::routes::openapi::schemas::Error),
        (status = 503, description = "Past `--max-lease-waits` with nothing free (`busy`, with Retry-After)", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn lease(
    WorkerAuth(me): WorkerAuth,
    State(state): State<AppState>,
    headers: HeaderMap,
    raw: Body,
) -> Result<Response, ApiError> {
    let request: LeaseRequest = body::json(&headers, raw, SMALL).await?;
    if let Some(why) = bad_worker_name(&request.worker) {
        return Err(ApiError::BadRequest(why));
    }
    if let Some(me) = &me
        && *me != request.worker
    {
        return Err(ApiError::WrongWorker(format!(
            "this credential is worker {me:?}'s: it cannot ask for work as {:?}",
            request.worker
        )));
    }
    // A job is pinned to the build of its first lease: an empty or odd
    // one would pin it to no real worker.
    let build = &request.build;
    if build.trim().is_empty() || build.len() > 128 || build.chars().any(char::is_control) {
        return Err(ApiError::BadRequest(
            "build: the worker's renderer build, 1 to 128 characters without control characters"
                .into(),
        ));
    }
    if !(request.wait_seconds.is_finite() && (0.0..=MAX_WAIT).contains(&request.wait_seconds)) {
        return Err(ApiError::BadRequest(format!(
            "wait_seconds: must be between 0 and {MAX_WAIT}"
        )));
    }
    let deadline = Instant::now() + Duration::from_secs_f64(request.wait_seconds);
    if request.tags.len() > MAX_TAGS {
        return Err(ApiError::BadRequest(format!(
            "tags: {} tags, the limit is {MAX_TAGS}",
            request.tags.len()
        )));
    }
    if let Some(why) = request.tags.iter().find_map(|t| bad_tag(t)) {
        return Err(ApiError::BadRequest(format!("tags: {why}")));
    }
    if request.host.as_ref().is_some_and(|h| h.len() > 255) {
        return Err(ApiError::BadRequest(
            "host: longer than 255 characters".into(),
        ));
    }
    if request
        .host
        .as_ref()
        .is_some_and(|h| h.chars().any(char::is_control))
    {
        return Err(ApiError::BadRequest(
            "host: holds a control character".into(),
        ));
    }
    if request.features.len() > MAX_FEATURES {
        return Err(ApiError::BadRequest(format!(
            "features: {} features, the limit is {MAX_FEATURES}",
            request.features.len()
        )));
    }
    // Its own tags, and the formats' reserved ones if it writes them all.
    let tags = formats::worker_tags(&request.tags, &request.features);
    let worker = WorkerId {
        name: &request.worker,
        build: &request.build,
        tags: &tags,
        host: request.host.as_deref().filter(|h| !h.is_empty()),
        drains: request.features.iter().any(|f| f == "drain"),
    };
    state.worker_seen(worker, now()).await?;
    // A place to wait in, held until the answer (or the client's going,
    // which drops this future). Past the cap: one look, and no wait.
    let may_wait = request.wait_seconds > 0.0;
    let _slot = match may_wait.then(|| state.lease_waits.take()) {
        Some(None) => return lease_without_waiting(&state, worker).await,
        slot => slot.flatten(),
    };
    loop {
        // Listen before looking, so work freed in between is not missed.
        let work = state.store.waiters().wait();
        tokio::pin!(work);
        work.as_mut().enable();
        if let Some(lease) = try_lease(&state, worker).await? {
            return Ok(lease);
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            state.metrics.asked(&request.worker, &request.build, now());
            return Ok(StatusCode::NO_CONTENT.into_response());
        }
        // A wake-up, or a look of our own after a bounded pause (a wake-up
        // can be lost while a replica's LISTEN connection reconnects).
        let _ = tokio::time::timeout(left.min(Waiters::repoll()), work).await;
    }
}

/// A lease request past the cap on waits: a task if one is free, else
/// `503 busy` (with `Retry-After`), never a wait.
async fn lease_without_waiting(
    state: &AppState,
    worker: WorkerId<'_>,
) -> Result<Response, ApiError> {
    if let Some(lease) = try_lease(state, worker).await? {
        return Ok(lease);
    }
    Err(ApiError::Busy(format!(
        "no task free, and {} lease requests are already waiting here, the most this \
         coordinator holds (--max-lease-waits); ask again in {BUSY_RETRY_SECONDS} s",
        state.lease_waits.max()
    )))
}

/// One attempt at leasing a task: its JSON answer (or the drain answer),
/// or `None`.
async fn try_lease(state: &AppState, worker: WorkerId<'_>) -> Result<Option<Response>, ApiError> {
    let t = now();
    let seconds = state.settings.lease_seconds;
    let (l, check) = match state.store.lease(worker, t, seconds).await? {
        Leased::Task(l) => (l, false),
        // A check is an ordinary lease to the worker; to the dashboard
        // its tile stays done.
        Leased::Check(l) => (l, true),
        Leased::Nothing => return Ok(None),
        Leased::Quarantined => {
            tracing::debug!(worker = %worker.name, "a quarantined worker asked for work");
            return Ok(None);
        }
        Leased::Drain => {
            // Its next lease request, should it be started again under the
            // same name, must be recorded as seen again (so it is not
            // shown as the drained, exited worker).
            state.forget_seen(worker.name);
            state.metrics.asked(worker.name, worker.build, t);
            state.events.publish(events::worker(worker.name, "drained"));
            tracing::info!(worker = %worker.name, "worker drained: told to exit");
            return Ok(Some(Json(json!({ "drain": true })).into_response()));
        }
    };
    let format = state.formats.get(&*state.store, l.job).await?;
    state.metrics.leased(worker.name, worker.build, t);
    let at = events::TileAt {
        job: l.job,
        frame: l.frame,
        task: l.task,
        epoch: l.epoch,
        rect: l.rect,
    };
    if !check {
        state
            .events
            .publish(events::tile(&at, "rendering", worker.name, None));
    }
    tracing::debug!(task = l.task, job = l.job, frame = l.frame, worker = %worker.name, check, "leased");
    Ok(Some(
        Json(json!({
            "task": l.task,
            "job": l.job,
            "frame": l.frame,
            "time": l.time,
            "rect": l.rect,
            "epoch": l.epoch,
            // Proves this worker holds the lease: sent back with its
            // heartbeats, upload, failure or release.
            "lease_secret": l.secret,
            "lease_seconds": seconds,
            "format": format,
            // This coordinator keeps render logs: send them with the tile
            // or the failure.
            "logs": true,
        }))
        .into_response(),
    ))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"epoch": 1}))]
struct EpochRequest {
    epoch: i64,
    /// The lease's secret (optional: workers before secrets send none).
    #[serde(default)]
    lease_secret: Option<String>,
}

impl EpochRequest {
    fn claim<'a>(&'a self, task: i64, identity: &'a Option<String>) -> holder::Claim<'a> {
        holder::Claim {
            task,
            epoch: self.epoch,
            secret: self.lease_secret.as_deref(),
            worker: None,
            identity: identity.as_deref(),
        }
    }
}

#[utoipa::path(
    post,
    path = "/v1/tasks/{task}/heartbeat",
    tag = "worker protocol",
    security(("worker_token" = [])),
    params(("task" = i64, Path, example = 1, description = "The task's id")),
    request_body = EpochRequest,
    responses(
        (status = 200, description = "The lease is extended", body = crate::routes::openapi::schemas::Heartbeat),
        (status = 400, description = "A malformed or wrong-typed body", body = crate::routes::openapi::schemas::Error),
        (status = 403, description = "Another lease secret (`not_lease_holder`), or the client token (`forbidden`)", body = crate::routes::openapi::schemas::Error),
        (status = 404, description = "No such task", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The epoch is not the task's live lease (`stale_lease`): stop", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn heartbeat(
    WorkerAuth(me): WorkerAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
    headers: HeaderMap,
    raw_body: Body,
) -> Result<Json<serde_json::Value>, ApiError> {
    let task = body::id("task", &raw)?;
    let request: EpochRequest = body::json(&headers, raw_body, SMALL).await?;
    holder::check(&state, request.claim(task, &me)).await?;
    let seconds = state.settings.lease_seconds;
    if is_check(task) {
        let drain = state
            .store
            .check_heartbeat(task, request.epoch, now(), seconds)
            .await?;
        return Ok(Json(json!({ "lease_seconds": seconds, "drain": drain })));
    }
    let drain = match state
        .store
        .heartbeat(task, request.epoch, now(), seconds)
        .await
    {
        // Not live: a task that does not exist at all is 404, as fail and
        // release answer (only this error path pays for the lookup).
        Err(stale @ StoreError::Stale { .. }) => {
            state.store.upload_target(task, request.epoch).await?;
            return Err(stale.into());
        }
        other => other?,
    };
    Ok(Json(json!({ "lease_seconds": seconds, "drain": drain })))
}

#[utoipa::path(
    post,
    path = "/v1/tasks/{task}/release",
    tag = "worker protocol",
    security(("worker_token" = [])),
    params(("task" = i64, Path, example = 1, description = "The task's id")),
    request_body = EpochRequest,
    responses(
        (status = 200, description = "Given back without counting a failure", body = crate::routes::openapi::schemas::Empty),
        (status = 400, description = "A malformed or wrong-typed body", body = crate::routes::openapi::schemas::Error),
        (status = 403, description = "Another lease secret (`not_lease_holder`), or the client token (`forbidden`)", body = crate::routes::openapi::schemas::Error),
        (status = 404, description = "No such task", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The epoch is not the task's live lease (`stale_lease`): stop", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn release(
    WorkerAuth(me): WorkerAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
    headers: HeaderMap,
    raw_body: Body,
) -> Result<Json<serde_json::Value>, ApiError> {
    let task = body::id("task", &raw)?;
    let request: EpochRequest = body::json(&headers, raw_body, SMALL).await?;
    holder::check(&state, request.claim(task, &me)).await?;
    if is_check(task) {
        let end = CheckEnd::Released;
        state
            .store
            .end_check(task, request.epoch, &end, now())
            .await?;
        return Ok(Json(json!({})));
    }
    let at = tile_at(&state, task, request.epoch).await?;
    state.store.release(task, request.epoch, now()).await?;
    tracing::info!(task, "task given back");
    state.events.publish_all([
        events::tile(&at, "pending", "", None),
        events::log(&at, "", "released", None),
    ]);
    Ok(Json(json!({})))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"epoch": 1, "worker": "w1", "message": "failed"}))]
struct FailRequest {
    epoch: i64,
    /// The worker the lease went to.
    #[schema(pattern = "^[!#-~]{1,128}$")]
    worker: String,
    message: String,
    /// The worker's render log of the attempt (optional: workers from
    /// before logs send none; only sent when the lease said `logs`).
    #[serde(default)]
    log: Option<String>,
    /// The lease's secret (optional, as for heartbeats).
    #[serde(default)]
    lease_secret: Option<String>,
}

#[utoipa::path(
    post,
    path = "/v1/tasks/{task}/fail",
    tag = "worker protocol",
    security(("worker_token" = [])),
    params(("task" = i64, Path, example = 1, description = "The task's id")),
    request_body = FailRequest,
    responses(
        (status = 200, description = "Recorded: the task goes back to the queue, or fails its job", body = crate::routes::openapi::schemas::Empty),
        (status = 400, description = "A malformed or wrong-typed body", body = crate::routes::openapi::schemas::Error),
        (status = 403, description = "Another lease secret (`not_lease_holder`), or the client token (`forbidden`)", body = crate::routes::openapi::schemas::Error),
        (status = 404, description = "No such task", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The epoch is not the task's live lease (`stale_lease`): stop", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn fail(
    WorkerAuth(me): WorkerAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
    headers: HeaderMap,
    raw_body: Body,
) -> Result<Json<serde_json::Value>, ApiError> {
    let task = body::id("task", &raw)?;
    let request: FailRequest = body::json(&headers, raw_body, SMALL).await?;
    if let Some(why) = bad_worker_name(&request.worker) {
        return Err(ApiError::BadRequest(why));
    }
    let message: String = request.message.chars().take(4000).collect();
    let log = request.log.as_deref().map(capped_log);
    let claim = holder::Claim {
        task,
        epoch: request.epoch,
        secret: request.lease_secret.as_deref(),
        worker: Some(&request.worker),
        identity: me.as_deref(),
    };
    holder::check(&state, claim).await?;
    if is_check(task) {
        let end = CheckEnd::Failed;
        let verdict = state
            .store
            .end_check(task, request.epoch, &end, now())
            .await?;
        if let Some(verdict) = &verdict {
            state.metrics.check_ended(verdict);
        }
        state.metrics.failed(&request.worker, now());
        tracing::warn!(task, worker = %request.worker, "a check failed: {message}");
        return Ok(Json(json!({})));
    }
    let at = tile_at(&state, task, request.epoch).await?;
    state
        .store
        .fail_with_log(task, request.epoch, &request.worker, (&message, log), now())
        .await?;
    state.metrics.failed(&request.worker, now());
    tracing::warn!(task, worker = %request.worker, "task failed: {message}");
    // The task goes back to the queue, or it failed for good and with it
    // its job.
    let job_state = state.store.job(at.job).await.ok().map(|r| r.state);
    let failed_for_good = job_state.as_deref() == Some("failed");
    let tile_state = if failed_for_good { "failed" } else { "pending" };
    state.events.publish_all([
        events::tile(&at, tile_state, &request.worker, None),
        events::log(&at, &request.worker, "failed", Some(&message)),
    ]);
    if failed_for_good {
        state
            .events
            .publish(events::job(at.job, "ended", job_state.as_deref()));
    }
    Ok(Json(json!({})))
}

/// The query of a tile upload.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
struct TileQuery {
    epoch: i64,
    wall_seconds: f64,
    cpu_seconds: f64,
    /// A decimal integer below 2¹²⁸.
    #[param(pattern = "^[0-9]{1,39}$")]
    variance: String,
    pixels: u64,
    passes: u32,
    /// The worker's render log of the attempt (optional, as for `fail`).
    #[serde(default)]
    log: Option<String>,
    /// The lease's secret (optional, as for heartbeats).
    #[serde(default)]
    lease_secret: Option<String>,
}

impl TileQuery {
    fn report(&self) -> Result<TileReport, ApiError> {
        let seconds_ok = |v: f64| v.is_finite() && v >= 0.0;
        if !seconds_ok(self.wall_seconds) || !seconds_ok(self.cpu_seconds) {
            return Err(ApiError::BadRequest(
                "wall_seconds, cpu_seconds: must be finite and not negative".into(),
            ));
        }
        let variance = self.variance.parse::<u128>().map_err(|_| {
            ApiError::BadRequest(format!(
                "variance: {:?} is not a decimal integer below 2^128",
                self.variance
            ))
        })?;
        Ok(TileReport {
            wall_seconds: self.wall_seconds,
            cpu_seconds: self.cpu_seconds,
            error: ErrorSums {
                variance,
                pixels: self.pixels,
                passes: self.passes,
            },
            log: self.log.as_deref().map(|l| capped_log(l).to_owned()),
        })
    }
}

/// Where lease (`task`, `epoch`) renders, for its events.
async fn tile_at(state: &AppState, task: i64, epoch: i64) -> Result<events::TileAt, ApiError> {
    let place = state.store.upload_target(task, epoch).await?.place;
    Ok(events::TileAt {
        job: place.job,
        frame: place.frame,
        task,
        epoch,
        rect: place.rect,
    })
}

#[utoipa::path(
    put,
    path = "/v1/tasks/{task}/tile",
    tag = "worker protocol",
    security(("worker_token" = [])),
    params(("task" = i64, Path, example = 1, description = "The task's id"), TileQuery),
    request_body(description = "The tile in the lease's format, exactly the task's size", content(("image/png"), ("image/x-exr"))),
    responses(
        (status = 200, description = "Accepted (or accepted before)", body = crate::routes::openapi::schemas::TileAccepted),
        (status = 400, description = "Not a tile of this task (`bad_tile`), or a bad parameter", body = crate::routes::openapi::schemas::Error),
        (status = 403, description = "Another lease secret (`not_lease_holder`), or the client token (`forbidden`)", body = crate::routes::openapi::schemas::Error),
        (status = 404, description = "No such task", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The epoch is not the task's live lease (`stale_lease`): stop", body = crate::routes::openapi::schemas::Error),
        (status = 413, description = "Over the tile limit", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn upload_tile(
    WorkerAuth(me): WorkerAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
    RawQuery(query): RawQuery,
    headers: HeaderMap,
    raw_body: Body,
) -> Result<Json<serde_json::Value>, ApiError> {
    let task = body::id("task", &raw)?;
    let query: TileQuery = serde_urlencoded::from_str(query.as_deref().unwrap_or(""))
        .map_err(|e| ApiError::BadRequest(format!("query: {e}")))?;
    let report = query.report()?;
    let claim = holder::Claim {
        task,
        epoch: query.epoch,
        secret: query.lease_secret.as_deref(),
        worker: None,
        identity: me.as_deref(),
    };
    holder::check(&state, claim).await?;
    let tile = body::read(&headers, raw_body, state.settings.bodies.tile).await?;
    if is_check(task) {
        // Compared, never accepted: the answer a tile's upload gets.
        crate::verify::take_render(&state, task, query.epoch, tile).await?;
        return Ok(Json(
            json!({ "frame_done": false, "already_accepted": false }),
        ));
    }
    let finish = match accept_tile(&state, task, query.epoch, &report, tile).await? {
        TileOutcome::Accepted { finish } => finish,
        TileOutcome::AlreadyAccepted => {
            tracing::info!(
                task,
                "tile upload retried after an answer was lost: already accepted"
            );
            return Ok(Json(
                json!({ "frame_done": false, "already_accepted": true }),
            ));
        }
    };
    let frame_done = finish.is_some();
    if let Some(finish) = finish {
        // The tile is durable and recorded: answer now, assemble after.
        let background = state.clone();
        tokio::spawn(async move {
            let (job, frame) = (finish.job, finish.frame);
            if let Err(e) = finish.run_retrying(&background).await {
                tracing::error!(
                    job,
                    frame,
                    "writing the frame: {e} (a sweep finishes it once its claim lapses)"
                );
            }
        });
    }
    Ok(Json(
        json!({ "frame_done": frame_done, "already_accepted": false }),
    ))
}

#[utoipa::path(
    get,
    path = "/metrics",
    tags = ["metrics", "worker protocol"],
    security(("client_token" = []), ("worker_token" = []), ("dashboard_session" = [])),
    responses((status = 200, description = "Prometheus text format", content(("text/plain")))),
)]
pub async fn metrics(_: AnyAuth, State(state): State<AppState>) -> Result<Response, ApiError> {
    let (counts, depth) = state.store.task_totals().await?;
    let jobs = state.store.job_totals().await?;
    let tasks: Vec<(&str, i64)> = TaskState::ALL
        .iter()
        .map(|&st| (st.as_str(), counts.get(st)))
        .collect();
    let pending = state.store.checks_pending().await?;
    let mut text = state.metrics.render(now(), &tasks, depth, &jobs);
    text.push_str(&state.metrics.render_checks(pending));
    text.push_str(&state.events.metrics());
    text.push_str(&crate::metrics::render_connections(&state.connections));
    text.push_str(&crate::metrics::render_data(state.disk.get()));
    text.push_str(&crate::metrics::render_lease_waits(
        state.lease_waits.waiting(),
        state.lease_waits.max(),
    ));
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text).into_response())
}
