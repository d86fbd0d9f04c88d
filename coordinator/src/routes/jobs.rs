//! Jobs: submit, list, inspect, edit, cancel, retry, delete; frames and
//! their thumbnails.

use std::collections::HashMap;

use axum::Json;
use axum::body::Body;
use axum::extract::{Path, RawQuery, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::IntoResponse;
use serde::Deserialize;
use serde_json::{Value, json};

use super::page::PageRequest;
use super::{body, view};
use crate::auth::ClientAuth;
use crate::error::ApiError;
use crate::events;
use crate::formats;
use crate::objects::keys;
use crate::state::{AppState, Shared, now};
use crate::store::dashboard::{JOB_STATES, JobFilter};
use crate::store::{FrameRecord, JobRecord, StoreError, WorkerBuilds};
use crate::submit::{JobRequest, parse_frame_list, prepare_job};
use crate::thumbnail;

/// The most frames a job's view holds; the rest are paged from
/// `GET /v1/jobs/{id}/frames` (so a 100,000-frame job's answer stays
/// small, and its cost independent of the job's length).
pub const FRAMES_IN_VIEW: usize = 1000;

/// The job's view, with its first [`FRAMES_IN_VIEW`] frames and the
/// cursor of the rest (`frames_next`, null when none are left).
async fn job_view(s: &Shared, id: i64) -> Result<Value, ApiError> {
    let record = s.store.job(id).await?;
    let page = PageRequest::first(FRAMES_IN_VIEW);
    let frames = s.store.frames(id, None, page.limit + 1).await?;
    let (frames, next) = page.finish(frames, |f| f.frame.to_string());
    let live = live(s, &record).await?;
    let mut view = view::job(&record, Some(&frames), live);
    view["frames_next"] = json!(next);
    view["verification"] = view::verification(&s.store.verification(id).await?);
    Ok(view)
}

/// `GET /v1/jobs/{id}/frames?limit=&after=`: a page of a job's frames, in
/// frame order (API.md, "Lists").
#[utoipa::path(
    get,
    path = "/v1/jobs/{id}/frames",
    tag = "frames",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id"), ("limit" = Option<u32>, Query, minimum = 1, maximum = 1000, description = "Items a page (default 100)"), ("after" = Option<String>, Query, description = "The `next` cursor of the page before")),
    responses(
        (status = 200, description = "A page of the job's frames, in frame order", body = crate::routes::openapi::schemas::FramePage),
        (status = 400, description = "A bad parameter or cursor", body = crate::routes::openapi::schemas::Error),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn frames(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
    RawQuery(query): RawQuery,
) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", &raw)?;
    let request = PageRequest::parse(query.as_deref())?;
    let after = request
        .after
        .as_deref()
        .map(|key| {
            key.parse::<u32>().map_err(|_| {
                ApiError::BadRequest(
                    "after: not a cursor of this list (pass back a `next` as it came)".into(),
                )
            })
        })
        .transpose()?;
    let record = state.store.job(id).await?;
    let frames = state.store.frames(id, after, request.limit + 1).await?;
    let (frames, next) = request.finish(frames, |f| f.frame.to_string());
    Ok(Json(json!({
        "job": id,
        "frames": view::frames(&record, &frames),
        "next": next,
    })))
}

/// A job's rate and the workers that could take its tasks, now (from the
/// store, so every replica says the same).
async fn live(s: &Shared, record: &JobRecord) -> Result<view::Live, ApiError> {
    let t = now();
    Ok(view::Live {
        tiles_per_second: s.store.tiles_per_second(record.id, t).await?,
        workers: WorkerBuilds::of(
            &s.store.recent_workers(t).await?,
            record.build.as_deref(),
            &record.requires,
        ),
    })
}

#[utoipa::path(
    post,
    path = "/v1/jobs",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    request_body = crate::submit::JobRequest,
    responses(
        (status = 201, description = "Queued: the job", body = crate::routes::openapi::schemas::Job),
        (status = 200, description = "A submission with this `client_token` exists: that job", body = crate::routes::openapi::schemas::Job),
        (status = 400, description = "A bad body, scene, frame list or asset", body = crate::routes::openapi::schemas::Error),
        (status = 413, description = "A body, frame count, resolution or tile count over its limit", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn submit(
    ClientAuth(submitter): ClientAuth,
    State(state): State<AppState>,
    headers: HeaderMap,
    raw: Body,
) -> Result<impl IntoResponse, ApiError> {
    let request: JobRequest = body::json(&headers, raw, state.settings.bodies.job).await?;
    let limits = state.settings.jobs;
    let mut prepared = tokio::task::spawn_blocking(move || prepare_job(request, &limits, now()))
        .await
        .map_err(|e| ApiError::internal("checking the scene", e))??;
    prepared.check_tile_bytes(state.settings.bodies.tile)?;
    prepared.job.notify = state
        .settings
        .notify
        .destination(prepared.job.notify.as_deref())?;
    prepared.check_assets(&state.objects).await?;
    if let Some(name) = submitter {
        // A person's own token names the submitter; what the body claims
        // (`user@host` from the client) is kept beside it.
        prepared.job.submitted_by = Some(match prepared.job.submitted_by.take() {
            Some(claim) if claim != name => format!("{name} ({claim})"),
            _ => name,
        });
    }
    let job = &prepared.job;
    let (id, new) = state.store.create_job(job).await?;
    if new {
        state
            .events
            .publish(events::job(id, "submitted", Some("queued")));
        tracing::info!(
            job = id,
            name = %job.name,
            frames = job.frames.len(),
            "job queued ({}×{})",
            job.width,
            job.height
        );
    }
    let status = if new {
        StatusCode::CREATED
    } else {
        StatusCode::OK
    };
    Ok((status, Json(job_view(&state, id).await?)))
}

/// `GET /v1/jobs/{id}/notifications`: the job's end deliveries.
#[utoipa::path(
    get,
    path = "/v1/jobs/{id}/notifications",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    responses(
        (status = 200, description = "The deliveries of the job's ends, oldest first", body = crate::routes::openapi::schemas::Notifications),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn notifications(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", &raw)?;
    let record = state.store.job(id).await?;
    let deliveries = state.store.deliveries(id).await?;
    Ok(Json(json!({
        "job": id,
        "notify": record.notify,
        "notifications": deliveries.iter().map(view::delivery).collect::<Vec<_>>(),
    })))
}

/// A page of jobs, newest first (API.md, "Lists"), each with its rate and
/// workers: a fixed number of reads, whatever the page's length.
#[utoipa::path(
    get,
    path = "/v1/jobs",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("limit" = Option<u32>, Query, minimum = 1, maximum = 1000, description = "Items a page (default 100)"), ("after" = Option<String>, Query, description = "The `next` cursor of the page before"), ("state" = Option<String>, Query, description = "Only jobs in this state: queued, running, paused, done, failed or cancelled"), ("name" = Option<String>, Query, description = "Only jobs whose name contains this (ASCII letters without case)")),
    responses(
        (status = 200, description = "A page of jobs, newest first, without their frames", body = crate::routes::openapi::schemas::JobPage),
        (status = 400, description = "A bad parameter or cursor", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn list(
    _: ClientAuth,
    State(state): State<AppState>,
    RawQuery(query): RawQuery,
) -> Result<Json<Value>, ApiError> {
    let (request, extra) = PageRequest::parse_with(query.as_deref(), &["state", "name"])?;
    let filter = job_filter(extra)?;
    let records = state
        .store
        .jobs_where(&filter, request.after_id()?, request.limit + 1)
        .await?;
    let (records, next) = request.finish(records, |r| r.id.to_string());
    let t = now();
    let ids: Vec<i64> = records.iter().map(|r| r.id).collect();
    let rates = state.store.tiles_per_second_of(&ids, t).await?;
    let seen = state.store.recent_workers(t).await?;
    let jobs: Vec<Value> = records
        .iter()
        .zip(rates)
        .map(|(r, tiles_per_second)| {
            let live = view::Live {
                tiles_per_second,
                workers: WorkerBuilds::of(&seen, r.build.as_deref(), &r.requires),
            };
            view::job(r, None, live)
        })
        .collect();
    Ok(Json(json!({ "jobs": jobs, "next": next })))
}

/// The filters of a job list: `state` (one of the job states, exactly)
/// and `name` (a substring, ASCII letters without case).
fn job_filter(mut extra: HashMap<String, String>) -> Result<JobFilter, ApiError> {
    let state = extra.remove("state").filter(|s| !s.is_empty());
    if let Some(state) = &state
        && !JOB_STATES.contains(&state.as_str())
    {
        return Err(ApiError::BadRequest(format!(
            "state: {state:?} is not a job state (one of {})",
            JOB_STATES.join(", ")
        )));
    }
    let name = extra.remove("name").filter(|n| !n.is_empty());
    if name.as_ref().is_some_and(|n| n.chars().count() > 200) {
        return Err(ApiError::BadRequest(
            "name: longer than 200 characters (no job name is longer)".into(),
        ));
    }
    Ok(JobFilter { state, name })
}

#[utoipa::path(
    get,
    path = "/v1/jobs/{id}",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    responses(
        (status = 200, description = "The job, with its first 1,000 frames", body = crate::routes::openapi::schemas::Job),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn show(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", &raw)?;
    Ok(Json(job_view(&state, id).await?))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"priority": 1, "name": "edited"}))]
struct Edit {
    priority: Option<i64>,
    name: Option<String>,
}

#[utoipa::path(
    patch,
    path = "/v1/jobs/{id}",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    request_body = Edit,
    responses(
        (status = 200, description = "The job", body = crate::routes::openapi::schemas::Job),
        (status = 400, description = "A malformed or wrong-typed body", body = crate::routes::openapi::schemas::Error),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn edit(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
    headers: HeaderMap,
    raw_body: Body,
) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", &raw)?;
    let edit: Edit = body::json(&headers, raw_body, 64 << 10).await?;
    if edit.name.as_ref().is_some_and(|n| n.chars().count() > 200) {
        return Err(ApiError::BadRequest(
            "name: longer than 200 characters".into(),
        ));
    }
    state
        .store
        .update(id, edit.priority, edit.name.as_deref())
        .await?;
    changed(&state, id, "edited").await
}

/// A change of a job's state, as a route asks for it.
#[derive(Debug, Clone, Copy)]
enum Change {
    Cancel,
    Pause,
    Resume,
    Retry,
}

impl Change {
    async fn apply(self, s: &Shared, id: i64) -> Result<(), StoreError> {
        match self {
            Self::Cancel => s.store.cancel(id).await,
            Self::Pause => s.store.pause(id).await,
            Self::Resume => s.store.resume(id).await,
            Self::Retry => s.store.retry(id).await,
        }
    }

    /// What the dashboard's event says happened.
    fn done(self) -> &'static str {
        match self {
            Self::Cancel => "cancelled",
            Self::Pause => "paused",
            Self::Resume => "resumed",
            Self::Retry => "retried",
        }
    }
}

/// Applies `change` to the job at `raw`, logs it, tells the dashboard,
/// and answers with the job.
async fn change_job(state: &AppState, raw: &str, change: Change) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", raw)?;
    change.apply(state, id).await?;
    tracing::info!(job = id, "job {}", change.done());
    changed(state, id, change.done()).await
}

/// The job's view after `change`, which the dashboard is told of.
async fn changed(state: &AppState, id: i64, change: &str) -> Result<Json<Value>, ApiError> {
    let view = job_view(state, id).await?;
    state
        .events
        .publish(events::job(id, change, view["state"].as_str()));
    Ok(Json(view))
}

#[utoipa::path(
    post,
    path = "/v1/jobs/{id}/cancel",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    responses(
        (status = 200, description = "Cancelled: the job", body = crate::routes::openapi::schemas::Job),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The job is not in a state that allows it", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn cancel(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    change_job(&state, &raw, Change::Cancel).await
}

#[utoipa::path(
    post,
    path = "/v1/jobs/{id}/pause",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    responses(
        (status = 200, description = "Paused: the job", body = crate::routes::openapi::schemas::Job),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The job is not in a state that allows it", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn pause(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    change_job(&state, &raw, Change::Pause).await
}

#[utoipa::path(
    post,
    path = "/v1/jobs/{id}/resume",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    responses(
        (status = 200, description = "Running again: the job", body = crate::routes::openapi::schemas::Job),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The job is not in a state that allows it", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn resume(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    change_job(&state, &raw, Change::Resume).await
}

#[utoipa::path(
    post,
    path = "/v1/jobs/{id}/retry",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    responses(
        (status = 200, description = "Queued again: the job", body = crate::routes::openapi::schemas::Job),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The job is not in a state that allows it", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn retry(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    change_job(&state, &raw, Change::Retry).await
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"frames": "0"}))]
struct Requeue {
    /// A frame list, as in a submission (`3,10-12`).
    #[schema(min_length = 1)]
    frames: String,
}

