//! The coordinator's worker API (`coordinator/API.md`) as typed calls.
//!
//! All HTTP goes through this one layer: it owns the bearer token, the
//! timeouts and the JSON, and turns every answer that is not a success into
//! a [`ClientError`] that says whether it is worth retrying
//! ([`ClientError::is_retryable`]) and whether the task is lost
//! ([`ClientError::lease_lost`]), so the worker loop decides on meaning,
//! never on raw status codes. Every request may go to any of several
//! coordinator replicas: [`failover`](crate::failover) picks which.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use dusk_renderer::ErrorSums;
use dusk_renderer::film::Format;
use reqwest::StatusCode;
use reqwest::blocking::RequestBuilder;
use reqwest::header::{AUTHORIZATION, CONTENT_TYPE, HeaderValue};
use serde::Deserialize;
use serde::de::DeserializeOwned;
use serde_json::json;

use crate::chain::full_message;
use crate::failover::Coordinators;
use crate::tls::certificate_error;

/// Time to open a connection.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);
/// Whole small JSON calls (lease, fail, release).
const CALL_TIMEOUT: Duration = Duration::from_secs(60);
/// Heartbeats: a late one is as good as none, and must not hold the
/// heartbeat thread past the next one.
const HEARTBEAT_TIMEOUT: Duration = Duration::from_secs(10);
/// Asset downloads (up to 256 MiB) and tile uploads (up to 32 MiB).
const TRANSFER_TIMEOUT: Duration = Duration::from_secs(30 * 60);

/// A task handed to this worker by `POST /v1/lease`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Lease {
    pub task: u64,
    pub job: u64,
    pub frame: u32,
    /// The frame's time of day, for display; the worker renders at the
    /// scene's own `frame_time(frame)`.
    pub time: f64,
    /// x, y, width, height in pixels.
    pub rect: [u32; 4],
    pub epoch: u64,
    pub lease_seconds: f64,
    /// The format to upload the tile in (coordinators older than formats
    /// leave it out: PNG).
    #[serde(default)]
    pub format: Format,
    /// The coordinator keeps render logs: send them with the tile or the
    /// failure (coordinators older than logs leave it out, and would
    /// refuse the field).
    #[serde(default)]
    pub logs: bool,
    /// Proves this worker holds the lease; sent back with every request
    /// under it (coordinators older than secrets leave it out, and would
    /// refuse the field).
    #[serde(default)]
    pub lease_secret: Option<String>,
}

impl Lease {
    /// How the requests under this lease name it.
    pub fn held(&self) -> Held {
        Held {
            task: self.task,
            epoch: self.epoch,
            secret: self.lease_secret.clone(),
        }
    }
}

/// A lease as the requests under it name it: its task, its epoch, and its
/// secret where the coordinator gave one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Held {
    pub task: u64,
    pub epoch: u64,
    pub secret: Option<String>,
}

impl Held {
    /// `{"epoch": …}`, with the secret if there is one.
    fn body(&self) -> serde_json::Value {
        let mut body = json!({ "epoch": self.epoch });
        if let Some(secret) = &self.secret {
            body["lease_secret"] = json!(secret);
        }
        body
    }
}

/// What `POST /v1/lease` answers.
#[derive(Debug, Clone, PartialEq)]
pub enum LeaseAnswer {
    /// A task to render.
    Task(Lease),
    /// Nothing for this worker within the wait.
    Nothing,
    /// `{"drain": true}`: the farm asks this worker to take no more tasks
    /// and exit (`dusk drain`).
    Drain,
}

/// What a heartbeat answers.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct Beat {
    /// The lease's new length, seconds.
    pub lease_seconds: f64,
    /// The farm asks this worker to drain: finish the task, take no more.
    /// (Coordinators older than drain leave it out.)
    #[serde(default)]
    pub drain: bool,
}

