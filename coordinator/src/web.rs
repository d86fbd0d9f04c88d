//! The dashboard's files: embedded in the binary at build time
//! (`build.rs`), so a farm needs no other server, or read from a folder at
//! each request (`--web-dir`, for working on the page without rebuilds).
//!
//! `index.html` answers `/` and every path that is not the API's, so the
//! page's own routes (`/jobs/12`) load it too; it is never cached. The
//! other files are served under `/assets/<hash>/`, the hash of every file
//! the binary holds, and cached for good: a new build has a new hash.
//! `{{ASSETS}}` in `index.html` becomes that folder.

use std::path::{Component, Path, PathBuf};

use axum::body::Body;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};

use crate::error::ApiError;

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/web_files.rs"));
}

/// The folder name assets are served under from a `--web-dir`.
const DEV_HASH: &str = "dev";

/// What the page may load: its own files and the API, nothing inline,
/// nothing from elsewhere, never framed.
const POLICY: &str = "default-src 'self'; img-src 'self' data: blob:; style-src 'self'; \
     script-src 'self'; connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; \
     form-action 'self'; object-src 'none'";

/// Where the dashboard's files come from.
#[derive(Debug, Clone, Default)]
pub struct WebFiles {
    dir: Option<PathBuf>,
}

impl WebFiles {
    /// The embedded files, or those of `dir` when given.
    pub fn new(dir: Option<PathBuf>) -> Self {
        Self { dir }
    }

    /// The hash assets are served under.
    pub fn hash(&self) -> &'static str {
        if self.dir.is_some() {
            DEV_HASH
        } else {
            embedded::HASH
        }
    }

    fn read(&self, name: &str) -> Option<Vec<u8>> {
        match &self.dir {
            Some(dir) => std::fs::read(dir.join(safe_relative(name)?)).ok(),
            None => embedded::FILES
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, bytes)| bytes.to_vec()),
        }
    }

    /// The page, for `/` and the page's own routes.
    pub fn index(&self) -> Response {
        let Some(bytes) = self.read("index.html") else {
            return ApiError::NotFound("this coordinator has no dashboard files".into())
                .into_response();
        };
        let page = String::from_utf8_lossy(&bytes)
            .replace("{{ASSETS}}", &format!("/assets/{}", self.hash()));
        let mut response = (
            [
                (header::CONTENT_TYPE, "text/html; charset=utf-8"),
                (header::CACHE_CONTROL, "no-cache"),
            ],
            page,
        )
            .into_response();
        protect(&mut response);
        response
    }

    /// A file under `/assets/<hash>/`.
    pub fn asset(&self, hash: &str, name: &str) -> Response {
        if hash != self.hash() {
            return ApiError::NotFound(format!(
                "no assets {hash}: this coordinator serves /assets/{}/ (reload the page)",
                self.hash()
            ))
            .into_response();
        }
        let Some(bytes) = self.read(name) else {
            return ApiError::NotFound(format!("no dashboard file {name:?}")).into_response();
        };
        let cache = if self.dir.is_some() {
            "no-cache"
        } else {
            "public, max-age=31536000, immutable"
        };
        let mut response = Response::new(Body::from(bytes));
        let headers = response.headers_mut();
        headers.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static(content_type(name)),
        );
        headers.insert(header::CACHE_CONTROL, HeaderValue::from_static(cache));
        protect(&mut response);
        response
    }
}

/// Headers every dashboard answer carries.
fn protect(response: &mut Response) {
    let headers = response.headers_mut();
    headers.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(POLICY),
    );
    headers.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    headers.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    headers.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
}

/// `name` as a path inside the folder: plain components only.
fn safe_relative(name: &str) -> Option<&Path> {
    let path = Path::new(name);
    path.components()
        .all(|c| matches!(c, Component::Normal(_)))
        .then_some(path)
}

fn content_type(name: &str) -> &'static str {
    match name.rsplit_once('.').map(|(_, ext)| ext) {
        Some("html") => "text/html; charset=utf-8",
        Some("js" | "mjs") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("svg") => "image/svg+xml",
        Some("png") => "image/png",
        Some("json") => "application/json",
        Some("woff2") => "font/woff2",
        Some("ico") => "image/x-icon",
        _ => "application/octet-stream",
    }
}

/// Whether `path` belongs to the API (whose unknown paths stay JSON 404s)
/// rather than to the page.
pub fn is_api_path(path: &str) -> bool {
    path == "/v1" || path.starts_with("/v1/") || path == "/metrics" || path.starts_with("/assets/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_files_include_the_page_and_a_stable_hash() {
        assert!(embedded::FILES.iter().any(|(n, _)| *n == "index.html"));
        assert_eq!(embedded::HASH.len(), 16);
        assert!(embedded::HASH.bytes().all(|b| b.is_ascii_hexdigit()));
    }

    #[test]
    fn paths_outside_the_folder_are_refused() {
        for bad in ["../secret", "/etc/passwd", "a/../../b", "./x", ""] {
            assert!(
                safe_relative(bad).is_none() || bad.is_empty(),
                "{bad} must not be served"
            );
        }
        assert!(safe_relative("js/app.js").is_some());
    }

    #[test]
    fn api_paths_are_told_from_page_routes() {
        for api in [
            "/v1",
            "/v1/jobs",
            "/v1/nope",
            "/metrics",
            "/assets/x/app.js",
        ] {
            assert!(is_api_path(api), "{api}");
        }
        for page in ["/", "/jobs", "/jobs/12", "/workers", "/v1jobs"] {
            assert!(!is_api_path(page), "{page}");
        }
    }
}
