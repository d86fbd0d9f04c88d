//! Dashboard sign-in sessions as the store keeps them. The cookie's value
//! never reaches the store: a session is found by the SHA-256 of it, so a
//! copy of the database does not sign anyone in. Sessions live in the
//! store so that every replica honours them and a sign-out is at once a
//! sign-out everywhere.

/// A session.
#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    /// SHA-256 of the cookie, in hex.
    pub id: String,
    /// The token a page must send in `X-Dusk-CSRF` with every change.
    pub csrf: String,
    pub created: f64,
    pub expires: f64,
    /// The SHA-256 of the person's own client token it was made with
    /// ([`super::credential`]; `None`: the shared client token): the
    /// session is theirs, and ends when that token is revoked.
    pub credential: Option<String>,
}
