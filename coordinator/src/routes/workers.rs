//! Workers as the client sees them: the list (`GET /v1/workers`), drain
//! (`POST /v1/workers/{name}/drain`) and lifting a quarantine (`DELETE
//! /v1/workers/{name}/quarantine`). Everything shown comes from the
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
        "quarantined": w.quarantined,
        "quarantine": w.quarantine_evidence.as_deref().map(evidence),
    })
}

/// A quarantine's evidence as stored (JSON), or the text itself should it
/// not parse.
fn evidence(text: &str) -> Value {
    serde_json::from_str(text).unwrap_or_else(|_| Value::String(text.to_owned()))
}

/// `DELETE /v1/workers/{name}/quarantine`: the worker may lease again
/// (after its machine or build is mended). Its tiles accepted before were
/// already rendered again.
pub async fn lift_quarantine(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let t = now();
    let was = state.store.lift_quarantine(&name).await?;
    if was {
        tracing::info!(worker = %name, "quarantine lifted");
        state
            .events
            .publish(crate::events::worker(&name, "quarantine lifted"));
    }
    let unknown = || ApiError::NotFound(format!("no worker {name:?} has asked for work"));
    let record = state.store.worker(&name, t).await?.ok_or_else(unknown)?;
    Ok(Json(view(&record, t, state.settings.lease_seconds)))
}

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
