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
            "check": t.check,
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

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"worker": "w1"}))]
pub struct Registration {
    /// 1 to 128 printable ASCII characters without spaces or `"`.
    #[schema(pattern = "^[!#-~]{1,128}$")]
    worker: String,
}

#[utoipa::path(
    post,
    path = "/v1/workers/register",
    tag = "worker protocol",
    security(("worker_token" = [])),
    request_body = Registration,
    responses(
        (status = 201, description = "The worker's own credential, shown this once", body = crate::routes::openapi::schemas::Registered),
        (status = 400, description = "A bad worker name", body = crate::routes::openapi::schemas::Error),
        (status = 403, description = "A credential of its own, or a revoked name", body = crate::routes::openapi::schemas::Error),
        (status = 409, description = "The name has a live credential", body = crate::routes::openapi::schemas::Error),
    ),
)]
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

#[utoipa::path(
    delete,
    path = "/v1/workers/{name}/credential",
    tag = "workers",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("name" = String, Path, example = "w1", description = "The worker's name (`dusk-worker --name`)")),
    responses(
        (status = 200, description = "Revoked", body = crate::routes::openapi::schemas::Revoked),
        (status = 404, description = "The worker has no credential of its own", body = crate::routes::openapi::schemas::Error),
    ),
)]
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

#[utoipa::path(
    delete,
    path = "/v1/workers/{name}/quarantine",
    tag = "workers",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("name" = String, Path, example = "w1", description = "The worker's name (`dusk-worker --name`)")),
    responses(
        (status = 200, description = "The worker, no longer quarantined", body = crate::routes::openapi::schemas::Worker),
        (status = 404, description = "No worker of that name has asked for work", body = crate::routes::openapi::schemas::Error),
    ),
)]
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
