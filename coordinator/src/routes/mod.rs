//! The HTTP routes of API v1 (coordinator/API.md), one file per resource.

pub mod assets;
mod attempts;
pub(crate) mod body;
mod farm;
mod holder;
mod jobs;
pub mod openapi;
mod page;
mod plan;
mod session;
mod timeline;
mod view;
mod worker;
mod workers;

use axum::Router;
use axum::extract::{Path as AxumPath, State};
use axum::http::{Method, Uri};
use axum::response::{IntoResponse, Response};
use axum::routing::{delete, get, post, put};

use crate::error::ApiError;
use crate::state::AppState;
use crate::web;

/// The whole API.
pub fn router(state: AppState) -> Router {
    Router::new()
        .route("/v1/health", get(health))
        .route("/v1/ready", get(ready))
        .route("/v1/openapi.json", get(openapi::spec))
        .route(
            "/v1/assets/{sha256}",
            put(assets::upload)
                .head(assets::check)
                .get(assets::download),
        )
        .route("/v1/jobs", post(jobs::submit).get(jobs::list))
        .route(
            "/v1/jobs/{id}",
            get(jobs::show).patch(jobs::edit).delete(jobs::delete),
        )
        .route("/v1/jobs/{id}/cancel", post(jobs::cancel))
        .route("/v1/jobs/{id}/pause", post(jobs::pause))
        .route("/v1/jobs/{id}/resume", post(jobs::resume))
        .route("/v1/jobs/{id}/retry", post(jobs::retry))
        .route("/v1/jobs/{id}/requeue", post(jobs::requeue))
        .route("/v1/jobs/{id}/notifications", get(jobs::notifications))
        .route("/v1/jobs/{id}/frames", get(jobs::frames))
        .route("/v1/jobs/{id}/frames/{frame}", get(jobs::frame))
        .route(
            "/v1/jobs/{id}/frames/{frame}/thumbnail",
            get(jobs::thumbnail),
        )
        .route("/v1/jobs/{id}/frames/{frame}/attempts", get(attempts::list))
        .route("/v1/jobs/{id}/scene", get(worker::scene))
        .route("/v1/jobs/{id}/plan", get(plan::show))
        .route("/v1/jobs/{id}/timeline", get(timeline::show))
        .route("/v1/farm", get(farm::show))
        .route("/v1/workers", get(workers::list))
        .route("/v1/workers/{name}/drain", post(workers::drain))
        .route(
            "/v1/workers/{name}/quarantine",
            delete(workers::lift_quarantine),
        )
        .route("/v1/workers/register", post(workers::register))
        .route("/v1/workers/{name}/credential", delete(workers::revoke))
        .route("/v1/lease", post(worker::lease))
        .route("/v1/tasks/{task}/heartbeat", post(worker::heartbeat))
        .route("/v1/tasks/{task}/tile", put(worker::upload_tile))
        .route("/v1/tasks/{task}/fail", post(worker::fail))
        .route("/v1/tasks/{task}/release", post(worker::release))
        .route("/metrics", get(worker::metrics))
        .route(
            "/v1/session",
            post(session::sign_in)
                .get(session::show)
                .delete(session::sign_out),
        )
        .route("/v1/events", get(crate::events::stream::events))
        .route("/", get(page))
        .route("/assets/{hash}/{*file}", get(asset))
        .fallback(fallback)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(axum::middleware::map_response(crate::error::json_errors))
        .with_state(state)
}

/// The dashboard, at `/`.
#[utoipa::path(
    get,
    path = "/",
    tag = "dashboard",
    security(()),
    responses((status = 200, description = "The dashboard's page", content(("text/html")))),
)]
async fn page(State(state): State<AppState>) -> Response {
    state.web.index()
}

/// One of the dashboard's files.
#[utoipa::path(
    get,
    path = "/assets/{hash}/{file}",
    tag = "dashboard",
    security(()),
    params(("hash" = String, Path, description = "The hash of the page's files, as the page names it"), ("file" = String, Path, description = "A script, style or image of the page")),
    responses(
        (status = 200, description = "The file", content(("text/javascript"), ("text/css"), ("image/svg+xml"), ("image/png"))),
        (status = 404, description = "Another hash or no such file", body = crate::routes::openapi::schemas::Error),
    ),
)]
async fn asset(
    State(state): State<AppState>,
    AxumPath((hash, file)): AxumPath<(String, String)>,
) -> Response {
    state.web.asset(&hash, &file)
}

/// Unknown API paths are JSON 404s; any other `GET` is one of the page's
/// own routes, which the page itself shows.
async fn fallback(State(state): State<AppState>, method: Method, uri: Uri) -> Response {
    if !web::is_api_path(uri.path()) && (method == Method::GET || method == Method::HEAD) {
        return state.web.index();
    }
    ApiError::NotFound("no such route (the API is under /v1)".into()).into_response()
}

/// A known route asked with a method it does not take: the API's JSON
/// error, not an empty body.
async fn method_not_allowed(method: Method, uri: Uri) -> Response {
    ApiError::MethodNotAllowed(format!("{} does not take {method}", uri.path())).into_response()
}

#[utoipa::path(
    get,
    path = "/v1/health",
    tag = "health",
    security(()),
    responses(
        (status = 200, description = "The process is up", body = crate::routes::openapi::schemas::Health),
    ),
)]
async fn health() -> axum::Json<serde_json::Value> {
    axum::Json(serde_json::json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
    }))
}

/// How long `/v1/ready` waits on each dependency.
const READY_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(3);

/// 200 when the store and the objects answer, else 503 naming the one
/// that does not (a load balancer takes the replica out of rotation
/// without restarting it).
#[utoipa::path(
    get,
    path = "/v1/ready",
    tag = "health",
    security(()),
    responses(
        (status = 200, description = "The store and the objects answer", body = crate::routes::openapi::schemas::Ready),
        (status = 503, description = "A dependency is down (`not_ready`)", body = crate::routes::openapi::schemas::Error),
    ),
)]
async fn ready(
    axum::extract::State(state): axum::extract::State<AppState>,
) -> Result<axum::Json<serde_json::Value>, ApiError> {
    let timed_out = |what: &str| format!("{what} did not answer within {READY_TIMEOUT:?}");
    let store = state.store.kind();
    match tokio::time::timeout(READY_TIMEOUT, state.store.ping()).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(ApiError::NotReady(format!("store ({store}): {e}"))),
        Err(_) => {
            return Err(ApiError::NotReady(format!(
                "store ({store}): {}",
                timed_out("the database")
            )));
        }
    }
    match tokio::time::timeout(READY_TIMEOUT, state.objects.ping()).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(ApiError::NotReady(format!("objects: {e}"))),
        Err(_) => {
            return Err(ApiError::NotReady(format!(
                "objects: {}",
                timed_out("the object storage")
            )));
        }
    }
    Ok(axum::Json(serde_json::json!({
        "status": "ready",
        "replica": state.replica,
        "store": store,
        "objects": state.objects.describe(),
    })))
}