/// The protocol features this worker understands, sent with each lease
/// request so that the coordinator answers in kind. `formats`: it renders
/// tiles in the lease's `format` (png, png16, exr).
pub const FEATURES: &[&str] = &["drain", "formats"];

/// What a tile upload reports beside the PNG.
#[derive(Debug, Clone, PartialEq)]
pub struct TileReport {
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    pub error: ErrorSums,
    /// The render log, sent when the lease asked for logs.
    pub log: Option<String>,
}

/// The answer to an accepted tile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub struct Accepted {
    #[serde(default)]
    pub frame_done: bool,
    /// The coordinator had this tile already, from this lease: an earlier
    /// upload went in but its answer was lost.
    #[serde(default)]
    pub already_accepted: bool,
}

/// A call that did not succeed. `call` names it (`PUT /v1/tasks/812/tile`).
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// No answer: connection refused or reset, timeout, DNS.
    #[error("{call}: {source}")]
    Transport {
        call: String,
        #[source]
        source: reqwest::Error,
    },
    /// The coordinator's TLS certificate cannot be verified (an unknown
    /// CA, a name it is not for, expired): nothing was sent. Retried like
    /// no answer, since another replica's, or a renewed one, may do.
    #[error(
        "{call}: {base}: the coordinator's TLS certificate cannot be verified ({tls}){}",
        certificate_hint(tls)
    )]
    Certificate {
        call: String,
        base: String,
        tls: rustls::Error,
    },
    /// An answer in the API's error shape.
    #[error("{call}: {status} {code}: {message}")]
    Api {
        call: String,
        status: u16,
        code: String,
        message: String,
    },
    /// An answer that is not what the API documents (a proxy's error page,
    /// a body that does not parse).
    #[error("{call}: unexpected answer ({status}): {detail}")]
    Unexpected {
        call: String,
        status: u16,
        detail: String,
    },
}

impl ClientError {
    /// The HTTP status, when there was an answer.
    pub fn status(&self) -> Option<u16> {
        match self {
            Self::Transport { .. } | Self::Certificate { .. } => None,
            Self::Api { status, .. } | Self::Unexpected { status, .. } => Some(*status),
        }
    }

    /// The API's error code (`stale_lease`, `not_found`, …).
    pub fn code(&self) -> Option<&str> {
        match self {
            Self::Api { code, .. } => Some(code),
            _ => None,
        }
    }

    /// The task is no longer this worker's: its lease is stale, or the
    /// task (or its job) is gone.
    pub fn lease_lost(&self) -> bool {
        self.code() == Some("stale_lease") || self.status() == Some(404)
    }

    /// Asking again may work: the request may never have arrived, or the
    /// coordinator had a fault of its own (5xx) or asked us to slow down.
    pub fn is_retryable(&self) -> bool {
        match self.status() {
            None => true,
            Some(s) => s >= 500 || s == 408 || s == 429,
        }
    }

    /// Another coordinator replica may answer: this one gave no answer, or
    /// had a fault of its own (5xx). A 4xx is the farm's answer, the same
    /// from every replica.
    pub fn fails_over(&self) -> bool {
        self.status().is_none_or(|s| s >= 500)
    }

    /// The token is wrong: no retry will fix it.
    pub fn is_auth(&self) -> bool {
        matches!(self.status(), Some(401 | 403))
    }
}

/// A client that cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("the worker token has characters that cannot go in an HTTP header")]
    Token,
    #[error("no coordinator URL")]
    NoCoordinator,
    #[error("cannot set up HTTP: {0}")]
    Http(#[source] reqwest::Error),
}

/// The worker's side of the coordinator: cheap to clone (the connection
/// pool and the choice of replica are shared), usable from any thread.
#[derive(Debug, Clone)]
pub struct Client {
    http: reqwest::blocking::Client,
    /// Base URLs without trailing slashes; paths are appended to them.
    coordinators: Arc<Coordinators>,
    auth: HeaderValue,
    /// Set once a coordinator refused the lease request's `host` and
    /// `features` (one older than them): they are left out from then on.
    legacy: Arc<AtomicBool>,
}

