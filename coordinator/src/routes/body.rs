//! Reading request bodies and path parameters with the API's own errors
//! (axum's extractors answer in plain text).

use axum::body::{Body, Bytes};
use axum::http::HeaderMap;
use axum::http::header::CONTENT_LENGTH;
use serde::de::DeserializeOwned;

use crate::error::ApiError;

/// The body, refusing one over `limit` bytes.
pub async fn read(headers: &HeaderMap, body: Body, limit: usize) -> Result<Bytes, ApiError> {
    let too_large =
        || ApiError::TooLarge(format!("the request body is over the {limit}-byte limit"));
    check_declared_length(headers, limit)?;
    axum::body::to_bytes(body, limit)
        .await
        .map_err(|e| body_error(&e, too_large))
}

/// `413 too_large` at once when the body's declared length is over
/// `limit`, before a byte of it is read.
pub fn check_declared_length(headers: &HeaderMap, limit: usize) -> Result<(), ApiError> {
    let declared = headers
        .get(CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(ApiError::TooLarge(format!(
            "the request body is over the {limit}-byte limit"
        )));
    }
    Ok(())
}

/// 413 when the body ran past the limit; 400 when it could not be read
/// whole (the client hung up or sent less than it declared): that is not
/// the client's tile or job being too large, and a worker must not take it
/// for the farm's final word on its upload.
fn body_error(e: &axum::Error, too_large: impl FnOnce() -> ApiError) -> ApiError {
    let over_limit =
        std::error::Error::source(e).is_some_and(|s| s.is::<http_body_util::LengthLimitError>());
    if over_limit {
        too_large()
    } else {
        ApiError::BadRequest(format!("the request body could not be read whole: {e}"))
    }
}

/// The body as JSON of type `T`, errors naming the field at fault.
pub async fn json<T: DeserializeOwned>(
    headers: &HeaderMap,
    body: Body,
    limit: usize,
) -> Result<T, ApiError> {
    let bytes = read(headers, body, limit).await?;
    parse(&bytes)
}

/// `bytes` as one JSON value of type `T`, and nothing after it but
/// whitespace.
pub fn parse<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if path == "." || path.is_empty() {
            ApiError::BadRequest(format!("body: {inner}"))
        } else {
            ApiError::BadRequest(format!("body: {path}: {inner}"))
        }
    })?;
    de.end()
        .map_err(|e| ApiError::BadRequest(format!("body: after the JSON value: {e}")))?;
    Ok(value)
}

/// A numeric path parameter.
pub fn id<T: std::str::FromStr>(what: &str, raw: &str) -> Result<T, ApiError> {
    raw.parse()
        .map_err(|_| ApiError::NotFound(format!("no {what} {raw:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_but_whitespace_may_follow_the_json() {
        assert_eq!(parse::<Vec<u8>>(b" [1, 2]\n\t").unwrap(), vec![1, 2]);
        for trailing in [&b"[1] x"[..], b"[1][2]", b"{\"a\": 1}}"] {
            let e = parse::<serde_json::Value>(trailing).unwrap_err();
            assert_eq!(e.code(), "bad_request");
            assert!(e.to_string().contains("after the JSON value"), "{e}");
        }
    }

    #[tokio::test]
    async fn a_body_over_the_limit_is_too_large_and_a_cut_one_is_bad() {
        let headers = HeaderMap::new();
        let e = read(&headers, Body::from(vec![0u8; 10]), 4)
            .await
            .unwrap_err();
        assert_eq!(e.code(), "too_large");
        let cut = futures_util::stream::iter([
            Ok::<_, std::io::Error>(Bytes::from_static(b"abc")),
            Err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "peer hung up",
            )),
        ]);
        let e = read(&headers, Body::from_stream(cut), 100)
            .await
            .unwrap_err();
        assert_eq!(e.code(), "bad_request", "{e}");
        assert!(e.to_string().contains("could not be read whole"), "{e}");
    }
}
