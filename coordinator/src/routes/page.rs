//! The pagination convention of every list answer (API.md, "Lists"):
//! `?limit=N&after=CURSOR`, answered with the page's items under the
//! resource's name and `"next"`, the cursor of the page after it, or null
//! on the last page.
//!
//! Pages are keyset pages, not offsets: a cursor names the last item of
//! its page (its key), so items added or removed meanwhile never shift a
//! later page, and every replica answers the same cursor the same way
//! (the cursor holds all the state). Cursors are opaque to clients (hex of
//! the key's bytes): they must pass them back as they got them.

use std::collections::HashMap;

use serde::Deserialize;

use crate::error::ApiError;

/// The page length when `limit` is not given.
pub const DEFAULT_LIMIT: usize = 100;
/// The longest page.
pub const MAX_LIMIT: usize = 1000;

/// The query of a list request.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Query {
    limit: Option<usize>,
    after: Option<String>,
}

/// A page asked for: its length and the key it starts after.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PageRequest {
    pub limit: usize,
    pub after: Option<String>,
}

impl PageRequest {
    /// Reads `limit` and `after` from a raw query string.
    pub fn parse(query: Option<&str>) -> Result<Self, ApiError> {
        let query: Query = serde_urlencoded::from_str(query.unwrap_or(""))
            .map_err(|e| ApiError::BadRequest(format!("query: {e}")))?;
        let limit = query.limit.unwrap_or(DEFAULT_LIMIT);
        if !(1..=MAX_LIMIT).contains(&limit) {
            return Err(ApiError::BadRequest(format!(
                "limit: must be between 1 and {MAX_LIMIT}"
            )));
        }
        let after = match query.after.as_deref() {
            None | Some("") => None,
            Some(cursor) => Some(decode(cursor).ok_or_else(|| {
                ApiError::BadRequest(format!(
                    "after: {cursor:?} is not a cursor this farm gave (pass back a `next` as it came)"
                ))
            })?),
        };
        Ok(Self { limit, after })
    }

    /// The first page of `limit` items.
    pub fn first(limit: usize) -> Self {
        Self { limit, after: None }
    }

    /// Like [`Self::parse`], also taking the list's own parameters
    /// `names` (its filters) out of the query, each at most once.
    pub fn parse_with(
        query: Option<&str>,
        names: &[&str],
    ) -> Result<(Self, HashMap<String, String>), ApiError> {
        let pairs: Vec<(String, String)> = serde_urlencoded::from_str(query.unwrap_or(""))
            .map_err(|e| ApiError::BadRequest(format!("query: {e}")))?;
        let mut own = HashMap::new();
        let mut rest = Vec::new();
        for (key, value) in pairs {
            if names.contains(&key.as_str()) {
                if own.insert(key.clone(), value).is_some() {
                    return Err(ApiError::BadRequest(format!("{key}: given twice")));
                }
            } else {
                rest.push((key, value));
            }
        }
        let rest = serde_urlencoded::to_string(&rest)
            .map_err(|e| ApiError::BadRequest(format!("query: {e}")))?;
        Ok((Self::parse(Some(&rest))?, own))
    }

    /// Splits the `limit + 1` items a store was asked for into the page
    /// and the cursor of the next one (`None` on the last page).
    pub fn finish<T>(
        &self,
        mut items: Vec<T>,
        key: impl Fn(&T) -> String,
    ) -> (Vec<T>, Option<String>) {
        if items.len() <= self.limit {
            return (items, None);
        }
        items.truncate(self.limit);
        let next = items.last().map(|last| encode(&key(last)));
        (items, next)
    }

    /// The key `after` names as a job id (job lists are keyed by id,
    /// newest first).
    pub fn after_id(&self) -> Result<Option<i64>, ApiError> {
        self.after
            .as_deref()
            .map(|key| {
                key.parse::<i64>().map_err(|_| {
                    ApiError::BadRequest(
                        "after: not a cursor of this list (pass back a `next` as it came)".into(),
                    )
                })
            })
            .transpose()
    }
}

/// A cursor for the key `key`.
pub fn encode(key: &str) -> String {
    key.bytes().map(|b| format!("{b:02x}")).collect()
}

/// The key a cursor names, if it is one.
fn decode(cursor: &str) -> Option<String> {
    if !cursor.len().is_multiple_of(2) || !cursor.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    let bytes = (0..cursor.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(cursor.get(i..i + 2)?, 16).ok())
        .collect::<Option<Vec<u8>>>()?;
    String::from_utf8(bytes).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cursor_names_its_key() {
        for key in ["w", "host-1234", "ünï cödé \"quoted\""] {
            assert_eq!(decode(&encode(key)).as_deref(), Some(key));
        }
        assert_eq!(decode("zz"), None);
        assert_eq!(decode("abc"), None);
        assert_eq!(decode("+f"), None);
        assert_eq!(decode("ff"), None, "not UTF-8");
    }

    #[test]
    fn limits_and_cursors_are_checked() {
        let page = PageRequest::parse(None).unwrap();
        assert_eq!((page.limit, page.after), (DEFAULT_LIMIT, None));
        let page = PageRequest::parse(Some(&format!("limit=2&after={}", encode("b")))).unwrap();
        assert_eq!((page.limit, page.after.as_deref()), (2, Some("b")));
        for bad in ["limit=0", "limit=1001", "limit=x", "after=zz", "offset=3"] {
            let e = PageRequest::parse(Some(bad)).unwrap_err();
            assert_eq!(e.code(), "bad_request", "{bad}");
        }
    }

    #[test]
    fn the_item_past_the_limit_makes_a_next_cursor() {
        let page = PageRequest::parse(Some("limit=2")).unwrap();
        let (items, next) = page.finish(vec!["a", "b", "c"], |s| s.to_string());
        assert_eq!(items, ["a", "b"]);
        assert_eq!(next, Some(encode("b")));
        let (items, next) = page.finish(vec!["a", "b"], |s| s.to_string());
        assert_eq!((items.len(), next), (2, None));
    }
}
