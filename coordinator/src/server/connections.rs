//! The connections the coordinator serves, and their bounds.
//!
//! A client that opens connections and never finishes a request would,
//! left alone, hold a file descriptor with each until the process had none
//! left, and then nothing (a health check, a worker's heartbeat) would get
//! in. So this accept loop, which replaces `axum::serve`, bounds them:
//!
//! - A request's headers must arrive within [`Limits::header_timeout`] of
//!   the connection being ready for them: hyper's header read timeout,
//!   which also closes a keep-alive connection left idle that long.
//! - A TLS handshake must finish within [`Limits::handshake_timeout`].
//! - At most [`Limits::max_connections`] are open at once. A connection
//!   that arrives at the limit makes room by closing the one that has been
//!   idle longest (idle: no request in progress, so in its handshake,
//!   before its headers are complete, or kept alive between requests). A
//!   flood of idle connections therefore pushes out its own oldest
//!   members, while a real client, which sends its request at once, is
//!   served. Only when every connection is busy with a request does
//!   accepting pause (new connections wait in the listen backlog). Either
//!   way it is logged, at most once every [`WARN_EVERY`].
//!
//! The limit defaults to what the process's descriptor limit leaves after
//! a reserve for the database, the objects and the files ([`Limits::for_descriptors`]);
//! the soft descriptor limit is first raised to the hard one
//! ([`raise_descriptor_limit`]), as Go's runtime does.
//!
//! A request is busy until its response's body is done, so an event
//! stream or a long download is never taken for idle; the event streams
//! have a cap of their own (`--max-event-streams`).

use std::collections::{BTreeMap, HashMap};
use std::convert::Infallible;
use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use axum::Router;
use axum::body::{Body, Bytes, HttpBody};
use hyper::body::{Frame, Incoming, SizeHint};
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Notify;
use tokio_rustls::TlsAcceptor;
use tower_service::Service;

/// How often a limit that bites is logged, at most.
pub const WARN_EVERY: Duration = Duration::from_secs(10);

/// The bounds on connections.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Connections open at once.
    pub max_connections: usize,
    /// The longest a client may take to send a request's headers, or to
    /// start the next request on a kept-alive connection.
    pub header_timeout: Duration,
    /// The longest a client may take over its TLS handshake.
    pub handshake_timeout: Duration,
}

/// The most connections served by default, however many descriptors
/// there are (each costs buffers as well as a descriptor).
pub const DEFAULT_MAX_CONNECTIONS: usize = 10_000;

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_connections: 1024,
            header_timeout: Duration::from_secs(10),
            handshake_timeout: Duration::from_secs(10),
        }
    }
}

impl Limits {
    /// The default bounds for a process allowed `descriptors` open files:
    /// an eighth of them (between 64 and 1,024) kept for everything but
    /// connections, and at most [`DEFAULT_MAX_CONNECTIONS`].
    pub fn for_descriptors(descriptors: u64) -> Self {
        let descriptors = usize::try_from(descriptors).unwrap_or(usize::MAX);
        let reserve = (descriptors / 8).clamp(64, 1024);
        Self {
            max_connections: descriptors
                .saturating_sub(reserve)
                .clamp(16, DEFAULT_MAX_CONNECTIONS),
            ..Self::default()
        }
    }
}

/// Raises the soft limit on open files to the hard one, and returns the
/// soft limit then in force (1,024 when it cannot be read).
pub fn raise_descriptor_limit() -> u64 {
    use rustix::process::{Resource, Rlimit, getrlimit, setrlimit};
    let limit = getrlimit(Resource::Nofile);
    if let (Some(current), Some(maximum)) = (limit.current, limit.maximum)
        && current < maximum
    {
        let raised = Rlimit {
            current: Some(maximum),
            maximum: Some(maximum),
        };
        if setrlimit(Resource::Nofile, raised).is_ok() {
            return maximum;
        }
    }
    limit.current.unwrap_or(1024)
}

/// What the connections did, for `/metrics`.
#[derive(Debug, Default)]
pub struct Counters {
    /// Open now.
    pub open: AtomicU64,
    /// Idle connections closed to make room for new ones.
    pub evicted: AtomicU64,
    /// Times accepting paused because every open connection was busy.
    pub paused: AtomicU64,
}

/// One open connection's place in the [`Registry`].
#[derive(Debug)]
struct Slot {
    /// Requests in progress (HTTP/1: one at a time, but a response's body
    /// may still be streaming when the next request's headers arrive).
    busy: usize,
    /// Its key in [`Registry::idle`] while idle.
    idle_since: Option<u64>,
    /// Told to close.
    close: Arc<Notify>,
}

