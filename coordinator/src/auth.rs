//! Bearer tokens and the two roles.
//!
//! The client token may submit and manage jobs and read frames; the worker
//! token may only lease, render and upload, so a machine that runs workers
//! cannot read or cancel anyone's jobs. For a local farm both are created
//! on first start in the data folder, readable by their owner only.
//!
//! A dashboard session ([`crate::session`]) stands for the client token:
//! a request without an `Authorization` header may carry the session
//! cookie instead, and then any change it asks for must carry the
//! session's CSRF token.

use std::io::Write;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::Path;

use axum::extract::FromRequestParts;
use axum::http::header::AUTHORIZATION;
use axum::http::request::Parts;

use crate::error::ApiError;
use crate::session;
use crate::state::AppState;

/// Who a request is from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Client,
    Worker,
}

/// The two tokens.
#[derive(Debug, Clone)]
pub struct Tokens {
    pub client: String,
    pub worker: String,
}

impl Tokens {
    /// The role `token` grants, comparing in constant time.
    pub fn role(&self, token: &str) -> Option<Role> {
        if same(token, &self.client) {
            Some(Role::Client)
        } else if same(token, &self.worker) {
            Some(Role::Worker)
        } else {
            None
        }
    }
}

/// Whether two secrets are equal, in time independent of where they differ.
pub fn same(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

/// Reads the token at `file`, creating it (mode 0600, 32 random bytes in
/// hex) if it does not exist.
pub fn load_or_create(file: &Path) -> std::io::Result<String> {
    match std::fs::read_to_string(file) {
        Ok(text) => {
            let token = text.trim().to_string();
            if token.is_empty() {
                return Err(std::io::Error::other(format!(
                    "token file {} is empty",
                    file.display()
                )));
            }
            Ok(token)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let mut bytes = [0u8; 32];
            getrandom::fill(&mut bytes).map_err(|e| std::io::Error::other(e.to_string()))?;
            let token: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
            let mut f = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(file)?;
            f.write_all(token.as_bytes())?;
            f.write_all(b"\n")?;
            f.sync_all()?;
            std::fs::set_permissions(file, std::fs::Permissions::from_mode(0o600))?;
            Ok(token)
        }
        Err(e) => Err(e),
    }
}

fn role_of_bearer(header: &axum::http::HeaderValue, state: &AppState) -> Result<Role, ApiError> {
    let token = header
        .to_str()
        .ok()
        .and_then(|h| h.strip_prefix("Bearer "))
        .ok_or(ApiError::Unauthorized(
            "the Authorization header must be `Bearer TOKEN`",
        ))?;
    state
        .tokens
        .role(token.trim())
        .ok_or(ApiError::Unauthorized("unknown token"))
}

/// The role of a request: its bearer token's, or the client's for a live
/// session cookie (checking the CSRF token of a change).
async fn role_of(parts: &Parts, state: &AppState) -> Result<Role, ApiError> {
    if let Some(header) = parts.headers.get(AUTHORIZATION) {
        return role_of_bearer(header, state);
    }
    let Some(cookie) = session::cookie_of(&parts.headers) else {
        return Err(ApiError::Unauthorized(
            "missing Authorization: Bearer token (or a dashboard session)",
        ));
    };
    let live = state
        .store
        .session(&session::id_of(cookie), crate::state::now())
        .await?
        .ok_or(ApiError::Unauthorized(
            "the dashboard session has expired or ended: sign in again",
        ))?;
    if !parts.method.is_safe() {
        let given = parts
            .headers
            .get(session::CSRF_HEADER)
            .and_then(|v| v.to_str().ok());
        if !session::csrf_matches(&live, given) {
            return Err(ApiError::Forbidden(
                "a change made with the dashboard session needs its X-Dusk-CSRF header",
            ));
        }
    }
    Ok(Role::Client)
}

/// A request with the client token.
#[derive(Debug)]
pub struct ClientAuth;

/// A request with the worker token.
#[derive(Debug)]
pub struct WorkerAuth;

/// A request with either token.
#[derive(Debug)]
pub struct AnyAuth;

impl FromRequestParts<AppState> for ClientAuth {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        match role_of(parts, state).await? {
            Role::Client => Ok(Self),
            Role::Worker => Err(ApiError::Forbidden(
                "this route needs the client token; the worker token cannot use it",
            )),
        }
    }
}

impl FromRequestParts<AppState> for WorkerAuth {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        match role_of(parts, state).await? {
            Role::Worker => Ok(Self),
            Role::Client => Err(ApiError::Forbidden(
                "this route is for workers and needs the worker token",
            )),
        }
    }
}

impl FromRequestParts<AppState> for AnyAuth {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        role_of(parts, state).await.map(|_| Self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_are_told_apart() {
        let t = Tokens {
            client: "c0ffee".into(),
            worker: "beef00".into(),
        };
        assert_eq!(t.role("c0ffee"), Some(Role::Client));
        assert_eq!(t.role("beef00"), Some(Role::Worker));
        assert_eq!(t.role("c0ffe"), None);
        assert_eq!(t.role(""), None);
    }

    #[test]
    fn tokens_are_created_private_and_then_reused() {
        let dir = std::env::temp_dir().join(format!("dusk-auth-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("client.token");
        let _ = std::fs::remove_file(&file);
        let first = load_or_create(&file).unwrap();
        assert_eq!(first.len(), 64);
        let mode = std::fs::metadata(&file).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        assert_eq!(load_or_create(&file).unwrap(), first);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