impl Client {
    /// A client for the coordinator replicas at `bases`, tried in order,
    /// trusting the built-in roots only.
    #[cfg(test)]
    pub fn new<S: AsRef<str>>(
        bases: impl IntoIterator<Item = S>,
        token: &str,
    ) -> Result<Self, BuildError> {
        Self::with_ca(bases, token, Vec::new())
    }

    /// A client for the coordinator replicas at `bases`, tried in order,
    /// trusting the `ca` certificates (`--ca-file`) besides the built-in
    /// roots: reqwest adds them to its webpki roots, it does not replace
    /// them.
    pub fn with_ca<S: AsRef<str>>(
        bases: impl IntoIterator<Item = S>,
        token: &str,
        ca: Vec<reqwest::Certificate>,
    ) -> Result<Self, BuildError> {
        let bases = bases
            .into_iter()
            .map(|b| b.as_ref().trim_end_matches('/').to_string())
            .collect();
        let coordinators = Coordinators::new(bases).ok_or(BuildError::NoCoordinator)?;
        let mut auth =
            HeaderValue::from_str(&format!("Bearer {token}")).map_err(|_| BuildError::Token)?;
        auth.set_sensitive(true);
        let http = ca
            .into_iter()
            .fold(reqwest::blocking::Client::builder(), |b, cert| {
                b.add_root_certificate(cert)
            })
            .connect_timeout(CONNECT_TIMEOUT)
            .timeout(CALL_TIMEOUT)
            .user_agent(concat!("dusk-worker/", env!("CARGO_PKG_VERSION")))
            .build()
            .map_err(BuildError::Http)?;
        Ok(Self {
            http,
            coordinators: Arc::new(coordinators),
            auth,
            legacy: Arc::default(),
        })
    }

    /// `POST /v1/lease`: a task, nothing within `wait` (the coordinator
    /// holds the request open that long), or a drain.
    ///
    /// `tags` go with the request only when there are some, so a worker
    /// without tags speaks the protocol of coordinators older than tags.
    /// `host` and [`FEATURES`] go with it until a coordinator refuses them
    /// as unknown fields (one older than them, which refuses any field it
    /// does not know): the request is then sent again without them, and
    /// they are left out from then on.
    pub fn lease(
        &self,
        worker: &str,
        build: &str,
        tags: &[String],
        host: Option<&str>,
        wait: Duration,
    ) -> Result<LeaseAnswer, ClientError> {
        let call = "POST /v1/lease".to_string();
        let mut body = json!({
            "worker": worker,
            "build": build,
            "wait_seconds": wait.as_secs_f64(),
        });
        if !tags.is_empty() {
            body["tags"] = json!(tags);
        }
        let mut full = body.clone();
        if let Some(host) = host {
            full["host"] = json!(host);
        }
        full["features"] = json!(FEATURES);
        let send = |body: &serde_json::Value| {
            self.send(&call, |base| {
                self.http.post(url(base, "/v1/lease")).json(body)
            })
        };
        let answer = if self.legacy.load(Ordering::Relaxed) {
            send(&body)
        } else {
            match send(&full) {
                Err(e) if refuses_new_fields(&e) => {
                    tracing::info!(
                        "the coordinator is older than the lease request's host and features \
                         fields ({}); asking without them (dusk drain cannot reach this worker \
                         through it)",
                        full_message(&e)
                    );
                    self.legacy.store(true, Ordering::Relaxed);
                    send(&body)
                }
                other => other,
            }
        };
        let (status, body) = answer?;
        if status == StatusCode::NO_CONTENT {
            return Ok(LeaseAnswer::Nothing);
        }
        lease_answer(&call, status, &body)
    }