/// The open connections, and the idle ones oldest first.
#[derive(Debug, Default)]
struct Registry {
    slots: HashMap<u64, Slot>,
    /// Idle connections by the order they became idle in.
    idle: BTreeMap<u64, u64>,
    /// The next connection id and idle key (one counter for both).
    next: u64,
}

impl Registry {
    fn tick(&mut self) -> u64 {
        self.next += 1;
        self.next
    }

    fn open(&mut self) -> (u64, Arc<Notify>) {
        let id = self.tick();
        let close = Arc::new(Notify::new());
        self.slots.insert(
            id,
            Slot {
                busy: 0,
                idle_since: None,
                close: close.clone(),
            },
        );
        self.set_idle(id);
        (id, close)
    }

    fn set_idle(&mut self, id: u64) {
        let key = self.tick();
        if let Some(slot) = self.slots.get_mut(&id) {
            slot.idle_since = Some(key);
            self.idle.insert(key, id);
        }
    }

    /// Tells the connection idle longest to close; false if none is idle.
    fn evict_oldest(&mut self) -> bool {
        let Some((_, id)) = self.idle.pop_first() else {
            return false;
        };
        if let Some(slot) = self.slots.get_mut(&id) {
            slot.idle_since = None;
            slot.close.notify_one();
        }
        true
    }

    fn begin(&mut self, id: u64) {
        if let Some(slot) = self.slots.get_mut(&id) {
            slot.busy += 1;
            if let Some(key) = slot.idle_since.take() {
                self.idle.remove(&key);
            }
        }
    }

    fn end(&mut self, id: u64) {
        let now_idle = self.slots.get_mut(&id).is_some_and(|slot| {
            slot.busy = slot.busy.saturating_sub(1);
            slot.busy == 0 && slot.idle_since.is_none()
        });
        if now_idle {
            self.set_idle(id);
        }
    }

    fn is_busy(&self, id: u64) -> bool {
        self.slots.get(&id).is_some_and(|slot| slot.busy > 0)
    }

    fn close(&mut self, id: u64) {
        if let Some(slot) = self.slots.remove(&id)
            && let Some(key) = slot.idle_since
        {
            self.idle.remove(&key);
        }
    }
}

/// The connections of one server.
#[derive(Debug)]
struct Connections {
    limits: Limits,
    registry: Mutex<Registry>,
    counters: Arc<Counters>,
    /// Told whenever a connection closes.
    freed: Notify,
    warned: Mutex<Option<Instant>>,
}

impl Connections {
    fn registry(&self) -> std::sync::MutexGuard<'_, Registry> {
        self.registry.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The most connections open at once, counting those told to close
    /// and not yet gone: past it nothing is accepted.
    fn ceiling(&self) -> usize {
        let max = self.limits.max_connections;
        max + max / 32 + 8
    }

    /// Waits until a connection may be accepted: below the ceiling, with
    /// the longest-idle connections told to close meanwhile. While every
    /// connection is busy, new ones wait in the listen backlog (a client
    /// sees a slow connect, not a reset).
    async fn make_room(&self) {
        loop {
            let freed = self.freed.notified();
            tokio::pin!(freed);
            freed.as_mut().enable();
            {
                let mut registry = self.registry();
                if registry.slots.len() < self.ceiling() {
                    return;
                }
                if registry.evict_oldest() {
                    self.counters.evicted.fetch_add(1, Ordering::Relaxed);
                } else {
                    self.counters.paused.fetch_add(1, Ordering::Relaxed);
                }
            }
            self.warn();
            let _ = tokio::time::timeout(Duration::from_millis(50), freed).await;
        }
    }

    /// Registers a connection just accepted. At the limit, the
    /// longest-idle connection is told to close to make room.
    fn admit(&self) -> (u64, Arc<Notify>) {
        let mut registry = self.registry();
        let evicted =
            registry.slots.len() >= self.limits.max_connections && registry.evict_oldest();
        let (id, close) = registry.open();
        self.counters
            .open
            .store(registry.slots.len() as u64, Ordering::Relaxed);
        drop(registry);
        if evicted {
            self.counters.evicted.fetch_add(1, Ordering::Relaxed);
            self.warn();
        }
        (id, close)
    }

    fn closed(&self, id: u64) {
        let mut registry = self.registry();
        registry.close(id);
        let open = registry.slots.len();
        self.counters.open.store(open as u64, Ordering::Relaxed);
        self.freed.notify_waiters();
    }

    /// Tells every connection to close once its request is answered.
    fn close_all(&self) {
        for slot in self.registry().slots.values() {
            slot.close.notify_one();
        }
    }

