//! Workers as the client sees them: the list (`GET /v1/workers`), drain
//! (`POST /v1/workers/{name}/drain`) and lifting a quarantine (`DELETE
//! /v1/workers/{name}/quarantine`). Everything shown comes from the
//! store (the workers' rows, the leases they hold, the tiles accepted from
//! them), so every replica shows the same; a worker's state is derived
//! from those rows and the time ([`WorkerRecord::state`]), never kept.

use axum::Json;
use axum::body::Body;
use axum::extract::{Path, RawQuery, State};
use axum::http::{HeaderMap, StatusCode};
use serde::Deserialize;
use serde_json::{Value, json};

use super::body;
use super::page::PageRequest;
use crate::auth::{ClientAuth, SharedWorkerAuth};
use crate::error::ApiError;
use crate::state::{AppState, now};
use crate::store::credential::{self, Added, CredentialKind};
use crate::store::{Page, WorkerRecord, WorkerState, bad_worker_name};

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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Registration {
    worker: String,
}

/// `POST /v1/workers/register {"worker": NAME}`, with the shared worker
/// token: a credential of the worker's own (`201`), shown this once. Its
/// leases belong to it, and revoking it shuts out this worker alone.
pub async fn register(
    _: SharedWorkerAuth,
    State(state): State<AppState>,
    headers: HeaderMap,
    raw: Body,
) -> Result<(StatusCode, Json<Value>), ApiError> {
    let request: Registration = body::json(&headers, raw, 4 << 10).await?;
    let name = request.worker;
    if let Some(why) = bad_worker_name(&name) {
        return Err(ApiError::BadRequest(why));
    }
    let token = credential::new_token();
    let hash = credential::hash(&token);
    let at = (now(), true);
    match state
        .store
        .add_credential(CredentialKind::Worker, &name, &hash, at)
        .await?
    {
        Added::Added => {
            tracing::info!(worker = %name, "worker registered");
            let answer = json!({ "worker": name, "credential": token });
            Ok((StatusCode::CREATED, Json(answer)))
        }
        Added::Live => Err(ApiError::Conflict(format!(
            "worker {name:?} is registered already: it keeps the credential it was given \
             (dusk-worker --credential-file); if that is lost, revoke it (`dusk revoke-worker \
             {name}`) and issue another (`dusk-coordinator token add --worker {name}`)"
        ))),
        Added::Revoked => Err(ApiError::Revoked(format!(
            "worker {name:?}'s credential was revoked, and a revoked worker cannot register \
             again: an operator issues it another (`dusk-coordinator token add --worker {name}`)"
        ))),
    }
}

/// `DELETE /v1/workers/{name}/credential`: revokes the worker's own
/// credential; its requests are refused within a few seconds
/// ([`crate::auth::NAMED_CACHE_SECONDS`]) and its lease lapses to others.
pub async fn revoke(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Json<Value>, ApiError> {
    let revoked = state
        .store
        .revoke_credential(CredentialKind::Worker, &name, now())
        .await?;
    if !revoked {
        return Err(ApiError::NotFound(format!(
            "worker {name:?} has no credential of its own to revoke"
        )));
    }
    tracing::info!(worker = %name, "worker credential revoked");
    state
        .events
        .publish(crate::events::worker(&name, "revoked"));
    Ok(Json(json!({ "worker": name, "revoked": true })))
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
