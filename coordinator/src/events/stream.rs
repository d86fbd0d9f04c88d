//! `GET /v1/events`: a Server-Sent Events stream of the log.
//!
//! A stream starts after `Last-Event-ID` (what a reconnecting
//! `EventSource` sends) or at the log's end, replays from the store what
//! it missed, then follows the hub's broadcast, replaying from the store
//! again whenever it fell behind it. When the gap is older than the log's
//! window, it sends `resync` and goes on from the end. Keep-alive comments
//! go out every [`KEEP_ALIVE`], well inside any proxy's idle timeout.
//! Streams end when the replica shuts down, so a graceful shutdown is not
//! held up by open pages (which reconnect to another replica).
//! Responses are never compressed (nothing in the stack compresses).

use std::convert::Infallible;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue};
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use tokio::sync::{OwnedSemaphorePermit, broadcast, mpsc};

use crate::auth::ClientAuth;
use crate::error::ApiError;
use crate::state::AppState;
use crate::store::{Event, StoreError};

/// How often an idle stream sends a comment: inside any proxy's idle
/// timeout, and how soon a stream whose client went away is noticed (and
/// its place under the cap freed).
pub const KEEP_ALIVE: Duration = Duration::from_secs(5);
/// What a browser waits before reconnecting.
const RETRY: Duration = Duration::from_secs(2);
/// Events a stream reads from the store at once when replaying.
const REPLAY_PAGE: usize = 500;
/// Events buffered for a slow connection before the stream pauses.
const BUFFER: usize = 64;

#[utoipa::path(
    get,
    path = "/v1/events",
    tag = "dashboard",
    security(("client_token" = []), ("dashboard_session" = [])),
    params(("Last-Event-ID" = Option<i64>, Header, description = "Replay the events after this one")),
    responses(
        (status = 200, description = "Server-Sent Events (API.md, \"GET /v1/events\")", content(("text/event-stream"))),
        (status = 400, description = "A malformed Last-Event-ID", body = crate::routes::openapi::schemas::Error),
        (status = 503, description = "This replica serves as many streams as it may", body = crate::routes::openapi::schemas::Error),
    ),
)]
pub async fn events(
    _: ClientAuth,
    State(state): State<AppState>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let after = last_event_id(&headers)?;
    let permit = state.events.stream_permit().ok_or_else(|| {
        ApiError::Unavailable(format!(
            "this coordinator serves at most {} event streams at once (--max-event-streams); \
             retry later",
            state.events.max_streams()
        ))
    })?;
    let live = state.events.subscribe();
    let start = match after {
        Some(id) => id,
        None => state.store.last_event().await?,
    };
    let (tx, rx) = mpsc::channel(BUFFER);
    tokio::spawn(follow(state.clone(), start, live, tx, permit));
    let stream = futures_util::stream::unfold(rx, |mut rx| async move {
        rx.recv().await.map(|e| (Ok::<_, Infallible>(e), rx))
    });
    let mut response = Sse::new(stream)
        .keep_alive(KeepAlive::new().interval(KEEP_ALIVE))
        .into_response();
    let h = response.headers_mut();
    h.insert("cache-control", HeaderValue::from_static("no-cache"));
    // nginx and its kin must pass events on as they come.
    h.insert("x-accel-buffering", HeaderValue::from_static("no"));
    Ok(response)
}

fn last_event_id(headers: &HeaderMap) -> Result<Option<i64>, ApiError> {
    let Some(value) = headers.get("last-event-id") else {
        return Ok(None);
    };
    value
        .to_str()
        .ok()
        .and_then(|v| v.trim().parse::<i64>().ok())
        .filter(|id| *id >= 0)
        .map(Some)
        .ok_or_else(|| ApiError::BadRequest("Last-Event-ID: must be an event id".into()))
}

/// Why a stream stopped.
enum Stop {
    /// The client went away.
    Gone,
    Store(StoreError),
}

/// Feeds one stream until its client goes (then its permit is freed).
async fn follow(
    state: AppState,
    start: i64,
    mut live: broadcast::Receiver<Arc<Event>>,
    tx: mpsc::Sender<SseEvent>,
    _permit: OwnedSemaphorePermit,
) {
    // The id tells a browser where it stands before any event comes, so
    // that even a reconnect then replays what it missed.
    let hello = SseEvent::default()
        .id(start.to_string())
        .comment("dusk events")
        .retry(RETRY);
    if tx.send(hello).await.is_err() {
        return;
    }
    let mut last = start;
    let closing = state.events.closing();
    tokio::pin!(closing);
    let result = async {
        replay(&state, &mut last, &tx).await?;
        loop {
            tokio::select! {
                received = live.recv() => match received {
                    Ok(e) if e.id > last => {
                        send(&tx, &e).await?;
                        last = e.id;
                    }
                    Ok(_) => {}
                    Err(broadcast::error::RecvError::Lagged(_)) => {
                        replay(&state, &mut last, &tx).await?;
                    }
                    Err(broadcast::error::RecvError::Closed) => return Ok(()),
                },
                () = tx.closed() => return Err(Stop::Gone),
                () = &mut closing => return Ok(()),
            }
        }
    }
    .await;
    if let Err(Stop::Store(e)) = result {
        // The browser reconnects and replays from where it was.
        tracing::warn!("event stream ended: {e}");
    }
}

/// Sends what the log holds after `last`, or `resync` if it no longer
/// holds all of it.
async fn replay(state: &AppState, last: &mut i64, tx: &mpsc::Sender<SseEvent>) -> Result<(), Stop> {
    loop {
        let page = state
            .store
            .events_after(*last, REPLAY_PAGE)
            .await
            .map_err(Stop::Store)?;
        if page.gap {
            let end = state.store.last_event().await.map_err(Stop::Store)?;
            let resync = SseEvent::default()
                .id(end.to_string())
                .event(super::Kind::Resync.as_str())
                .data(r#"{"why":"the events since the last one seen are no longer kept"}"#);
            tx.send(resync).await.map_err(|_| Stop::Gone)?;
            *last = end;
            return Ok(());
        }
        let full = page.events.len() == REPLAY_PAGE;
        for e in &page.events {
            send(tx, e).await?;
            *last = e.id;
        }
        if !full {
            return Ok(());
        }
    }
}

async fn send(tx: &mpsc::Sender<SseEvent>, e: &Event) -> Result<(), Stop> {
    let event = SseEvent::default()
        .id(e.id.to_string())
        .event(&e.kind)
        .data(&e.data);
    tx.send(event).await.map_err(|_| Stop::Gone)
}