    /// Logs that the limit bit, at most once every [`WARN_EVERY`].
    fn warn(&self) {
        let mut warned = self.warned.lock().unwrap_or_else(|p| p.into_inner());
        if warned.is_some_and(|at| at.elapsed() < WARN_EVERY) {
            return;
        }
        *warned = Some(Instant::now());
        tracing::warn!(
            limit = self.limits.max_connections,
            evicted_total = self.counters.evicted.load(Ordering::Relaxed),
            paused_total = self.counters.paused.load(Ordering::Relaxed),
            "connection limit reached: the longest-idle connections are closed to make room \
             (while every connection is busy, accepting pauses); raise it with \
             --max-connections and the descriptor limit"
        );
    }
}

/// A request in progress on connection `id`; idle again when dropped.
#[derive(Debug)]
struct Busy {
    connections: Arc<Connections>,
    id: u64,
}

impl Busy {
    fn new(connections: Arc<Connections>, id: u64) -> Self {
        connections.registry().begin(id);
        Self { connections, id }
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        self.connections.registry().end(self.id);
    }
}

/// A response body that keeps its request [`Busy`] until it is done.
#[derive(Debug)]
struct BusyBody {
    inner: Body,
    _busy: Busy,
}

impl HttpBody for BusyBody {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        Pin::new(&mut self.inner).poll_frame(cx)
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

/// Serves `app` on `listener` (HTTPS when `tls` is given) within `limits`
/// until `shutdown` completes; then stops accepting, lets every
/// connection finish the request it is serving, and returns once all are
/// closed.
pub async fn serve(
    listener: TcpListener,
    tls: Option<TlsAcceptor>,
    app: Router,
    limits: Limits,
    counters: Arc<Counters>,
    shutdown: impl Future<Output = ()>,
) {
    let connections = Arc::new(Connections {
        limits,
        registry: Mutex::default(),
        counters,
        freed: Notify::new(),
        warned: Mutex::new(None),
    });
    tokio::pin!(shutdown);
    loop {
        let accepted = tokio::select! {
            () = &mut shutdown => break,
            accepted = async {
                connections.make_room().await;
                listener.accept().await
            } => accepted,
        };
        match accepted {
            Ok((tcp, peer)) => accept(&connections, tcp, peer, tls.clone(), app.clone()),
            Err(e) => accept_error(&connections, e).await,
        }
    }
    drop(listener);
    connections.close_all();
    loop {
        let freed = connections.freed.notified();
        tokio::pin!(freed);
        freed.as_mut().enable();
        if connections.registry().slots.is_empty() {
            break;
        }
        freed.await;
    }
}

fn accept(
    connections: &Arc<Connections>,
    tcp: TcpStream,
    peer: SocketAddr,
    tls: Option<TlsAcceptor>,
    app: Router,
) {
    let (id, close) = connections.admit();
    let _ = tcp.set_nodelay(true);
    let connections = connections.clone();
    tokio::spawn(async move {
        match tls {
            None => connection(&connections, id, &close, tcp, app).await,
            Some(acceptor) => {
                let handshake = tokio::time::timeout(
                    connections.limits.handshake_timeout,
                    acceptor.accept(tcp),
                );
                tokio::select! {
                    () = close.notified() => {}
                    done = handshake => match done {
                        Ok(Ok(stream)) => connection(&connections, id, &close, stream, app).await,
                        Ok(Err(e)) => tracing::info!(%peer, "TLS handshake failed: {e}"),
                        Err(_) => tracing::info!(
                            %peer,
                            "TLS handshake not finished within {} s; connection closed",
                            connections.limits.handshake_timeout.as_secs()
                        ),
                    },
                }
            }
        }
        connections.closed(id);
    });
}

/// Serves HTTP/1.1 on one connection until the client closes it, its
/// headers are too slow, or it is told to close (at once if idle, else
/// once the request in progress is answered).
async fn connection<IO>(
    connections: &Arc<Connections>,
    id: u64,
    close: &Notify,
    io: IO,
    app: Router,
) where
    IO: AsyncRead + AsyncWrite + Unpin + Send + 'static,
{
    let busy_of = connections.clone();
    let service = hyper::service::service_fn(move |request: hyper::Request<Incoming>| {
        let busy = Busy::new(busy_of.clone(), id);
        let mut app = app.clone();
        async move {
            let response = if header_bytes(&request) > MAX_HEADER_BYTES {
                headers_too_large()
            } else {
                match app.call(request).await {
                    Ok(response) => response,
                    Err(never) => match never {},
                }
            };
            Ok::<_, Infallible>(response.map(|inner| BusyBody { inner, _busy: busy }))
        }
    });
    let conn = hyper::server::conn::http1::Builder::new()
        .timer(TokioTimer::new())
        .header_read_timeout(connections.limits.header_timeout)
        .max_buf_size(HYPER_BUFFER)
        .serve_connection(TokioIo::new(io), service);
    tokio::pin!(conn);
    let result = tokio::select! {
        result = conn.as_mut() => result,
        () = close.notified() => {
            // Idle (a partial head counts: hyper's graceful shutdown would
            // wait for it), it is dropped, which closes it; busy, its
            // request is answered first.
            if !connections.registry().is_busy(id) {
                return;
            }
            conn.as_mut().graceful_shutdown();
            conn.await
        }
    };
    if let Err(e) = result {
        tracing::debug!(connection = id, "connection ended: {e}");
    }
}

/// The most bytes a request's head may hold (its URI and headers): past it
/// the answer is `431` with the API's JSON error body.
pub const MAX_HEADER_BYTES: usize = 64 << 10;
/// hyper's read buffer: a head longer than this is answered by hyper
/// itself, `431` without a body, before the service sees it.
const HYPER_BUFFER: usize = 256 << 10;

/// The size of a request's head, near enough: URI, names and values.
fn header_bytes<B>(request: &hyper::Request<B>) -> usize {
    let uri = request.uri().to_string().len();
    request
        .headers()
        .iter()
        .map(|(name, value)| name.as_str().len() + value.len() + 4)
        .sum::<usize>()
        + uri
}

/// `431 headers_too_large`, as every API error is shaped.
fn headers_too_large() -> axum::response::Response {
    use axum::response::IntoResponse;
    let body = serde_json::json!({ "error": {
        "code": "headers_too_large",
        "message": format!("the request's URI and headers are over {MAX_HEADER_BYTES} bytes"),
    }});
    (
        axum::http::StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE,
        axum::Json(body),
    )
        .into_response()
}

/// As axum does: a connection that went away before it was accepted is
/// nobody's concern. Out of descriptors (the reserve was not enough), the
/// longest-idle connections are closed and accepting pauses briefly;
/// anything else is logged with a pause.
async fn accept_error(connections: &Connections, e: io::Error) {
    if matches!(
        e.kind(),
        io::ErrorKind::ConnectionRefused
            | io::ErrorKind::ConnectionAborted
            | io::ErrorKind::ConnectionReset
    ) {
        return;
    }
    let out_of_descriptors = matches!(e.raw_os_error(), Some(23 | 24)); // ENFILE, EMFILE
    if out_of_descriptors {
        let mut registry = connections.registry();
        for _ in 0..16 {
            if !registry.evict_oldest() {
                break;
            }
        }
    }
    tracing::error!("accepting a connection: {e}");
    let pause = if out_of_descriptors { 10 } else { 1000 };
    tokio::time::sleep(Duration::from_millis(pause)).await;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_limit_leaves_a_reserve_of_descriptors() {
        assert_eq!(Limits::for_descriptors(4096).max_connections, 4096 - 512);
        assert_eq!(Limits::for_descriptors(1024).max_connections, 1024 - 128);
        assert_eq!(Limits::for_descriptors(256).max_connections, 256 - 64);
        assert_eq!(
            Limits::for_descriptors(1 << 20).max_connections,
            DEFAULT_MAX_CONNECTIONS
        );
        assert_eq!(Limits::for_descriptors(10).max_connections, 16);
    }

    #[test]
    fn the_longest_idle_connection_is_evicted_and_busy_ones_never() {
        let mut r = Registry::default();
        let (a, close_a) = r.open();
        let (b, _) = r.open();
        let (c, _) = r.open();
        r.begin(a); // a is busy: b is now the longest idle
        r.end(a); // ...and a idle again, newest
        r.begin(c);
        assert!(r.evict_oldest());
        assert!(!r.idle.values().any(|&id| id == b), "b went first");
        assert!(r.evict_oldest(), "then a");
        assert!(!r.evict_oldest(), "c is busy");
        // The evicted one was told (a stored permit: it needs no waiter).
        let told = close_a.notified();
        tokio::pin!(told);
        let waker = std::task::Waker::noop();
        assert!(told.poll(&mut Context::from_waker(waker)).is_ready());
        r.close(a);
        r.close(b);
        r.end(c);
        assert_eq!(r.idle.len(), 1);
        r.close(c);
        assert!(r.slots.is_empty() && r.idle.is_empty());
    }
}
