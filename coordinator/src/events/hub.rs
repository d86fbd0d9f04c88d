//! One replica's side of the event log: a writer that appends what this
//! replica publishes, in batches, and a reader that follows the log (all
//! replicas' events, in id order) and hands each event to this replica's
//! streams over a broadcast channel.
//!
//! Publishing never waits and never fails a request: an event goes into
//! a bounded queue. If the queue is full, or the store refuses a batch for
//! longer than the writer retries, events are dropped and a `resync`
//! event is published once the store takes writes again, so no page goes
//! on believing a state it missed.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use tokio::sync::{OwnedSemaphorePermit, Semaphore, broadcast, mpsc};
use tokio::time::Instant;

use crate::state::{AppState, now};
use crate::store::{Event, NewEvent};

/// Events a replica holds before writing them.
const QUEUE: usize = 8192;
/// How long the writer gathers a batch after its first event.
const BATCH_WINDOW: Duration = Duration::from_millis(25);
/// The most events in one write.
const BATCH_MAX: usize = 1000;
/// Events the reader fetches at once.
const READ_MAX: usize = 500;
/// How often the reader looks at the log without being woken (a lost
/// notification costs at most this).
const POLL: Duration = Duration::from_secs(2);
/// Events a slow stream may fall behind the reader before it replays from
/// the store instead.
const FANOUT: usize = 4096;

/// The replica's event hub.
#[derive(Debug)]
pub struct Hub {
    queue: mpsc::Sender<NewEvent>,
    /// Taken by the writer when it starts.
    pending: std::sync::Mutex<Option<mpsc::Receiver<NewEvent>>>,
    /// Events were dropped since the last write: publish a `resync`.
    dropped: AtomicBool,
    /// Events dropped since the replica started.
    dropped_total: AtomicU64,
    live: broadcast::Sender<Arc<Event>>,
    streams: Arc<Semaphore>,
    max_streams: usize,
    /// Set when the replica shuts down: streams end, so that a graceful
    /// shutdown does not wait on them.
    closing: tokio::sync::watch::Sender<bool>,
}

impl Hub {
    /// A hub that serves at most `max_streams` streams at once.
    pub fn new(max_streams: usize) -> Self {
        let (queue, pending) = mpsc::channel(QUEUE);
        let (live, _) = broadcast::channel(FANOUT);
        Self {
            queue,
            pending: std::sync::Mutex::new(Some(pending)),
            dropped: AtomicBool::new(false),
            dropped_total: AtomicU64::new(0),
            live,
            streams: Arc::new(Semaphore::new(max_streams)),
            max_streams,
            closing: tokio::sync::watch::channel(false).0,
        }
    }

    /// Queues `event` for the log (never waits).
    pub fn publish(&self, event: NewEvent) {
        if self.queue.try_send(event).is_err() {
            self.dropped.store(true, Ordering::Relaxed);
            self.dropped_total.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Queues several events, in order.
    pub fn publish_all(&self, events: impl IntoIterator<Item = NewEvent>) {
        for e in events {
            self.publish(e);
        }
    }

    /// Every event the reader sees from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<Arc<Event>> {
        self.live.subscribe()
    }

    /// A place for one more stream, if the cap allows.
    pub fn stream_permit(&self) -> Option<OwnedSemaphorePermit> {
        self.streams.clone().try_acquire_owned().ok()
    }

    /// Ends every stream (the replica is shutting down).
    pub fn close(&self) {
        self.closing.send_replace(true);
    }

    /// Resolves when the replica shuts down.
    pub fn closing(&self) -> impl std::future::Future<Output = ()> + Send + 'static {
        let mut closing = self.closing.subscribe();
        async move {
            let _ = closing.wait_for(|closed| *closed).await;
        }
    }

    /// This hub's Prometheus lines: streams open, events dropped.
    pub fn metrics(&self) -> String {
        let open = self.max_streams - self.streams.available_permits();
        crate::metrics::render_events(open, self.dropped_total.load(Ordering::Relaxed))
    }

    /// The cap on streams.
    pub fn max_streams(&self) -> usize {
        self.max_streams
    }
}

/// Runs the writer and the reader of `state`'s hub until the process ends
/// (or this future is dropped).
pub async fn run(state: AppState) {
    let pending = state
        .events
        .pending
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .take();
    let writer = async {
        if let Some(pending) = pending {
            write(state.clone(), pending).await;
        }
    };
    tokio::join!(writer, read(state.clone()));
}

/// Appends queued events to the log in batches.
async fn write(state: AppState, mut pending: mpsc::Receiver<NewEvent>) {
    while let Some(first) = pending.recv().await {
        let mut batch = vec![first];
        let until = Instant::now() + BATCH_WINDOW;
        while batch.len() < BATCH_MAX {
            match tokio::time::timeout_at(until, pending.recv()).await {
                Ok(Some(e)) => batch.push(e),
                _ => break,
            }
        }
        if state.events.dropped.swap(false, Ordering::Relaxed) {
            batch.push(super::resync("the coordinator dropped events"));
        }
        if !append(&state, &batch).await {
            state.events.dropped.store(true, Ordering::Relaxed);
            state
                .events
                .dropped_total
                .fetch_add(batch.len() as u64, Ordering::Relaxed);
        }
    }
}

/// Writes a batch, retrying for a few seconds; whether it was written.
async fn append(state: &AppState, batch: &[NewEvent]) -> bool {
    let mut pause = Duration::from_millis(100);
    for attempt in 1..=6 {
        match state.store.publish(batch, now()).await {
            Ok(()) => return true,
            Err(e) if attempt == 6 => {
                tracing::warn!(
                    events = batch.len(),
                    "publishing dashboard events: {e}; dropped (pages will resync)"
                );
            }
            Err(_) => {
                tokio::time::sleep(pause).await;
                pause *= 2;
            }
        }
    }
    false
}

/// Follows the log and hands each event to this replica's streams.
async fn read(state: AppState) {
    let signal = state.store.event_signal();
    let mut last = loop {
        match state.store.last_event().await {
            Ok(id) => break id,
            Err(e) => {
                tracing::warn!("reading the event log: {e}");
                tokio::time::sleep(POLL).await;
            }
        }
    };
    loop {
        let woken = signal.notified();
        tokio::pin!(woken);
        woken.as_mut().enable();
        match state.store.events_after(last, READ_MAX).await {
            Ok(page) if page.gap => {
                // This reader fell behind the log's window (the store was
                // out of reach for long): streams must resync.
                if let Ok(id) = state.store.last_event().await {
                    last = id;
                    let _ = state.events.live.send(Arc::new(Event {
                        id,
                        at: now(),
                        kind: super::Kind::Resync.as_str().into(),
                        data: r#"{"why":"the coordinator fell behind the event log"}"#.into(),
                    }));
                }
                continue;
            }
            Ok(page) => {
                let full = page.events.len() == READ_MAX;
                for e in page.events {
                    last = e.id;
                    let _ = state.events.live.send(Arc::new(e));
                }
                if full {
                    continue;
                }
            }
            Err(e) => tracing::debug!("reading the event log: {e}"),
        }
        let _ = tokio::time::timeout(POLL, woken).await;
    }
}