/// Renders frames of a job again, in any state; says so plainly when no
/// worker that could take them has asked for work lately.
#[utoipa::path(
    post,
    path = "/v1/jobs/{id}/requeue",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    request_body = Requeue,
    responses(
        (status = 200, description = "The frames are queued again", body = crate::routes::openapi::schemas::Requeued),
        (status = 400, description = "A bad body, or a frame list that does not parse (`bad_frames`)", body = crate::routes::openapi::schemas::Error),
        (status = 404, description = "No such job, or a frame the job lacks", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn requeue(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
    headers: HeaderMap,
    raw_body: Body,
) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", &raw)?;
    let request: Requeue = body::json(&headers, raw_body, 64 << 10).await?;
    let record = state.store.job(id).await?;
    let frames = parse_frame_list(&request.frames, state.settings.jobs.max_frames)
        .map_err(|why| ApiError::BadFrames(format!("frames: {why}")))?;
    let queued = state.store.requeue(id, &frames, now()).await?;
    tracing::info!(job = id, frames = ?frames, tasks = queued, "frames queued again");
    let record = state.store.job(id).await.unwrap_or(record);
    state
        .events
        .publish(events::job(id, "requeued", Some(&record.state)));
    let live = live(&state, &record).await?;
    let warning = requeue_warning(&record, &live.workers);
    Ok(Json(json!({
        "job": id,
        "frames": frames,
        "tasks_queued": queued,
        "state": record.state,
        "warning": warning,
    })))
}

/// Why requeued frames will wait, if no worker that could take them has
/// asked for work in the last minute.
fn requeue_warning(record: &JobRecord, workers: &WorkerBuilds) -> Option<String> {
    if workers.compatible > 0 {
        return None;
    }
    Some(match &record.build {
        Some(build) => format!(
            "no connected worker runs this job's renderer build ({build}), so the frames wait \
             until one does: start a worker of that build, or submit the scene again as a new job"
        ),
        None => "no connected worker can take this job's tasks; the frames wait for one".into(),
    })
}

#[utoipa::path(
    delete,
    path = "/v1/jobs/{id}",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, description = "The job's id")),
    responses(
        (status = 204, description = "Deleted, with its tasks, records, tiles and frames"),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn delete(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<StatusCode, ApiError> {
    let id = body::id("job", &raw)?;
    crate::retention::delete_job(&state, id).await?;
    tracing::info!(job = id, "job deleted");
    Ok(StatusCode::NO_CONTENT)
}

/// A job and one of its frames, from the path of a frame route.
async fn job_frame(
    state: &AppState,
    raw_job: &str,
    raw_frame: &str,
) -> Result<(JobRecord, FrameRecord), ApiError> {
    let id: i64 = body::id("job", raw_job)?;
    let number = raw_frame
        .strip_suffix(".png")
        .or_else(|| raw_frame.strip_suffix(".exr"))
        .unwrap_or(raw_frame);
    let number: u32 = body::id("frame", number)?;
    let job = state.store.job(id).await?;
    let frame = state
        .store
        .frame(id, number)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("job {id} has no frame {number}")))?;
    Ok((job, frame))
}

