//! Assets: meshes uploaded once, named and verified by their SHA-256, and
//! loaded with the renderer's own OBJ loader before they are stored, so a
//! malformed mesh is refused at `dusk submit` (which names the file) rather
//! than failing its job's tasks on every worker.

use axum::body::Body;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::IntoResponse;
use serde_json::json;

use super::body;
use crate::auth::{ClientAuth, WorkerAuth};
use crate::error::ApiError;
use crate::objects::{is_sha256, keys, sha256_hex};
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

pub async fn upload(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(name): Path<String>,
    headers: HeaderMap,
    raw: Body,
) -> Result<impl IntoResponse, ApiError> {
    checked(&name)?;
    let bytes = body::read(&headers, raw, state.settings.bodies.asset).await?;
    let hashed = bytes.clone();
    let actual = tokio::task::spawn_blocking(move || sha256_hex(&hashed))
        .await
        .map_err(|e| ApiError::internal("hashing an asset", e))?;
    if actual != name {
        return Err(ApiError::BadAsset(format!(
            "the upload hashes to {actual}, not to its name {name}"
        )));
    }
    let checked = bytes.clone();
    tokio::task::spawn_blocking(move || dusk_renderer::mesh::parse_obj(&checked).map(|_| ()))
        .await
        .map_err(|e| ApiError::internal("loading a mesh", e))?
        .map_err(|e| ApiError::BadAsset(format!("not a mesh the renderer can load: {e}")))?;
    let key = keys::asset(&name);
    let size = bytes.len();
    let status = if state.objects.exists(&key).await? {
        StatusCode::OK
    } else {
        state.objects.put(&key, bytes).await?;
        tracing::info!(sha256 = %name, bytes = size, "asset stored");
        StatusCode::CREATED
    };
    Ok((status, axum::Json(json!({"sha256": name, "bytes": size}))))
}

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
