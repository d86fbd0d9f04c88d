//! `GET /v1/farm`: the farm at a glance for the dashboard's overview:
//! jobs and tasks by state, workers by state, tiles accepted a minute
//! over the last hour, and the frames finished last. One store call of a
//! fixed number of reads, each over an index range or the workers' table.

use axum::Json;
use axum::extract::State;
use serde_json::{Map, Value, json};

use crate::auth::ClientAuth;
use crate::error::ApiError;
use crate::state::{AppState, now};

#[utoipa::path(
    get,
    path = "/v1/farm",
    tag = "farm",
    security(("client_token" = []), ("dashboard_session" = [])),
    responses(
        (status = 200, description = "The farm at a glance", body = crate::routes::openapi::schemas::Farm),
    ),
)]
pub async fn show(_: ClientAuth, State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    let farm = state
        .store
        .farm(now(), state.settings.lease_seconds)
        .await?;
    let jobs: Map<String, Value> = farm
        .jobs
        .iter()
        .map(|(s, n)| (s.clone(), json!(n)))
        .collect();
    let w = farm.workers;
    let recent: Vec<Value> = farm
        .recent_frames
        .iter()
        .map(|f| {
            json!({
                "job": f.job,
                "name": f.name,
                "frame": f.frame,
                "finished": f.finished,
                "thumbnail_url": format!(
                    "/v1/jobs/{}/frames/{}/thumbnail?generation={}",
                    f.job, f.frame, f.generation
                ),
            })
        })
        .collect();
    Ok(Json(json!({
        "jobs": jobs,
        "tasks": {
            "queued": farm.queued,
            "runnable": farm.runnable,
            "leased": farm.leased,
        },
        "workers": {
            "idle": w.idle,
            "rendering": w.rendering,
            "draining": w.draining,
            "drained": w.drained,
            "offline": w.offline,
            "quarantined": w.quarantined,
        },
        "tiles_per_minute": farm.tiles_per_minute,
        "recent_frames": recent,
    })))
}