#[utoipa::path(
    get,
    path = "/v1/jobs/{id}/frames/{frame}",
    tag = "frames",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id"), ("frame" = String, Path, example = "0", description = "The frame's number, optionally with `.png` or `.exr`")),
    responses(
        (status = 200, description = "The assembled frame in the job's format", content(("image/png"), ("image/x-exr"))),
        (status = 404, description = "No such job or frame", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The frame is not finished yet", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn frame(
    _: ClientAuth,
    State(state): State<AppState>,
    Path((raw_job, raw_frame)): Path<(String, String)>,
) -> Result<impl IntoResponse, ApiError> {
    let (job, record) = job_frame(&state, &raw_job, &raw_frame).await?;
    let (id, number) = (job.id, record.frame);
    // The newest generation stored: a requeued frame's image of the
    // generation before is served until the new one is written.
    let Some(generation) = record.written_generation.or(record.written.then_some(0)) else {
        return Err(ApiError::Conflict(format!(
            "frame {number} of job {id} is not finished ({} of {} tiles)",
            record.tiles_done, record.tiles_total
        )));
    };
    let format = formats::of_requires(&job.requires);
    let bytes = state
        .objects
        .get(&keys::frame(id, number, generation, format))
        .await?
        .ok_or_else(|| {
            ApiError::Internal(format!(
                "frame {number} of job {id} is missing from the objects"
            ))
        })?;
    Ok(([(header::CONTENT_TYPE, format.content_type())], bytes))
}

/// The query of a thumbnail request.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
struct ThumbnailQuery {
    /// Pixels on the longest side (default 256).
    #[param(minimum = 16, maximum = 1024)]
    size: Option<u32>,
    /// Which generation the asker expects (the view's `thumbnail_url`
    /// names it, so a requeued frame's new image has a new URL); the
    /// newest written is served whatever it says.
    #[allow(dead_code)]
    generation: Option<i64>,
}

#[utoipa::path(
    get,
    path = "/v1/jobs/{id}/frames/{frame}/thumbnail",
    tag = "frames",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id"), ("frame" = String, Path, example = "0", description = "The frame's number, optionally with `.png` or `.exr`"), ThumbnailQuery),
    responses(
        (status = 200, description = "An 8-bit sRGB PNG of the frame (so far)", content(("image/png"))),
        (status = 400, description = "A size out of range, or another parameter", body = crate::routes::openapi::schemas::Error),
        (status = 404, description = "No such job or frame", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn thumbnail(
    _: ClientAuth,
    State(state): State<AppState>,
    Path((raw_job, raw_frame)): Path<(String, String)>,
    RawQuery(query): RawQuery,
) -> Result<impl IntoResponse, ApiError> {
    let query: ThumbnailQuery = serde_urlencoded::from_str(query.as_deref().unwrap_or(""))
        .map_err(|e| ApiError::BadRequest(format!("query: {e}")))?;
    let size = query.size.unwrap_or(thumbnail::DEFAULT_SIZE);
    if !thumbnail::SIZES.contains(&size) {
        return Err(ApiError::BadRequest(format!(
            "size: {size} pixels; thumbnails are {} to {} pixels on their longest side",
            thumbnail::SIZES.start(),
            thumbnail::SIZES.end()
        )));
    }
    let (job, frame) = job_frame(&state, &raw_job, &raw_frame).await?;
    let png = thumbnail::thumbnail(&state, &job, &frame, size).await?;
    Ok(([(header::CONTENT_TYPE, "image/png")], png))
}
