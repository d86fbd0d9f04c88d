//! Assets: meshes uploaded once, named and verified by their SHA-256.

use axum::body::{Body, Bytes};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::IntoResponse;
use serde_json::json;

use super::body;
use crate::auth::{ClientAuth, WorkerAuth};
use crate::error::ApiError;
use crate::state::AppState;
use crate::storage::{is_sha256, sha256_hex, write_atomic};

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
    state
        .blocking(move |s| {
            let actual = sha256_hex(&bytes);
            if actual != name {
                return Err(ApiError::BadAsset(format!(
                    "the upload hashes to {actual}, not to its name {name}"
                )));
            }
            let file = s.data.asset(&name);
            let status = if file.is_file() {
                StatusCode::OK
            } else {
                write_atomic(&file, &bytes)
                    .map_err(|e| ApiError::internal("storing an asset", e))?;
                tracing::info!(sha256 = %name, bytes = bytes.len(), "asset stored");
                StatusCode::CREATED
            };
            Ok((
                status,
                axum::Json(json!({"sha256": name, "bytes": bytes.len()})),
            ))
        })
        .await
}

pub async fn check(
    _: ClientAuth,
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<StatusCode, ApiError> {
    checked(&name)?;
    Ok(if state.data.asset(&name).is_file() {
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
        .blocking(move |s| {
            std::fs::read(s.data.asset(&name))
                .map_err(|_| ApiError::NotFound(format!("no asset {name}")))
        })
        .await?;
    Ok((
        [(header::CONTENT_TYPE, "application/octet-stream")],
        Bytes::from(bytes),
    ))
}
