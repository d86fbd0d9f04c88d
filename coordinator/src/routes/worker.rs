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
use crate::store::{
    Leased, MAX_TAGS, StoreError, TaskState, TileReport, Waiters, WorkerId, bad_tag,
    bad_worker_name, capped_log,
};

/// Small JSON bodies of the worker protocol.
const SMALL: usize = 64 << 10;

pub async fn scene(
    _: WorkerAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<impl IntoResponse, ApiError> {
    let id = body::id("job", &raw)?;
    let scene = state.store.scene(id).await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], scene))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LeaseRequest {
    worker: String,
    build: String,
    /// The worker's pools: it is given only jobs whose required tags it
    /// all has (optional: a worker without tags, or of a protocol from
    /// before tags, sends none).
    #[serde(default)]
    tags: Vec<String>,
    /// Long poll: how long to hold the request open for work to appear.
    #[serde(default)]
    wait_seconds: f64,
    /// The machine the worker runs on, for `GET /v1/workers` (optional:
    /// workers from before it send none).
    #[serde(default)]
    host: Option<String>,
    /// The protocol features the worker understands; unknown ones are
    /// ignored. `drain`: it obeys a `{"drain": true}` lease answer;
    /// `formats`: it renders tiles in the lease's `format`.
    #[serde(default)]
    features: Vec<String>,
}

/// The most features a lease request may name.
const MAX_FEATURES: usize = 32;

/// The longest long poll.
const MAX_WAIT: f64 = 60.0;

pub async fn lease(
    _: WorkerAuth,
    State(state): State<AppState>,
    headers: HeaderMap,
    raw: Body,
) -> Result<Response, ApiError> {
    let request: LeaseRequest = body::json(&headers, raw, SMALL).await?;
    if let Some(why) = bad_worker_name(&request.worker) {
        return Err(ApiError::BadRequest(why));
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
    let l = match state.store.lease(worker, t, seconds).await? {
        Leased::Task(l) => l,
        Leased::Nothing => return Ok(None),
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
    state
        .events
        .publish(events::tile(&at, "rendering", worker.name, None));
    tracing::debug!(task = l.task, job = l.job, frame = l.frame, worker = %worker.name, "leased");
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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EpochRequest {
    epoch: i64,
    /// The lease's secret (optional: workers before secrets send none).
    #[serde(default)]
    lease_secret: Option<String>,
}

impl EpochRequest {
    fn claim(&self, task: i64) -> holder::Claim<'_> {
        holder::Claim {
            task,
            epoch: self.epoch,
            secret: self.lease_secret.as_deref(),
            worker: None,
        }
    }
}

pub async fn heartbeat(
    _: WorkerAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
    headers: HeaderMap,
    raw_body: Body,
) -> Result<Json<serde_json::Value>, ApiError> {
    let task = body::id("task", &raw)?;
    let request: EpochRequest = body::json(&headers, raw_body, SMALL).await?;
    holder::check(&state, request.claim(task)).await?;
    let seconds = state.settings.lease_seconds;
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

pub async fn release(
    _: WorkerAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
    headers: HeaderMap,
    raw_body: Body,
) -> Result<Json<serde_json::Value>, ApiError> {
    let task = body::id("task", &raw)?;
    let request: EpochRequest = body::json(&headers, raw_body, SMALL).await?;
    holder::check(&state, request.claim(task)).await?;
    let at = tile_at(&state, task, request.epoch).await?;
    state.store.release(task, request.epoch, now()).await?;
    tracing::info!(task, "task given back");
    state.events.publish_all([
        events::tile(&at, "pending", "", None),
        events::log(&at, "", "released", None),
    ]);
    Ok(Json(json!({})))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FailRequest {
    epoch: i64,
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

pub async fn fail(
    _: WorkerAuth,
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
    };
    holder::check(&state, claim).await?;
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
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TileQuery {
    epoch: i64,
    wall_seconds: f64,
    cpu_seconds: f64,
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

pub async fn upload_tile(
    _: WorkerAuth,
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
    };
    holder::check(&state, claim).await?;
    let tile = body::read(&headers, raw_body, state.settings.bodies.tile).await?;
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

pub async fn metrics(_: AnyAuth, State(state): State<AppState>) -> Result<Response, ApiError> {
    let (counts, depth) = state.store.task_totals().await?;
    let jobs = state.store.job_totals().await?;
    let tasks: Vec<(&str, i64)> = TaskState::ALL
        .iter()
        .map(|&st| (st.as_str(), counts.get(st)))
        .collect();
    let mut text = state.metrics.render(now(), &tasks, depth, &jobs);
    text.push_str(&state.events.metrics());
    text.push_str(&crate::metrics::render_connections(&state.connections));
    text.push_str(&crate::metrics::render_data(state.disk.get()));
    text.push_str(&crate::metrics::render_lease_waits(
        state.lease_waits.waiting(),
        state.lease_waits.max(),
    ));
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text).into_response())
}
