//! Bearer tokens and the two roles.
//!
//! The client token may submit and manage jobs and read frames; the worker
//! token may only lease, render and upload, so a machine that runs workers
//! cannot read or cancel anyone's jobs. For a local farm both are created
//! on first start in the data folder, readable by their owner only.
//!
//! Beside the two shared tokens, named credentials live in the store
//! ([`crate::store::credential`]): a person's own client token and a
//! worker's own credential, each with the same role as its shared token
//! and a name (the submitter of a job; the only worker that may act under
//! its leases). Lookups are cached per replica for
//! [`NAMED_CACHE_SECONDS`], so a revocation takes effect within that.
//!
//! A dashboard session ([`crate::session`]) stands for the client token
//! it was made with (the shared one, or a person's own, under their name
//! and only while it is live): a request without an `Authorization`
//! header may carry the session cookie instead, and then any change it
//! asks for must carry the session's CSRF token.

use std::collections::HashMap;
use std::io::Write;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::extract::FromRequestParts;
use axum::http::header::AUTHORIZATION;
use axum::http::request::Parts;

use crate::error::ApiError;
use crate::session;
use crate::state::AppState;
use crate::store::credential::{self, Credential, CredentialKind};
use crate::store::{Store, StoreError};

/// Who a request is from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Client,
    Worker,
}

/// Who a request is from: its role, and the name of its credential when
/// it is a named one (`None`: a shared token, or a dashboard session).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Principal {
    pub role: Role,
    pub name: Option<String>,
}

/// How long a replica trusts a named credential's lookup (a revocation
/// reaches every replica within this).
pub const NAMED_CACHE_SECONDS: u64 = 5;

/// The most lookups cached (a flood of unknown tokens clears it, never
/// grows it past this).
const NAMED_CACHE_ENTRIES: usize = 4096;

/// The two shared tokens, and this replica's cache of named ones.
#[derive(Debug, Clone)]
pub struct Tokens {
    pub client: String,
    pub worker: String,
    named: Arc<Mutex<NamedCache>>,
}

/// Token hashes looked up lately: what each was, and when it was looked up.
type NamedCache = HashMap<String, (Option<Credential>, Instant)>;

impl Tokens {
    pub fn new(client: String, worker: String) -> Self {
        Self {
            client,
            worker,
            named: Arc::default(),
        }
    }

    /// The role a shared token grants, comparing in constant time.
    pub fn role(&self, token: &str) -> Option<Role> {
        if same(token, &self.client) {
            Some(Role::Client)
        } else if same(token, &self.worker) {
            Some(Role::Worker)
        } else {
            None
        }
    }

    /// Who `token` stands for: a shared token, else a live named
    /// credential in `store` (looked up by its hash, cached).
    pub async fn principal(
        &self,
        token: &str,
        store: &dyn Store,
    ) -> Result<Option<Principal>, StoreError> {
        if let Some(role) = self.role(token) {
            return Ok(Some(Principal { role, name: None }));
        }
        if token.is_empty() || token.len() > 256 {
            return Ok(None);
        }
        self.named(&credential::hash(token), store).await
    }

    /// Who the named credential with SHA-256 `hash` stands for, while it
    /// is live (looked up in `store`, cached): a token's, or a dashboard
    /// session's made with one.
    pub async fn named(
        &self,
        hash: &str,
        store: &dyn Store,
    ) -> Result<Option<Principal>, StoreError> {
        let found = match self.cached(hash) {
            Some(found) => found,
            None => {
                let found = store.credential(hash).await?;
                self.remember(hash.to_owned(), found.clone());
                found
            }
        };
        Ok(found.map(|c| Principal {
            role: match c.kind {
                CredentialKind::Client => Role::Client,
                CredentialKind::Worker => Role::Worker,
            },
            name: Some(c.name),
        }))
    }

    fn cached(&self, hash: &str) -> Option<Option<Credential>> {
        let named = self.named.lock().expect("the credential cache");
        let (found, at) = named.get(hash)?;
        (at.elapsed() < Duration::from_secs(NAMED_CACHE_SECONDS)).then(|| found.clone())
    }

