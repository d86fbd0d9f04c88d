//! `GET /v1/jobs/{id}/timeline`: a job's frames with when each was sent
//! out and finished, its cost and error: the dashboard's charts and its
//! dispatch order against finish order. Two store reads, whatever the
//! frame count.

use axum::Json;
use axum::extract::{Path, State};
use serde_json::{Value, json};

use super::{body, view};
use crate::auth::ClientAuth;
use crate::error::ApiError;
use crate::state::AppState;

#[utoipa::path(
    get,
    path = "/v1/jobs/{id}/timeline",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    responses(
        (status = 200, description = "The job's frames with when each was sent out and finished", body = crate::routes::openapi::schemas::Timeline),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn show(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", &raw)?;
    let record = state.store.job(id).await?;
    let frames = state.store.timeline(id).await?;
    let frames: Vec<Value> = frames
        .iter()
        .map(|f| {
            let r = &f.record;
            json!({
                "frame": r.frame,
                "time": r.time,
                "dispatch": f.dispatch,
                "first_leased": f.first_leased,
                "finished": f.finished,
                "wall_seconds": r.wall_seconds,
                "cpu_seconds": r.cpu_seconds,
                "rmse": if r.tiles_done == r.tiles_total { r.error.rmse() } else { None },
                "state": view::frame_state(&record.state, r),
            })
        })
        .collect();
    Ok(Json(json!({ "job": id, "frames": frames })))
}