    /// `POST /v1/tasks/{task}/heartbeat`: the lease's new length, and
    /// whether the farm asks this worker to drain.
    pub fn heartbeat(&self, held: &Held) -> Result<Beat, ClientError> {
        let path = format!("/v1/tasks/{}/heartbeat", held.task);
        let call = format!("POST {path}");
        let body = held.body();
        let (status, body) = self.send(&call, |base| {
            self.http
                .post(url(base, &path))
                .timeout(HEARTBEAT_TIMEOUT)
                .json(&body)
        })?;
        parse::<Beat>(&call, status, &body)
    }

    /// `GET /v1/jobs/{job}/scene`: the job's effective scene as JSON text.
    pub fn scene(&self, job: u64) -> Result<String, ClientError> {
        let path = format!("/v1/jobs/{job}/scene");
        let call = format!("GET {path}");
        let (status, body) = self.send(&call, |base| {
            self.http.get(url(base, &path)).timeout(TRANSFER_TIMEOUT)
        })?;
        String::from_utf8(body).map_err(|e| ClientError::Unexpected {
            call,
            status: status.as_u16(),
            detail: format!("the scene is not UTF-8: {e}"),
        })
    }

    /// `GET /v1/assets/{sha256}`: an asset's bytes (not yet verified).
    pub fn asset(&self, sha256: &str) -> Result<Vec<u8>, ClientError> {
        let path = format!("/v1/assets/{sha256}");
        let call = format!("GET {path}");
        self.send(&call, |base| {
            self.http.get(url(base, &path)).timeout(TRANSFER_TIMEOUT)
        })
        .map(|(_, body)| body)
    }

    /// `PUT /v1/tasks/{task}/tile?…`: uploads a rendered tile. The bytes
    /// are borrowed, and copied into each request, so that the same tile
    /// can go to another replica.
    pub fn upload_tile(
        &self,
        held: &Held,
        report: &TileReport,
        (format, bytes): (Format, &[u8]),
    ) -> Result<Accepted, ClientError> {
        let path = format!("/v1/tasks/{}/tile", held.task);
        let call = format!("PUT {path}");
        let mut query = tile_query(held.epoch, report);
        if let Some(secret) = &held.secret {
            // Hex digits: nothing to escape.
            query.push_str(&format!("&lease_secret={secret}"));
        }
        let (status, body) = self.send(&call, |base| {
            self.http
                .put(format!("{}?{query}", url(base, &path)))
                .timeout(TRANSFER_TIMEOUT)
                .header(CONTENT_TYPE, format.content_type())
                .body(bytes.to_vec())
        })?;
        parse(&call, status, &body)
    }

    /// `POST /v1/tasks/{task}/fail`: the task cannot be rendered, and why.
    pub fn fail(
        &self,
        held: &Held,
        worker: &str,
        (message, log): (&str, Option<&str>),
    ) -> Result<(), ClientError> {
        let path = format!("/v1/tasks/{}/fail", held.task);
        let mut body = held.body();
        body["worker"] = json!(worker);
        body["message"] = json!(message);
        if let Some(log) = log {
            body["log"] = json!(log);
        }
        self.post_ok(&path, &body)
    }

    /// `POST /v1/tasks/{task}/release`: gives the task back unrendered.
    pub fn release(&self, held: &Held) -> Result<(), ClientError> {
        let path = format!("/v1/tasks/{}/release", held.task);
        self.post_ok(&path, &held.body())
    }

