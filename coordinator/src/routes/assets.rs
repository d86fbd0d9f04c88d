//! Assets: meshes uploaded once, named and verified by their SHA-256, and
//! loaded with the renderer's own OBJ loader before they are stored, so a
//! malformed mesh is refused at `dusk submit` (which names the file) rather
//! than failing its job's tasks on every worker.

use std::time::Duration;

use axum::body::Body;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::IntoResponse;
use serde_json::json;

use super::body;
use crate::auth::{ClientAuth, WorkerAuth};
use crate::error::ApiError;
use crate::objects::{is_sha256, keys};
use crate::spool::Spooled;
use crate::state::AppState;

fn checked(name: &str) -> Result<&str, ApiError> {
    if is_sha256(name) {
        Ok(name)
    } else {
        Err(ApiError::BadAsset(format!(
            "asset name {name:?} is not a SHA-256 (64 lowercase hex digits)"
        )))
    }
}

/// Asset uploads a replica takes in at once; more wait their turn.
pub const MAX_ASSET_UPLOADS: usize = 2;
/// How long an upload waits for its turn before `503 busy`.
const TURN_WAIT: Duration = Duration::from_secs(30);

/// `PUT /v1/assets/{sha256}`: the body is spooled to disk while it is
/// hashed, then read back through the renderer's OBJ loader, then moved
/// (or, to S3, uploaded in parts) to the objects: memory follows the
/// mesh's triangles, never the body, and at most [`MAX_ASSET_UPLOADS`]
/// are taken in at once.
#[utoipa::path(
    put,
    path = "/v1/assets/{sha256}",
    tag = "assets",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("sha256" = String, Path, pattern = "^[0-9a-f]{64}$", example = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855", description = "The SHA-256 of the asset's bytes, 64 lowercase hex digits")),
    request_body(description = "The mesh file's bytes (OBJ)", content(("application/octet-stream"))),
    responses(
        (status = 201, description = "Stored", body = crate::routes::openapi::schemas::AssetStored),
        (status = 200, description = "It was already there", body = crate::routes::openapi::schemas::AssetStored),
        (status = 400, description = "Not its hash, or not a mesh the renderer can load (`bad_asset`)", body = crate::routes::openapi::schemas::Error),
        (status = 413, description = "Over the asset limit", body = crate::routes::openapi::schemas::Error),
        (status = 503, description = "Waited 30 s for a turn (`busy`), or the objects are down", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn upload(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(name): Path<String>,
    headers: HeaderMap,
    raw: Body,
) -> Result<impl IntoResponse, ApiError> {
    checked(&name)?;
    let limit = state.settings.bodies.asset;
    body::check_declared_length(&headers, limit)?;
    let _turn = tokio::time::timeout(TURN_WAIT, state.asset_uploads.acquire())
        .await
        .map_err(|_| {
            ApiError::Busy(format!(
                "{MAX_ASSET_UPLOADS} asset uploads are being taken in here and this one \
                 waited {} s for its turn",
                TURN_WAIT.as_secs()
            ))
        })?
        .map_err(|e| ApiError::internal("asset uploads", e))?;
    let spooled = Spooled::receive(&state.data, raw, limit).await?;
    if spooled.sha256 != name {
        return Err(ApiError::BadAsset(format!(
            "the upload hashes to {}, not to its name {name}",
            spooled.sha256
        )));
    }
    let file = spooled.path().to_path_buf();
    tokio::task::spawn_blocking(move || {
        let mut reader = std::io::BufReader::new(std::fs::File::open(file)?);
        Ok::<_, std::io::Error>(dusk_renderer::mesh::read_obj(&mut reader).map(|_| ()))
    })
    .await
    .map_err(|e| ApiError::internal("loading a mesh", e))?
    .map_err(|e| ApiError::internal("reading the spooled asset", e))?
    .map_err(|e| ApiError::BadAsset(format!("not a mesh the renderer can load: {e}")))?;
    let key = keys::asset(&name);
    let size = spooled.bytes;
    let status = if state.objects.exists(&key).await? {
        StatusCode::OK
    } else {
        state.objects.put_file(&key, &spooled.into_path()).await?;
        tracing::info!(sha256 = %name, bytes = size, "asset stored");
        StatusCode::CREATED
    };
    Ok((status, axum::Json(json!({"sha256": name, "bytes": size}))))
}

#[utoipa::path(
    head,
    path = "/v1/assets/{sha256}",
    tag = "assets",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("sha256" = String, Path, pattern = "^[0-9a-f]{64}$", example = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855", description = "The SHA-256 of the asset's bytes, 64 lowercase hex digits")),
    responses(
        (status = 200, description = "The coordinator has it"),
        (status = 404, description = "It has not"),
        (status = 400, description = "Not a SHA-256 (`bad_asset`)"),
    ),
)]
pub async fn check(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<StatusCode, ApiError> {
    checked(&name)?;
    Ok(if state.objects.exists(&keys::asset(&name)).await? {
        StatusCode::OK
    } else {
        StatusCode::NOT_FOUND
    })
}

#[utoipa::path(
    get,
    path = "/v1/assets/{sha256}",
    tags = ["assets", "worker protocol"],
    security(("worker_token" = [])),
    params(("sha256" = String, Path, pattern = "^[0-9a-f]{64}$", example = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855", description = "The SHA-256 of the asset's bytes, 64 lowercase hex digits")),
    responses(
        (status = 200, description = "The bytes", content(("application/octet-stream"))),
        (status = 400, description = "Not a SHA-256 (`bad_asset`)", body = crate::routes::openapi::schemas::Error),
        (status = 404, description = "No such asset", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn download(
    _: WorkerAuth,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<impl IntoResponse, ApiError> {
    checked(&name)?;
    let bytes = state
        .objects
        .get(&keys::asset(&name))
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no asset {name}")))?;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes))
}
