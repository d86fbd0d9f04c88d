//! `GET /v1/jobs/{id}/plan`: what `dusk-render explain` says of a job's
//! effective scene, with the overrides it was submitted with.

use axum::Json;
use axum::extract::{Path, State};
use serde_json::{Value, json};

use super::body;
use crate::auth::ClientAuth;
use crate::error::ApiError;
use crate::state::AppState;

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