    fn remember(&self, hash: String, found: Option<Credential>) {
        let mut named = self.named.lock().expect("the credential cache");
        if named.len() >= NAMED_CACHE_ENTRIES {
            named.clear();
        }
        named.insert(hash, (found, Instant::now()));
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
            let token = credential::new_token();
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

async fn principal_of_bearer(
    header: &axum::http::HeaderValue,
    state: &AppState,
) -> Result<Principal, ApiError> {
    let token = header
        .to_str()
        .ok()
        .and_then(|h| h.strip_prefix("Bearer "))
        .ok_or(ApiError::Unauthorized(
            "the Authorization header must be `Bearer TOKEN`",
        ))?;
    state
        .tokens
        .principal(token.trim(), &*state.store)
        .await?
        .ok_or(ApiError::Unauthorized("unknown or revoked token"))
}

/// Who a request is from: its bearer token's principal, or the client's
/// for a live session cookie (checking the CSRF token of a change).
async fn principal_of(parts: &Parts, state: &AppState) -> Result<Principal, ApiError> {
    if let Some(header) = parts.headers.get(AUTHORIZATION) {
        return principal_of_bearer(header, state).await;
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
    let who = session_principal(&live, state).await?;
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
    Ok(who)
}

/// Who a live dashboard session acts for: the client, under the name of
/// the person's own token it was made with, while that token is live.
pub async fn session_principal(
    live: &crate::store::Session,
    state: &AppState,
) -> Result<Principal, ApiError> {
    let Some(hash) = &live.credential else {
        return Ok(Principal {
            role: Role::Client,
            name: None,
        });
    };
    match state.tokens.named(hash, &*state.store).await? {
        Some(who) if who.role == Role::Client => Ok(who),
        _ => Err(ApiError::Unauthorized(
            "the token this dashboard session was made with was revoked: sign in again",
        )),
    }
}

/// A request with a client token: the shared one (or a dashboard
/// session), `None`; or a person's own, named.
#[derive(Debug)]
pub struct ClientAuth(pub Option<String>);

/// A request with a worker token: the shared one, `None` (refused under
/// `--require-worker-credentials`); or a worker's own credential, named.
#[derive(Debug)]
pub struct WorkerAuth(pub Option<String>);

/// A request with the shared worker token itself (registering a worker).
#[derive(Debug)]
pub struct SharedWorkerAuth;

/// A request with any token.
#[derive(Debug)]
pub struct AnyAuth;

impl FromRequestParts<AppState> for ClientAuth {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let who = principal_of(parts, state).await?;
        match who.role {
            Role::Client => Ok(Self(who.name)),
            Role::Worker => Err(ApiError::Forbidden(
                "this route needs the client token; the worker token cannot use it",
            )),
        }
    }
}

/// A worker principal, or the refusal of a client's.
async fn worker_of(parts: &Parts, state: &AppState) -> Result<Option<String>, ApiError> {
    let who = principal_of(parts, state).await?;
    match who.role {
        Role::Worker => Ok(who.name),
        Role::Client => Err(ApiError::Forbidden(
            "this route is for workers and needs the worker token",
        )),
    }
}

impl FromRequestParts<AppState> for WorkerAuth {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let name = worker_of(parts, state).await?;
        if name.is_none() && state.settings.require_worker_credentials {
            return Err(ApiError::Forbidden(
                "this coordinator requires workers' own credentials \
                 (--require-worker-credentials): register with POST /v1/workers/register",
            ));
        }
        Ok(Self(name))
    }
}

impl FromRequestParts<AppState> for SharedWorkerAuth {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        match worker_of(parts, state).await? {
            None => Ok(Self),
            Some(_) => Err(ApiError::Forbidden(
                "a worker registers with the shared worker token, not a credential of its own",
            )),
        }
    }
}

impl FromRequestParts<AppState> for AnyAuth {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        principal_of(parts, state).await.map(|_| Self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_are_told_apart() {
        let t = Tokens::new("c0ffee".into(), "beef00".into());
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
