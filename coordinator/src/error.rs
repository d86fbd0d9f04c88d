//! The API's errors: one type, each variant a status code and a stable
//! `code` string, rendered as `{"error": {"code": …, "message": …}}`.

use axum::Json;
use axum::http::header::CONTENT_TYPE;
use axum::http::{HeaderMap, StatusCode};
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
    /// A worker's own credential used under another worker's name.
    #[error("{0}")]
    WrongWorker(String),
    /// A worker registering under a name whose credential was revoked.
    #[error("{0}")]
    Revoked(String),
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
    /// A write met a full disk (the database's, the data folder's): the
    /// change was not made; ask again once there is room.
    #[error("{0}")]
    InsufficientStorage(String),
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
            Self::Forbidden(_)
            | Self::NotLeaseHolder(_)
            | Self::WrongWorker(_)
            | Self::Revoked(_) => StatusCode::FORBIDDEN,
            Self::NotFound(_) => StatusCode::NOT_FOUND,
            Self::MethodNotAllowed(_) => StatusCode::METHOD_NOT_ALLOWED,
            Self::StaleLease(_) | Self::Conflict(_) => StatusCode::CONFLICT,
            Self::TooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            Self::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
            Self::Unavailable(_) | Self::NotReady(_) | Self::Busy(_) => {
                StatusCode::SERVICE_UNAVAILABLE
            }
            Self::InsufficientStorage(_) => StatusCode::INSUFFICIENT_STORAGE,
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
            Self::WrongWorker(_) => "wrong_worker",
            Self::Revoked(_) => "revoked",
            Self::NotFound(_) => "not_found",
            Self::MethodNotAllowed(_) => "method_not_allowed",
            Self::StaleLease(_) => "stale_lease",
            Self::Conflict(_) => "conflict",
            Self::TooLarge(_) => "too_large",
            Self::Internal(_) => "internal",
            Self::Unavailable(_) => "unavailable",
            Self::NotReady(_) => "not_ready",
            Self::Busy(_) => "busy",
            Self::InsufficientStorage(_) => "insufficient_storage",
        }
    }

    /// A disk or other fault of the coordinator itself.
    pub fn internal(what: &str, e: impl std::fmt::Display) -> Self {
        Self::Internal(format!("{what}: {e}"))
    }

    /// An I/O error of the coordinator's own disk: `507` when the disk is
    /// full (it passes), else a fault.
    pub fn io(what: &str, e: &std::io::Error) -> Self {
        if crate::disk::is_full(e) {
            Self::InsufficientStorage(format!("{what}: the disk is full: {e}"))
        } else {
            Self::internal(what, e)
        }
    }
}

/// The longest plain-text rejection carried over into a JSON error.
const REJECTION_BYTES: usize = 4096;

/// Every answer passes through here (the router's outermost layer), so
/// that every error is the API's JSON body (API.md, "Errors"): axum's own
/// extractors reject in plain text, e.g. a path parameter that is not
/// UTF-8 once percent-decoded (`GET /v1/jobs/%FF`, found by `fuzz/`'s
/// `query_and_path` target). Such an answer keeps its status and its
/// text, as the message of the code its status has.
pub async fn json_errors(response: Response) -> Response {
    let status = response.status();
    if !(status.is_client_error() || status.is_server_error()) || is_json(response.headers()) {
        return response;
    }
    let text = axum::body::to_bytes(response.into_body(), REJECTION_BYTES)
        .await
        .map(|bytes| String::from_utf8_lossy(&bytes).trim().to_string())
        .unwrap_or_default();
    let message = if text.is_empty() {
        status.canonical_reason().unwrap_or("error").to_string()
    } else {
        text
    };
    let mut answer = ApiError::of_status(status, message).into_response();
    *answer.status_mut() = status;
    answer
}

fn is_json(headers: &HeaderMap) -> bool {
    headers
        .get(CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(b"application/json"))
}

