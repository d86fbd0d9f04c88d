//! Sending one event: a POST with the signature headers, through a client
//! that resolves names with [`AllowResolver`], follows no redirect, uses
//! no proxy from the environment (it would bypass the resolver), gives up
//! after a timeout, and reads at most [`MAX_ANSWER`] bytes of the answer.

use std::sync::Arc;
use std::time::Duration;

use reqwest::redirect::Policy;

use super::allow::{AllowResolver, Allowlist};
use super::sign::{SIGNATURE_HEADER, TIMESTAMP_HEADER, sign};

/// How much of a receiver's answer is read (for the error shown).
pub const MAX_ANSWER: usize = 1024;

/// How an attempt went.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sent {
    /// The receiver's status, if it answered.
    pub status: Option<u16>,
    /// Why the attempt failed; `None` when the receiver took the event.
    pub error: Option<String>,
    /// Whether trying again cannot help (the URL is no longer allowed).
    pub permanent: bool,
}

/// The delivery client.
#[derive(Debug, Clone)]
pub struct Sender {
    client: reqwest::Client,
    allow: Arc<Allowlist>,
}

impl Sender {
    pub fn new(allow: Arc<Allowlist>, timeout: Duration) -> Result<Self, reqwest::Error> {
        let client = reqwest::Client::builder()
            .redirect(Policy::none())
            .no_proxy()
            .timeout(timeout)
            .connect_timeout(timeout)
            .dns_resolver(Arc::new(AllowResolver(allow.clone())))
            .user_agent(concat!("dusk-coordinator/", env!("CARGO_PKG_VERSION")))
            .build()?;
        Ok(Self { client, allow })
    }

    /// POSTs `body` to `url`, signed with `secret` at `timestamp`.
    pub async fn send(&self, url: &str, body: Vec<u8>, secret: &str, timestamp: i64) -> Sent {
        let url = match self.allow.check_url(url) {
            Ok(url) => url,
            Err(e) => {
                return Sent {
                    permanent: true,
                    ..failed(None, e.to_string())
                };
            }
        };
        let signature = sign(secret, timestamp, &body);
        let answer = self
            .client
            .post(url)
            .header(reqwest::header::CONTENT_TYPE, "application/json")
            .header(TIMESTAMP_HEADER, timestamp.to_string())
            .header(SIGNATURE_HEADER, signature)
            .body(body)
            .send()
            .await;
        let mut response = match answer {
            Ok(r) => r,
            Err(e) => return failed(None, describe(&e)),
        };
        let status = response.status();
        if status.is_success() {
            return Sent {
                status: Some(status.as_u16()),
                error: None,
                permanent: false,
            };
        }
        let text = read_some(&mut response).await;
        let why = if status.is_redirection() {
            format!("answered {status} (redirects are not followed)")
        } else if text.is_empty() {
            format!("answered {status}")
        } else {
            format!("answered {status}: {text}")
        };
        failed(Some(status.as_u16()), why)
    }
}

fn failed(status: Option<u16>, error: String) -> Sent {
    Sent {
        status,
        error: Some(error),
        permanent: false,
    }
}

/// A transport error with its causes (reqwest's own text is terse).
fn describe(e: &reqwest::Error) -> String {
    let mut text = if e.is_timeout() {
        "timed out".to_owned()
    } else if e.is_connect() {
        "cannot connect".to_owned()
    } else {
        e.to_string()
    };
    let mut source = std::error::Error::source(e);
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// Up to [`MAX_ANSWER`] bytes of the answer, as one line of text.
async fn read_some(response: &mut reqwest::Response) -> String {
    let mut bytes = Vec::new();
    while bytes.len() < MAX_ANSWER {
        match response.chunk().await {
            Ok(Some(chunk)) => bytes.extend_from_slice(&chunk),
            _ => break,
        }
    }
    bytes.truncate(MAX_ANSWER);
    String::from_utf8_lossy(&bytes)
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}
