//! The worker protocol: lease, heartbeat, upload, fail, release; a job's
//! scene; and the metrics endpoint.

use std::sync::Arc;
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

use super::body;
use crate::accept::{TileOutcome, accept_tile};
use crate::auth::{AnyAuth, WorkerAuth};
use crate::error::ApiError;
use crate::queue::{TaskState, TileReport, WorkerId};
use crate::state::{AppState, now};

/// Small JSON bodies of the worker protocol.
const SMALL: usize = 64 << 10;

pub async fn scene(
    _: WorkerAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<impl IntoResponse, ApiError> {
    let id = body::id("job", &raw)?;
    let scene = state.blocking(move |s| Ok(s.queue().scene(id)?)).await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], scene))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LeaseRequest {
    worker: String,
    build: String,
    /// Long poll: how long to hold the request open for work to appear.
    #[serde(default)]
    wait_seconds: f64,
}

/// The longest long poll.
const MAX_WAIT: f64 = 60.0;

pub async fn lease(
    _: WorkerAuth,
    State(state): State<AppState>,
    headers: HeaderMap,
    raw: Body,
) -> Result<Response, ApiError> {
    let request: LeaseRequest = body::json(&headers, raw, SMALL).await?;
    if request.worker.is_empty() || request.worker.len() > 128 {
        return Err(ApiError::BadRequest(
            "worker: must be 1 to 128 characters".into(),
        ));
    }
    if !(request.wait_seconds.is_finite() && (0.0..=MAX_WAIT).contains(&request.wait_seconds)) {
        return Err(ApiError::BadRequest(format!(
            "wait_seconds: must be between 0 and {MAX_WAIT}"
        )));
    }
    let deadline = Instant::now() + Duration::from_secs_f64(request.wait_seconds);
    let request = Arc::new(request);
    loop {
        // Listen before looking, so work queued in between is not missed.
        let work = state.work.notified();
        tokio::pin!(work);
        work.as_mut().enable();
        if let Some(lease) = try_lease(&state, request.clone()).await? {
            return Ok(lease);
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() || tokio::time::timeout(left, work).await.is_err() {
            state.metrics.asked(&request.worker, &request.build, now());
            return Ok(StatusCode::NO_CONTENT.into_response());
        }
    }
}

/// One attempt at leasing a task: its JSON answer, or `None`.
async fn try_lease(
    state: &AppState,
    request: Arc<LeaseRequest>,
) -> Result<Option<Response>, ApiError> {
    state
        .blocking(move |s| {
            let t = now();
            let seconds = s.settings.lease_seconds;
            let worker = WorkerId {
                name: &request.worker,
                build: &request.build,
            };
            let lease = {
                let mut queue = s.queue();
                let expired = queue.expire(t)?;
                if expired > 0 {
                    tracing::info!(tasks = expired, "leases expired; tasks queued again");
                }
                queue.lease(worker, t, seconds)?
            };
            let Some(l) = lease else {
                return Ok(None);
            };
            s.metrics.leased(&request.worker, &request.build, t);
            tracing::debug!(task = l.task, job = l.job, frame = l.frame, worker = %request.worker, "leased");
            Ok(Some(
                Json(json!({
                    "task": l.task,
                    "job": l.job,
                    "frame": l.frame,
                    "time": l.time,
                    "rect": l.rect,
                    "epoch": l.epoch,
                    "lease_seconds": seconds,
                }))
                .into_response(),
            ))
        })
        .await
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EpochRequest {
    epoch: i64,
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
    state
        .blocking(move |s| {
            let seconds = s.settings.lease_seconds;
            s.queue().heartbeat(task, request.epoch, now(), seconds)?;
            Ok(Json(json!({ "lease_seconds": seconds })))
        })
        .await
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
    state
        .blocking(move |s| {
            s.queue().release(task, request.epoch)?;
            s.work.notify_waiters();
            tracing::info!(task, "task given back");
            Ok(Json(json!({})))
        })
        .await
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FailRequest {
    epoch: i64,
    worker: String,
    message: String,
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
    let message: String = request.message.chars().take(4000).collect();
    state
        .blocking(move |s| {
            s.queue()
                .fail(task, request.epoch, &request.worker, &message)?;
            s.metrics.failed(&request.worker, now());
            s.work.notify_waiters();
            tracing::warn!(task, worker = %request.worker, "task failed: {message}");
            Ok(Json(json!({})))
        })
        .await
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
        })
    }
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
    let png = body::read(&headers, raw_body, state.settings.bodies.tile).await?;
    let finish = match state
        .blocking(move |s| accept_tile(s, task, query.epoch, &report, &png))
        .await?
    {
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
        tokio::task::spawn_blocking(move || {
            let (job, frame) = (finish.job, finish.frame);
            if let Err(e) = finish.run(&background) {
                tracing::error!(
                    job,
                    frame,
                    "writing the frame: {e} (retried at the next start)"
                );
            }
        });
    }
    Ok(Json(
        json!({ "frame_done": frame_done, "already_accepted": false }),
    ))
}

pub async fn metrics(_: AnyAuth, State(state): State<AppState>) -> Result<Response, ApiError> {
    state
        .blocking(|s| {
            let (counts, depth, jobs) = {
                let queue = s.queue();
                let (counts, depth) = queue.task_totals()?;
                (counts, depth, queue.job_totals()?)
            };
            let tasks: Vec<(&str, i64)> = TaskState::ALL
                .iter()
                .map(|&st| (st.as_str(), counts.get(st)))
                .collect();
            let text = s.metrics.render(now(), &tasks, depth, &jobs);
            Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text).into_response())
        })
        .await
}
