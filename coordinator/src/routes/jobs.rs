//! Jobs: submit, list, inspect, edit, cancel, retry, delete; frames.

use axum::Json;
use axum::body::{Body, Bytes};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::IntoResponse;
use serde::Deserialize;
use serde_json::{Value, json};

use super::{body, view};
use crate::auth::ClientAuth;
use crate::error::ApiError;
use crate::queue::JobRecord;
use crate::state::{AppState, Shared, now};
use crate::submit::{JobRequest, prepare_job};

/// The job's full view.
fn job_view(s: &Shared, id: i64) -> Result<Value, ApiError> {
    let (record, frames) = {
        let queue = s.queue();
        (queue.job(id)?, queue.frames(id)?)
    };
    Ok(view::job(&record, Some(&frames), live(s, &record)))
}

/// A job's rate and the workers that could take its tasks, now.
fn live(s: &Shared, record: &JobRecord) -> view::Live {
    let t = now();
    view::Live {
        tiles_per_second: s.metrics.job_rate(record.id, t),
        workers: s.metrics.builds(record.build.as_deref(), t),
    }
}

pub async fn submit(
    _: ClientAuth,
    State(state): State<AppState>,
    headers: HeaderMap,
    raw: Body,
) -> Result<impl IntoResponse, ApiError> {
    let request: JobRequest = body::json(&headers, raw, state.settings.bodies.job).await?;
    state
        .blocking(move |s| {
            let job = prepare_job(request, &s.data, &s.settings.jobs, now())?;
            let (id, new) = s.queue().create_job(&job)?;
            s.work.notify_waiters();
            if new {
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
            Ok((status, Json(job_view(s, id)?)))
        })
        .await
}

pub async fn list(_: ClientAuth, State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    state
        .blocking(|s| {
            let records = s.queue().jobs()?;

            let jobs: Vec<Value> = records
                .iter()
                .map(|r| view::job(r, None, live(s, r)))
                .collect();
            Ok(Json(json!({ "jobs": jobs })))
        })
        .await
}

pub async fn show(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", &raw)?;
    state.blocking(move |s| Ok(Json(job_view(s, id)?))).await
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Edit {
    priority: Option<i64>,
    name: Option<String>,
}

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
        .blocking(move |s| {
            s.queue().update(id, edit.priority, edit.name.as_deref())?;
            s.work.notify_waiters();
            Ok(Json(job_view(s, id)?))
        })
        .await
}

pub async fn cancel(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", &raw)?;
    state
        .blocking(move |s| {
            s.queue().cancel(id)?;
            tracing::info!(job = id, "job cancelled");
            Ok(Json(job_view(s, id)?))
        })
        .await
}

pub async fn retry(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", &raw)?;
    state
        .blocking(move |s| {
            s.queue().retry(id)?;
            s.work.notify_waiters();
            tracing::info!(job = id, "job queued again");
            Ok(Json(job_view(s, id)?))
        })
        .await
}

pub async fn delete(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<StatusCode, ApiError> {
    let id = body::id("job", &raw)?;
    state
        .blocking(move |s| {
            s.queue().delete(id)?;
            s.assembler.forget(id);
            s.metrics.forget_job(id);
            let dir = s.data.job(id);
            if dir.exists() {
                std::fs::remove_dir_all(&dir)
                    .map_err(|e| ApiError::internal("deleting the job's files", e))?;
            }
            tracing::info!(job = id, "job deleted");
            Ok(StatusCode::NO_CONTENT)
        })
        .await
}

pub async fn frame(
    _: ClientAuth,
    State(state): State<AppState>,
    Path((raw_job, raw_frame)): Path<(String, String)>,
) -> Result<impl IntoResponse, ApiError> {
    let id: i64 = body::id("job", &raw_job)?;
    let number: u32 = body::id("frame", raw_frame.trim_end_matches(".png"))?;
    state
        .blocking(move |s| {
            let record = {
                let queue = s.queue();
                queue.job(id)?;
                queue.frame(id, number)?
            };
            let record = record
                .ok_or_else(|| ApiError::NotFound(format!("job {id} has no frame {number}")))?;
            if !record.written {
                return Err(ApiError::Conflict(format!(
                    "frame {number} of job {id} is not finished ({} of {} tiles)",
                    record.tiles_done, record.tiles_total
                )));
            }
            let bytes = std::fs::read(s.data.frame(id, number))
                .map_err(|e| ApiError::internal("reading a frame", e))?;
            Ok(([(header::CONTENT_TYPE, "image/png")], Bytes::from(bytes)))
        })
        .await
}