    /// `POST /v1/workers/register`: a credential of this worker's own
    /// (sent with the shared worker token), or `None` from a coordinator
    /// older than credentials (it has no such route: 404 or 405).
    pub fn register(&self, worker: &str) -> Result<Option<String>, ClientError> {
        #[derive(Deserialize)]
        struct Registered {
            credential: String,
        }
        let path = "/v1/workers/register";
        let call = format!("POST {path}");
        let body = json!({ "worker": worker });
        match self.send(&call, |base| self.http.post(url(base, path)).json(&body)) {
            Ok((status, bytes)) => {
                parse::<Registered>(&call, status, &bytes).map(|r| Some(r.credential))
            }
            Err(e) if matches!(e.status(), Some(404 | 405)) => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// This client acting with `token` instead (the same connections and
    /// choice of replica).
    pub fn with_token(&self, token: &str) -> Result<Self, BuildError> {
        let mut auth =
            HeaderValue::from_str(&format!("Bearer {token}")).map_err(|_| BuildError::Token)?;
        auth.set_sensitive(true);
        Ok(Self {
            auth,
            ..self.clone()
        })
    }

    fn post_ok(&self, path: &str, body: &serde_json::Value) -> Result<(), ClientError> {
        let call = format!("POST {path}");
        self.send(&call, |base| self.http.post(url(base, path)).json(body))
            .map(|_| ())
    }

    /// The coordinators' base URLs, in the order they are tried.
    pub fn bases(&self) -> &[String] {
        self.coordinators.bases()
    }

    /// Sends the request `request` builds for a coordinator's base URL to
    /// each coordinator in turn, as [`Coordinators::call`] says.
    fn send(
        &self,
        call: &str,
        request: impl Fn(&str) -> RequestBuilder,
    ) -> Result<(StatusCode, Vec<u8>), ClientError> {
        self.coordinators
            .call(call, |base| self.send_one(call, request(base)))
    }

    /// Sends with the token and reads the whole answer; a status that is
    /// not a success becomes an error.
    fn send_one(
        &self,
        call: &str,
        req: RequestBuilder,
    ) -> Result<(StatusCode, Vec<u8>), ClientError> {
        let transport = |source: reqwest::Error| {
            let call = call.to_string();
            match certificate_error(&source) {
                Some(tls) => ClientError::Certificate {
                    call,
                    base: source.url().map_or_else(String::new, origin),
                    tls,
                },
                None => ClientError::Transport { call, source },
            }
        };
        let resp = req
            .header(AUTHORIZATION, self.auth.clone())
            .send()
            .map_err(transport)?;
        let status = resp.status();
        let body = resp.bytes().map_err(transport)?;
        if status.is_success() {
            Ok((status, body.to_vec()))
        } else {
            Err(api_error(call, status.as_u16(), &body))
        }
    }
}

/// `https://host:port` of a request's URL, to name the coordinator.
fn origin(url: &reqwest::Url) -> String {
    url.origin().ascii_serialization()
}

/// What to check when a certificate is refused: the CA for one signed by
/// an unknown CA, nothing more for the rest (the reason says it).
fn certificate_hint(tls: &rustls::Error) -> &'static str {
    use rustls::CertificateError as E;
    match tls {
        rustls::Error::InvalidCertificate(E::UnknownIssuer | E::BadSignature) => {
            "; check that --ca-file (DUSK_CA_FILE) is the CA that signed it"
        }
        _ => "",
    }
}

/// A path on the coordinator at `base`.
fn url(base: &str, path: &str) -> String {
    format!("{base}{path}")
}

/// The query string of a tile upload. Seconds are written in Rust's
/// shortest round-trip form (never exponent notation); the variance is a
/// decimal integer of up to 39 digits.
pub fn tile_query(epoch: u64, r: &TileReport) -> String {
    let seconds = |s: f64| if s.is_finite() && s >= 0.0 { s } else { 0.0 };
    format!(
        "epoch={epoch}&wall_seconds={}&cpu_seconds={}&variance={}&pixels={}&passes={}",
        seconds(r.wall_seconds),
        seconds(r.cpu_seconds),
        r.error.variance,
        r.error.pixels,
        r.error.passes
    ) + &r
        .log
        .as_ref()
        .and_then(|log| serde_urlencoded::to_string([("log", log)]).ok())
        .map_or(String::new(), |q| format!("&{q}"))
}

/// A lease request refused for its `host` or `features` field: the
/// coordinator is older than them.
fn refuses_new_fields(e: &ClientError) -> bool {
    match e {
        ClientError::Api {
            status: 400,
            message,
            ..
        } => {
            message.contains("unknown field")
                && (message.contains("`host`") || message.contains("`features`"))
        }
        _ => false,
    }
}

/// A `200` lease answer: a task, or `{"drain": true}`.
fn lease_answer(call: &str, status: StatusCode, body: &[u8]) -> Result<LeaseAnswer, ClientError> {
    #[derive(Deserialize)]
    struct Drain {
        #[serde(default)]
        drain: bool,
    }
    match parse::<Lease>(call, status, body) {
        Ok(lease) => Ok(LeaseAnswer::Task(lease)),
        Err(e) => match serde_json::from_slice::<Drain>(body) {
            Ok(Drain { drain: true }) => Ok(LeaseAnswer::Drain),
            _ => Err(e),
        },
    }
}

fn parse<T: DeserializeOwned>(
    call: &str,
    status: StatusCode,
    body: &[u8],
) -> Result<T, ClientError> {
    serde_json::from_slice(body).map_err(|e| ClientError::Unexpected {
        call: call.to_string(),
        status: status.as_u16(),
        detail: format!("{e} in {}", snippet(body)),
    })
}

/// The API's `{"error": {"code", "message"}}`, or what came instead.
fn api_error(call: &str, status: u16, body: &[u8]) -> ClientError {
    #[derive(Deserialize)]
    struct Body {
        error: Detail,
    }
    #[derive(Deserialize)]
    struct Detail {
        code: String,
        message: String,
    }
    match serde_json::from_slice::<Body>(body) {
        Ok(Body { error }) => ClientError::Api {
            call: call.to_string(),
            status,
            code: error.code,
            message: error.message,
        },
        Err(_) => ClientError::Unexpected {
            call: call.to_string(),
            status,
            detail: snippet(body),
        },
    }
}

/// The start of a body, quoted, for a message.
fn snippet(body: &[u8]) -> String {
    const MAX: usize = 200;
    let text = String::from_utf8_lossy(&body[..body.len().min(MAX)]);
    let more = if body.len() > MAX { "…" } else { "" };
    format!("{text:?}{more}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tile_query_carries_exact_sums() {
        let report = TileReport {
            wall_seconds: 1.25,
            cpu_seconds: 2.5e-7,
            error: ErrorSums {
                variance: u128::MAX,
                pixels: 16384,
                passes: 4,
            },
            log: None,
        };
        assert_eq!(
            tile_query(3, &report),
            "epoch=3&wall_seconds=1.25&cpu_seconds=0.00000025\
             &variance=340282366920938463463374607431768211455&pixels=16384&passes=4"
        );
        let odd = TileReport {
            wall_seconds: f64::NAN,
            cpu_seconds: -1.0,
            error: ErrorSums::default(),
            log: Some("a b&c=é".into()),
        };
        assert_eq!(
            tile_query(1, &odd),
            "epoch=1&wall_seconds=0&cpu_seconds=0&variance=0&pixels=0&passes=0\
             &log=a+b%26c%3D%C3%A9"
        );
    }

    #[test]
    fn urls_join_base_and_path() {
        let c = Client::new(["http://farm:8470/prefix/", "http://b:1"], "t").unwrap();
        assert_eq!(c.bases(), ["http://farm:8470/prefix", "http://b:1"]);
        assert_eq!(
            url(&c.bases()[0], "/v1/lease"),
            "http://farm:8470/prefix/v1/lease"
        );
        assert!(matches!(
            Client::new(["http://x"], "a\nb"),
            Err(BuildError::Token)
        ));
        assert!(matches!(
            Client::new(Vec::<String>::new(), "t"),
            Err(BuildError::NoCoordinator)
        ));
    }

    #[test]
    fn api_errors_keep_code_and_message() {
        let body =
            br#"{"error": {"code": "stale_lease", "message": "task 812 epoch 1 is not live"}}"#;
        let e = api_error("POST /v1/tasks/812/heartbeat", 409, body);
        assert_eq!(e.code(), Some("stale_lease"));
        assert!(e.lease_lost() && !e.is_retryable() && !e.is_auth() && !e.fails_over());
        assert_eq!(
            e.to_string(),
            "POST /v1/tasks/812/heartbeat: 409 stale_lease: task 812 epoch 1 is not live"
        );
        let e = api_error("GET /v1/jobs/7/scene", 502, b"<html>Bad Gateway</html>");
        assert!(matches!(e, ClientError::Unexpected { status: 502, .. }));
        assert!(e.is_retryable() && !e.lease_lost() && e.fails_over());
        assert!(e.to_string().contains("Bad Gateway"), "{e}");
        assert!(api_error("x", 401, b"{}").is_auth());
        assert!(api_error("x", 404, b"").lease_lost());
        assert!(!api_error("x", 400, b"").is_retryable());
        // Retried on the same coordinator, not another: the farm's answer.
        assert!(!api_error("x", 429, b"").fails_over());
    }

    #[test]
    fn a_full_coordinator_disk_is_retried_like_a_503_and_loses_no_lease() {
        let body = br#"{"error": {"code": "insufficient_storage", "message": "objects: data folder: the disk is full"}}"#;
        let e = api_error("PUT /v1/tasks/812/tile", 507, body);
        assert_eq!(e.code(), Some("insufficient_storage"));
        // Backed off and asked again (perhaps of another replica), the
        // lease kept: neither a lost lease nor the task's failure.
        assert!(e.is_retryable() && e.fails_over());
        assert!(!e.lease_lost() && !e.is_auth());
    }

    #[test]
    fn lease_answer_parses() {
        let body = br#"{ "task": 812, "job": 7, "frame": 12, "time": 16.54,
            "rect": [128, 0, 128, 128], "epoch": 1, "lease_seconds": 30.0 }"#;
        let lease: Lease = parse("POST /v1/lease", StatusCode::OK, body).unwrap();
        assert_eq!(lease.rect, [128, 0, 128, 128]);
        assert_eq!(
            (lease.task, lease.job, lease.frame, lease.epoch),
            (812, 7, 12, 1)
        );
        assert_eq!(lease.format, Format::Png, "an older coordinator: PNG");
        let exr = br#"{ "task": 812, "job": 7, "frame": 12, "time": 16.54, "format": "exr",
            "rect": [128, 0, 128, 128], "epoch": 1, "lease_seconds": 30.0 }"#;
        let lease: Lease = parse("POST /v1/lease", StatusCode::OK, exr).unwrap();
        assert_eq!(lease.format, Format::Exr);
        let bad = parse::<Lease>("POST /v1/lease", StatusCode::OK, b"{\"task\": 1}").unwrap_err();
        assert!(bad.to_string().contains("missing field"), "{bad}");
        let call = "POST /v1/lease";
        assert_eq!(
            lease_answer(call, StatusCode::OK, br#"{"drain": true}"#).unwrap(),
            LeaseAnswer::Drain
        );
        assert!(matches!(
            lease_answer(call, StatusCode::OK, body).unwrap(),
            LeaseAnswer::Task(_)
        ));
        let bad = lease_answer(call, StatusCode::OK, br#"{"drain": false}"#).unwrap_err();
        assert!(bad.to_string().contains("missing field"), "{bad}");
        let beat: Beat = parse("x", StatusCode::OK, br#"{"lease_seconds": 30.0}"#).unwrap();
        assert!(!beat.drain, "an older coordinator says nothing of drain");
        let old = api_error(
            call,
            400,
            br#"{"error": {"code": "bad_request", "message": "body: unknown field `host`, expected one of `worker`, `build`"}}"#,
        );
        assert!(refuses_new_fields(&old));
        let tags = api_error(
            call,
            400,
            br#"{"error": {"code": "bad_request", "message": "body: unknown field `tags`"}}"#,
        );
        assert!(!refuses_new_fields(&tags), "tags are not left out");
    }

    /// A coordinator on loopback serving HTTPS with `pki`'s certificate,
    /// answering every request it can read `204 No Content` (no task).
    fn https_coordinator(pki: &crate::tls::tests::Pki) -> String {
        use rustls::pki_types::pem::PemObject;
        use rustls::pki_types::{CertificateDer, PrivateKeyDer};
        use std::io::{BufRead, BufReader, Read, Write};
        let certs = CertificateDer::pem_slice_iter(pki.cert.as_bytes())
            .collect::<Result<Vec<_>, _>>()
            .unwrap();
        let key = PrivateKeyDer::from_pem_slice(pki.key.as_bytes()).unwrap();
        // The provider reqwest uses (deprecated for want of post-quantum
        // key exchange, which this test has no use for).
        #[allow(deprecated)]
        let provider = Arc::new(rustls::crypto::ring::default_provider());
        let config = Arc::new(
            rustls::ServerConfig::builder_with_provider(provider)
                .with_safe_default_protocol_versions()
                .unwrap()
                .with_no_client_auth()
                .with_single_cert(certs, key)
                .unwrap(),
        );
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        std::thread::spawn(move || {
            for tcp in listener.incoming().flatten() {
                let conn = rustls::ServerConnection::new(config.clone()).unwrap();
                let mut tls = BufReader::new(rustls::StreamOwned::new(conn, tcp));
                // A client that refuses the certificate fails here.
                let mut length = 0;
                let mut line = String::new();
                let read = loop {
                    line.clear();
                    match tls.read_line(&mut line) {
                        Ok(0) | Err(_) => break false,
                        Ok(_) if line == "\r\n" => break true,
                        Ok(_) => {
                            let lower = line.to_ascii_lowercase();
                            if let Some(v) = lower.strip_prefix("content-length:") {
                                length = v.trim().parse().unwrap();
                            }
                        }
                    }
                };
                let mut body = vec![0; length];
                if read && tls.read_exact(&mut body).is_ok() {
                    let tls = tls.get_mut();
                    let _ = tls.write_all(b"HTTP/1.1 204 No Content\r\nConnection: close\r\n\r\n");
                    tls.conn.send_close_notify();
                    let _ = tls.flush();
                }
            }
        });
        format!("https://127.0.0.1:{port}")
    }

    #[test]
    fn https_trusts_the_ca_file_and_refuses_other_certificates() {
        use crate::tls::tests::pki;
        let farm = pki("farm");
        let url = https_coordinator(&farm);
        let ca = |pem: &str| reqwest::Certificate::from_pem_bundle(pem.as_bytes()).unwrap();
        let wait = Duration::ZERO;

        let trusting = Client::with_ca([&url], "t", ca(&farm.ca)).unwrap();
        assert_eq!(
            trusting.lease("w", "b", &[], None, wait).unwrap(),
            LeaseAnswer::Nothing
        );

        // The built-in roots only, or another farm's CA: refused, and said so.
        let other = pki("other");
        for client in [
            Client::new([&url], "t").unwrap(),
            Client::with_ca([&url], "t", ca(&other.ca)).unwrap(),
        ] {
            let e = client.lease("w", "b", &[], None, wait).unwrap_err();
            assert!(matches!(e, ClientError::Certificate { .. }), "{e:?}");
            assert!(e.is_retryable() && e.fails_over() && !e.is_auth());
            assert_eq!(
                crate::chain::full_message(&e),
                format!(
                    "POST /v1/lease: {url}: the coordinator's TLS certificate cannot be \
                     verified (invalid peer certificate: UnknownIssuer); check that \
                     --ca-file (DUSK_CA_FILE) is the CA that signed it"
                )
            );
        }
    }

    #[test]
    fn long_bodies_are_cut_in_messages() {
        let s = snippet(&[b'a'; 500]);
        assert!(s.len() < 220 && s.ends_with('…'), "{s}");
    }
}
