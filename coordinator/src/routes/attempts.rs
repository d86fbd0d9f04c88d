//! A frame's task attempts: who rendered each of its tiles, when, what
//! became of each try, and the worker's render log (`dusk log`).

use axum::Json;
use axum::extract::{Path, State};
use serde_json::{Value, json};

use super::{body, view};
use crate::auth::ClientAuth;
use crate::error::ApiError;
use crate::state::AppState;
use crate::store::{AttemptRecord, TaskHistory};

#[utoipa::path(
    get,
    path = "/v1/jobs/{id}/frames/{frame}/attempts",
    tag = "frames",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id"), ("frame" = u32, Path, example = 0, description = "The frame's number")),
    responses(
        (status = 200, description = "The frame's tasks in tile order, each with its attempts", body = crate::routes::openapi::schemas::FrameAttempts),
        (status = 404, description = "No such job or frame", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn list(
    _: ClientAuth,
    State(state): State<AppState>,
    Path((raw_job, raw_frame)): Path<(String, String)>,
) -> Result<Json<Value>, ApiError> {
    let id: i64 = body::id("job", &raw_job)?;
    let number: u32 = body::id("frame", &raw_frame)?;
    let job = state.store.job(id).await?;
    let record = state
        .store
        .frame(id, number)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("job {id} has no frame {number}")))?;
    let tasks = state.store.attempts(id, number).await?;
    Ok(Json(json!({
        "job": id,
        "frame": number,
        "time": record.time,
        "state": view::frame_state(&job.state, &record),
        "generation": record.generation,
        "tasks": tasks.iter().map(task).collect::<Vec<_>>(),
    })))
}

fn task(t: &TaskHistory) -> Value {
    json!({
        "task": t.task,
        "tile": t.index,
        "rect": t.rect,
        "state": t.state,
        "failures": t.failures,
        "last_error": t.last_error,
        "attempts": t.attempts.iter().enumerate().map(|(i, a)| attempt(i + 1, a)).collect::<Vec<_>>(),
    })
}

fn attempt(number: usize, a: &AttemptRecord) -> Value {
    json!({
        "attempt": number,
        "epoch": a.epoch,
        "worker": a.worker,
        "started": a.started,
        "ended": a.ended,
        "seconds": a.ended.map(|e| (e - a.started).max(0.0)),
        "outcome": a.outcome.as_str(),
        "message": a.message,
        "log": a.log,
        "wall_seconds": a.cost.map(|c| c.wall_seconds),
        "cpu_seconds": a.cost.map(|c| c.cpu_seconds),
        "rmse": a.cost.and_then(|c| c.rmse),
    })
}
