//! Dashboard sessions: signing in with the client token sets a cookie
//! (`HttpOnly`, `SameSite=Strict`, `Secure` under TLS) whose SHA-256 finds
//! the session in the store, so any replica honours it and a sign-out
//! ends it everywhere. A change made with the cookie must also carry the
//! session's CSRF token in `X-Dusk-CSRF`, which only the page (which read
//! it from `POST /v1/session` or `GET /v1/session`) can send: a form or
//! link on another site cannot. Tokens never go in URLs; the bearer token
//! of scripts needs no CSRF token (no browser sends it by itself).
//!
//! A session made with a person's own client token keeps its hash: the
//! session acts under their name, and ends when the token is revoked
//! (checked at each use through [`crate::auth::Tokens`]'s cache, so within
//! [`crate::auth::NAMED_CACHE_SECONDS`], as for the token itself).

use axum::http::{HeaderMap, HeaderValue, header};
use sha2::{Digest, Sha256};

use crate::store::Session;

/// The cookie's name.
pub const COOKIE: &str = "dusk_session";

/// The header that carries the CSRF token.
pub const CSRF_HEADER: &str = "x-dusk-csrf";

/// How long a session lasts, seconds: a working day.
pub const SESSION_SECONDS: f64 = 12.0 * 3600.0;

/// A new session at `now`, made with the named client token whose hash is
/// `credential` (`None`: the shared one): the cookie's value and the
/// session to store.
pub fn start(now: f64, credential: Option<String>) -> (String, Session) {
    let cookie = random_hex::<32>();
    let session = Session {
        id: id_of(&cookie),
        csrf: random_hex::<16>(),
        created: now,
        expires: now + SESSION_SECONDS,
        credential,
    };
    (cookie, session)
}

/// The store's key of a session: the SHA-256 of its cookie, in hex.
pub fn id_of(cookie: &str) -> String {
    hex(&Sha256::digest(cookie.as_bytes()))
}

/// The session cookie a request carries, if any.
pub fn cookie_of(headers: &HeaderMap) -> Option<&str> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|pair| pair.trim().split_once('='))
        .find(|(name, _)| *name == COOKIE)
        .map(|(_, value)| value.trim())
        .filter(|value| !value.is_empty())
}

/// The `Set-Cookie` value that signs the browser in for `seconds`.
pub fn set_cookie(cookie: &str, seconds: f64, secure: bool) -> HeaderValue {
    let secure = if secure { "; Secure" } else { "" };
    let value = format!(
        "{COOKIE}={cookie}; Path=/; HttpOnly; SameSite=Strict; Max-Age={}{secure}",
        seconds.max(0.0) as u64
    );
    HeaderValue::from_str(&value).expect("a cookie of hex digits is a valid header")
}

/// The `Set-Cookie` value that signs the browser out.
pub fn clear_cookie(secure: bool) -> HeaderValue {
    set_cookie("", 0.0, secure)
}

/// Whether `given` is the session's CSRF token (constant time).
pub fn csrf_matches(session: &Session, given: Option<&str>) -> bool {
    given.is_some_and(|g| crate::auth::same(g, &session.csrf))
}

fn random_hex<const N: usize>() -> String {
    let mut bytes = [0u8; N];
    getrandom::fill(&mut bytes).expect("the system's random source");
    hex(&bytes)
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_session_is_stored_by_the_hash_of_its_cookie() {
        let (cookie, session) = start(100.0, None);
        assert_eq!(cookie.len(), 64);
        assert_eq!(session.id, id_of(&cookie));
        assert_ne!(session.id, cookie, "the store never holds the cookie");
        assert_eq!(session.expires, 100.0 + SESSION_SECONDS);
        let (other, _) = start(100.0, None);
        assert_ne!(cookie, other);
    }

    #[test]
    fn the_cookie_is_found_among_others() {
        let mut headers = HeaderMap::new();
        headers.insert(
            header::COOKIE,
            HeaderValue::from_static("theme=dark; dusk_session=abc123; x=y"),
        );
        assert_eq!(cookie_of(&headers), Some("abc123"));
        headers.insert(header::COOKIE, HeaderValue::from_static("dusk_session="));
        assert_eq!(cookie_of(&headers), None);
        headers.insert(
            header::COOKIE,
            HeaderValue::from_static("not_dusk_session=1"),
        );
        assert_eq!(cookie_of(&headers), None);
    }

    #[test]
    fn the_cookie_is_http_only_strict_and_secure_under_tls() {
        let plain = set_cookie("ab", 60.0, false);
        let plain = plain.to_str().unwrap();
        assert!(plain.contains("HttpOnly") && plain.contains("SameSite=Strict"));
        assert!(!plain.contains("Secure"));
        assert!(
            set_cookie("ab", 60.0, true)
                .to_str()
                .unwrap()
                .ends_with("; Secure")
        );
        assert!(clear_cookie(false).to_str().unwrap().contains("Max-Age=0"));
    }

    #[test]
    fn csrf_tokens_must_match_exactly() {
        let (_, s) = start(0.0, None);
        assert!(csrf_matches(&s, Some(&s.csrf.clone())));
        assert!(!csrf_matches(&s, Some("")));
        assert!(!csrf_matches(&s, None));
        assert!(!csrf_matches(&s, Some(&s.csrf[1..])));
    }
}
