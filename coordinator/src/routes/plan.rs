//! `GET /v1/jobs/{id}/plan`: what `dusk-render explain` says of a job's
//! effective scene, with the overrides it was submitted with.

use axum::Json;
use axum::extract::{Path, State};
use serde_json::{Value, json};

use super::body;
use crate::auth::ClientAuth;
use crate::error::ApiError;
use crate::state::AppState;

#[utoipa::path(
    get,
    path = "/v1/jobs/{id}/plan",
    tag = "jobs",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("id" = i64, Path, example = 1, description = "The job's id")),
    responses(
        (status = 200, description = "What `dusk-render explain` prints for the job's scene", body = crate::routes::openapi::schemas::Plan),
        (status = 404, description = "No such job", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "A mesh asset the scene uses is gone", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn show(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(raw): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let id = body::id("job", &raw)?;
    let overrides = state.store.overrides(id).await?;
    let plan = state
        .plans
        .plan(state.store.as_ref(), &state.objects, id)
        .await?;
    // Kept by coordinators of schema 8 on; null for a job from before.
    let overrides: Value = overrides
        .and_then(|text| serde_json::from_str(&text).ok())
        .unwrap_or(Value::Null);
    Ok(Json(json!({
        "job": id,
        "plan": plan,
        "overrides": overrides,
    })))
}
