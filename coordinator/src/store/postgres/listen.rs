//! The LISTEN connection: freed tasks announced by any replica wake this
//! replica's waiters, and events published by any replica wake its event
//! streams.
//!
//! A notification sent while the connection is down is lost, so after
//! every (re)connect the waiters are woken to look for themselves, and
//! waiters re-poll on their own anyway ([`Waiters::repoll`]). Reconnects
//! back off from 0.5 s to 5 s, jittered.

use std::sync::Arc;
use std::time::Duration;

use futures_util::StreamExt;
use tokio_postgres::{AsyncMessage, NoTls};

use super::CHANNEL;
use super::events::EVENTS_CHANNEL;
use crate::store::Waiters;

/// Whom a notification wakes.
struct Woken {
    waiters: Arc<Waiters>,
    published: Arc<tokio::sync::Notify>,
}

/// Waiters woken after a reconnect (any that were waiting look again).
const WAKE_ON_CONNECT: usize = 1024;

/// Listens until the task is aborted (the store is dropped).
pub async fn run(
    config: tokio_postgres::Config,
    waiters: Arc<Waiters>,
    published: Arc<tokio::sync::Notify>,
) {
    let woken = Woken { waiters, published };
    let mut pause = Duration::from_millis(500);
    loop {
        let started = std::time::Instant::now();
        match listen_once(&config, &woken).await {
            Ok(()) => tracing::warn!("postgres LISTEN connection closed; reconnecting"),
            Err(e) => tracing::warn!("postgres LISTEN connection: {e}; reconnecting"),
        }
        if started.elapsed() > Duration::from_secs(10) {
            pause = Duration::from_millis(500);
        }
        tokio::time::sleep(pause.mul_f64(0.75 + 0.5 * jitter())).await;
        pause = (pause * 2).min(Duration::from_secs(5));
    }
}

/// One connection's life: LISTEN, then wake waiters or streams per
/// notification.
async fn listen_once(
    config: &tokio_postgres::Config,
    woken: &Woken,
) -> Result<(), tokio_postgres::Error> {
    let (client, mut connection) = config.connect(NoTls).await?;
    let (sender, mut messages) = tokio::sync::mpsc::unbounded_channel();
    let pump = tokio::spawn(async move {
        let mut stream = futures_util::stream::poll_fn(move |cx| connection.poll_message(cx));
        while let Some(message) = stream.next().await {
            if sender.send(message).is_err() {
                break;
            }
        }
    });
    let result = async {
        client
            .batch_execute(&format!("LISTEN {CHANNEL}; LISTEN {EVENTS_CHANNEL}"))
            .await?;
        woken.waiters.wake(WAKE_ON_CONNECT);
        woken.published.notify_waiters();
        while let Some(message) = messages.recv().await {
            if let AsyncMessage::Notification(n) = message? {
                if n.channel() == EVENTS_CHANNEL {
                    woken.published.notify_waiters();
                } else {
                    woken.waiters.wake(n.payload().parse().unwrap_or(1));
                }
            }
        }
        Ok(())
    }
    .await;
    pump.abort();
    result
}

/// A number in [0, 1).
fn jitter() -> f64 {
    let mut byte = [0u8; 1];
    let _ = getrandom::fill(&mut byte);
    f64::from(byte[0]) / 256.0
}
