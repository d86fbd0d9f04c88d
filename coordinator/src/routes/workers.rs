//! Workers as the client sees them: the list (`GET /v1/workers`) and
//! drain (`POST /v1/workers/{name}/drain`). Everything shown comes from the
//! store (the workers' rows, the leases they hold, the tiles accepted from
//! them), so every replica shows the same; a worker's state is derived
//! from those rows and the time ([`WorkerRecord::state`]), never kept.

use axum::Json;
use axum::extract::{Path, RawQuery, State};
use serde_json::{Value, json};

use super::page::PageRequest;
use crate::auth::ClientAuth;
use crate::error::ApiError;
use crate::state::{AppState, now};
use crate::store::{Page, WorkerRecord, WorkerState};

/// A worker's JSON (API.md, `GET /v1/workers`).
pub fn view(w: &WorkerRecord, now: f64, lease_seconds: f64) -> Value {
    let task = w.task.map(|t| {
        json!({
            "task": t.task,
            "job": t.job,
            "frame": t.frame,
            "tile": t.tile,
            "rect": t.rect,
            "since": t.since,
        })
    });
    json!({
        "name": w.name,
        "build": w.build,
        "host": w.host,
        "tags": crate::formats::user_tags(&w.tags),
        "state": w.state(now, lease_seconds).as_str(),
        "task": task,
        "last_seen": w.heard(lease_seconds),
        "tiles_done": w.tiles_done,
        "failures": w.failures,
        "tiles_last_hour": w.recent_tiles,
        "seconds_per_tile": w.recent_seconds_per_tile,
        "drain_requested": w.drain_requested,
        "drained": w.drained,
    })
}

#[utoipa::path(
    get,
    path = "/v1/workers",
    tag = "workers",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("limit" = Option<u32>, Query, minimum = 1, maximum = 1000, description = "Items a page (default 100)"), ("after" = Option<String>, Query, description = "The `next` cursor of the page before")),
    responses(
        (status = 200, description = "A page of workers, by name", body = crate::routes::openapi::schemas::WorkerPage),
        (status = 400, description = "A bad parameter or cursor", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn list(
    _: ClientAuth,
    State(state): State<AppState>,
    RawQuery(query): RawQuery,
) -> Result<Json<Value>, ApiError> {
    let request = PageRequest::parse(query.as_deref())?;
    let t = now();
    let page = Page {
        after: request.after.as_deref(),
        limit: request.limit + 1,
    };
    let records = state.store.workers(page, t).await?;
    let (records, next) = request.finish(records, |w| w.name.clone());
    let lease_seconds = state.settings.lease_seconds;
    let workers: Vec<Value> = records.iter().map(|w| view(w, t, lease_seconds)).collect();
    Ok(Json(json!({ "workers": workers, "next": next })))
}

#[utoipa::path(
    post,
    path = "/v1/workers/{name}/drain",
    tag = "workers",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("name" = String, Path, example = "w1", description = "The worker's name (`dusk-worker --name`)")),
    responses(
        (status = 200, description = "Asked to drain: the worker", body = crate::routes::openapi::schemas::Worker),
        (status = 404, description = "No worker of that name has asked for work", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The worker is offline, or older than drain", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn drain(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let t = now();
    let lease_seconds = state.settings.lease_seconds;
    let unknown = || ApiError::NotFound(format!("no worker {name:?} has asked for work"));
    let record = state.store.worker(&name, t).await?.ok_or_else(unknown)?;
    if record.state(t, lease_seconds) == WorkerState::Offline {
        return Err(ApiError::Conflict(format!(
            "worker {name:?} is offline (last heard from {:.0} s ago): there is nothing to drain",
            t - record.heard(lease_seconds)
        )));
    }
    if !record.drains {
        return Err(ApiError::Conflict(format!(
            "worker {name:?} is older than drain (its lease requests do not say it obeys one): \
             stop it instead (SIGTERM finishes its task first)"
        )));
    }
    state.store.request_drain(&name, t).await?;
    tracing::info!(worker = %name, "worker asked to drain");
    state.events.publish(crate::events::worker(&name, "drain"));
    let record = state.store.worker(&name, t).await?.ok_or_else(unknown)?;
    Ok(Json(view(&record, t, lease_seconds)))
}
