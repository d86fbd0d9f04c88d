//! The API's errors: one type, each variant a status code and a stable
//! `code` string, rendered as `{"error": {"code": …, "message": …}}`.

use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};

use crate::notify::allow::AllowError;
use crate::objects::ObjectError;
use crate::store::StoreError;

/// The `Retry-After` of a [`ApiError::Busy`] answer, seconds.
pub const BUSY_RETRY_SECONDS: u32 = 5;

/// An error answer of the API.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    #[error("{0}")]
    BadRequest(String),
    #[error("scene: {0}")]
    BadScene(String),
    #[error("{0}")]
    BadFrames(String),
    #[error("{0}")]
    BadAsset(String),
    #[error("{0}")]
    BadTile(String),
    #[error("{0}")]
    Unauthorized(&'static str),
    #[error("{0}")]
    Forbidden(&'static str),
    #[error("{0}")]
    NotFound(String),
    /// A worker request under a lease it does not hold (wrong secret, or
    /// a failure naming another worker).
    #[error("{0}")]
    NotLeaseHolder(String),
    #[error("{0}")]
    MethodNotAllowed(String),
    #[error("{0}")]
    StaleLease(String),
    #[error("{0}")]
    Conflict(String),
    #[error("{0}")]
    TooLarge(String),
    #[error("{0}")]
    Internal(String),
    /// A dependency (the database, the object storage) cannot be reached:
    /// worth retrying, perhaps on another replica.
    #[error("{0}")]
    Unavailable(String),
    /// This replica is holding as many requests of the kind as it may (a
    /// cap): ask again after [`BUSY_RETRY_SECONDS`], or ask another.
    #[error("{0}")]
    Busy(String),
    /// `/v1/ready`: a dependency is down.
    #[error("not ready: {0}")]
    NotReady(String),
}

impl ApiError {
    pub fn status(&self) -> StatusCode {
        match self {
            Self::BadRequest(_)
            | Self::BadScene(_)
            | Self::BadFrames(_)
            | Self::BadAsset(_)
            | Self::BadTile(_) => StatusCode::BAD_REQUEST,
            Self::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            Self::Forbidden(_) | Self::NotLeaseHolder(_) => StatusCode::FORBIDDEN,
            Self::NotFound(_) => StatusCode::NOT_FOUND,
            Self::MethodNotAllowed(_) => StatusCode::METHOD_NOT_ALLOWED,
            Self::StaleLease(_) | Self::Conflict(_) => StatusCode::CONFLICT,
            Self::TooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            Self::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
            Self::Unavailable(_) | Self::NotReady(_) | Self::Busy(_) => {
                StatusCode::SERVICE_UNAVAILABLE
            }
        }
    }

    pub fn code(&self) -> &'static str {
        match self {
            Self::BadRequest(_) => "bad_request",
            Self::BadScene(_) => "bad_scene",
            Self::BadFrames(_) => "bad_frames",
            Self::BadAsset(_) => "bad_asset",
            Self::BadTile(_) => "bad_tile",
            Self::Unauthorized(_) => "unauthorized",
            Self::Forbidden(_) => "forbidden",
            Self::NotLeaseHolder(_) => "not_lease_holder",
            Self::NotFound(_) => "not_found",
            Self::MethodNotAllowed(_) => "method_not_allowed",
            Self::StaleLease(_) => "stale_lease",
            Self::Conflict(_) => "conflict",
            Self::TooLarge(_) => "too_large",
            Self::Internal(_) => "internal",
            Self::Unavailable(_) => "unavailable",
            Self::NotReady(_) => "not_ready",
            Self::Busy(_) => "busy",
        }
    }

    /// A disk or other fault of the coordinator itself.
    pub fn internal(what: &str, e: impl std::fmt::Display) -> Self {
        Self::Internal(format!("{what}: {e}"))
    }
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::Stale { .. } => Self::StaleLease(e.to_string()),
            StoreError::NoSuchJob(_)
            | StoreError::NoSuchTask(_)
            | StoreError::NoSuchWorker(_)
            | StoreError::NoSuchFrame { .. } => Self::NotFound(e.to_string()),
            StoreError::EmptyJob(_) => Self::BadFrames(e.to_string()),
            StoreError::WrongState { .. } => Self::Conflict(e.to_string()),
            StoreError::Unavailable { .. } => Self::Unavailable(e.to_string()),
            StoreError::Database { .. } | StoreError::Schema(_) => Self::Internal(e.to_string()),
        }
    }
}

impl From<AllowError> for ApiError {
    fn from(e: AllowError) -> Self {
        Self::BadRequest(e.to_string())
    }
}

impl From<ObjectError> for ApiError {
    fn from(e: ObjectError) -> Self {
        match e {
            ObjectError::Unavailable { .. } => Self::Unavailable(format!("objects: {e}")),
            ObjectError::Config(_) => Self::Internal(format!("objects: {e}")),
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status();
        if let Self::Busy(_) = self {
            // Expected under load, and logged where the cap is kept.
            let body = serde_json::json!({
                "error": { "code": self.code(), "message": self.to_string() }
            });
            let retry = [(
                axum::http::header::RETRY_AFTER,
                BUSY_RETRY_SECONDS.to_string(),
            )];
            return (status, retry, Json(body)).into_response();
        }
        if status.is_server_error() {
            tracing::error!(code = self.code(), "{self}");
        } else {
            tracing::debug!(code = self.code(), "{self}");
        }
        let body = serde_json::json!({
            "error": { "code": self.code(), "message": self.to_string() }
        });
        (status, Json(body)).into_response()
    }
}