impl ApiError {
    /// The error whose code goes with `status`, saying `message`.
    fn of_status(status: StatusCode, message: String) -> Self {
        match status {
            StatusCode::NOT_FOUND => Self::NotFound(message),
            StatusCode::METHOD_NOT_ALLOWED => Self::MethodNotAllowed(message),
            StatusCode::PAYLOAD_TOO_LARGE => Self::TooLarge(message),
            StatusCode::CONFLICT => Self::Conflict(message),
            StatusCode::INSUFFICIENT_STORAGE => Self::InsufficientStorage(message),
            s if s.is_server_error() => Self::Internal(message),
            _ => Self::BadRequest(message),
        }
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
            StoreError::Full { .. } => Self::InsufficientStorage(e.to_string()),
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
            ObjectError::Full { .. } => Self::InsufficientStorage(format!("objects: {e}")),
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
        if let Self::InsufficientStorage(_) = self {
            // A condition that passes, met by every write until it does.
            tracing::warn!(code = self.code(), "{self}");
        } else if status.is_server_error() {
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

#[cfg(test)]
mod tests {
    use super::*;

    async fn body(response: Response) -> serde_json::Value {
        let bytes = axum::body::to_bytes(response.into_body(), 1 << 20)
            .await
            .unwrap();
        serde_json::from_slice(&bytes).unwrap()
    }

    #[tokio::test]
    async fn a_plain_text_rejection_becomes_the_apis_json_error() {
        let rejection = (
            StatusCode::BAD_REQUEST,
            "Invalid URL: Invalid UTF-8 in `id`",
        )
            .into_response();
        let answer = json_errors(rejection).await;
        assert_eq!(answer.status(), StatusCode::BAD_REQUEST);
        let error = &body(answer).await["error"];
        assert_eq!(error["code"], "bad_request");
        assert_eq!(error["message"], "Invalid URL: Invalid UTF-8 in `id`");
        let unsupported = json_errors(StatusCode::UNSUPPORTED_MEDIA_TYPE.into_response()).await;
        assert_eq!(unsupported.status(), StatusCode::UNSUPPORTED_MEDIA_TYPE);
        assert_eq!(
            body(unsupported).await["error"]["message"],
            "Unsupported Media Type"
        );
    }

    #[tokio::test]
    async fn a_full_disk_is_a_named_507_not_a_fault() {
        let full = std::io::Error::from_raw_os_error(28);
        let e = ApiError::io("writing a spool file", &full);
        assert_eq!(e.status(), StatusCode::INSUFFICIENT_STORAGE);
        let answer = e.into_response();
        assert_eq!(answer.status(), StatusCode::INSUFFICIENT_STORAGE);
        let error = &body(answer).await["error"];
        assert_eq!(error["code"], "insufficient_storage");
        assert!(
            error["message"]
                .as_str()
                .unwrap()
                .starts_with("writing a spool file: the disk is full"),
            "{error}"
        );
        let other = ApiError::io(
            "writing a spool file",
            &std::io::Error::from_raw_os_error(5),
        );
        assert_eq!(other.code(), "internal");
        let store = StoreError::Full {
            store: "sqlite",
            message: "database or disk is full".into(),
        };
        assert_eq!(ApiError::from(store).code(), "insufficient_storage");
    }

    #[tokio::test]
    async fn answers_and_json_errors_pass_unchanged() {
        let ok = json_errors((StatusCode::OK, "frame bytes").into_response()).await;
        assert_eq!(ok.status(), StatusCode::OK);
        let bytes = axum::body::to_bytes(ok.into_body(), 64).await.unwrap();
        assert_eq!(&bytes[..], b"frame bytes");
        let ours = json_errors(ApiError::StaleLease("epoch 3".into()).into_response()).await;
        assert_eq!(ours.status(), StatusCode::CONFLICT);
        assert_eq!(body(ours).await["error"]["code"], "stale_lease");
    }
}
