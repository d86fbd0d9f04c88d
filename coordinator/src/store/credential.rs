//! Named credentials: client tokens given to people and worker
//! credentials given to machines (issue 18, item 7).
//!
//! The farm's two shared tokens (DATA/client.token, DATA/worker.token)
//! keep working as the default. Beside them:
//! - `dusk-coordinator token add NAME` makes a client token of its own for
//!   a person; their submissions carry NAME as `submitted_by`, and
//!   `token revoke NAME` shuts out that person alone.
//! - A worker registers (`POST /v1/workers/register`, with the shared
//!   worker token) and gets a credential of its own; its leases belong
//!   to it, and no other credential may act under them. Revoking it shuts
//!   out that worker alone, and a revoked name cannot register again
//!   (an operator issues it a new one with `token add --worker NAME`).
//!
//! Only a token's SHA-256 is stored, so a copy of the database holds no
//! usable token. Credentials live in the store, so every replica knows
//! them; each replica caches a lookup for a few seconds
//! ([`crate::auth`]), so a revocation takes effect within that.

/// Whose a credential is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CredentialKind {
    /// A person's client token.
    Client,
    /// A worker's own credential.
    Worker,
}

impl CredentialKind {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Client => "client",
            Self::Worker => "worker",
        }
    }

    pub fn of(column: &str) -> Self {
        if column == "worker" {
            Self::Worker
        } else {
            Self::Client
        }
    }
}

/// A live credential: whose it is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Credential {
    pub kind: CredentialKind,
    pub name: String,
}

/// A credential as `token list` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct CredentialRecord {
    pub kind: CredentialKind,
    pub name: String,
    pub created: f64,
    pub revoked: Option<f64>,
}

/// What adding a credential did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Added {
    Added,
    /// The name has a live credential of that kind: nothing changed.
    Live,
    /// The name's credential was revoked, and the caller asked for a name
    /// never issued (a worker registering): nothing changed.
    Revoked,
}

/// A new token: 32 random bytes in hex.
pub fn new_token() -> String {
    super::model::random_hex(32)
}

/// What the store keeps of `token`: its SHA-256.
pub fn hash(token: &str) -> String {
    crate::objects::sha256_hex(token.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_random_and_only_their_hash_is_kept() {
        let (a, b) = (new_token(), new_token());
        assert_eq!(a.len(), 64);
        assert_ne!(a, b);
        assert_eq!(hash(&a).len(), 64);
        assert_ne!(hash(&a), a);
        assert_eq!(hash(&a), hash(&a));
    }
}
